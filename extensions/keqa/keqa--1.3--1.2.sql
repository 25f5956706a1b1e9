-- keqa 1.3 -> 1.2: PLACEHOLDER on branch `agent` (see keqa--1.2--1.3.sql); main's replaces it.
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.2'" to load this file. \quit
