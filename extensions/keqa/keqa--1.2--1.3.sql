-- keqa 1.2 -> 1.3: PLACEHOLDER on branch `agent` for the lead's release 1.3 (curated knowledge),
-- which main gets first; at the merge main's keqa--1.2--1.3.sql replaces this file.
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.3'" to load this file. \quit
