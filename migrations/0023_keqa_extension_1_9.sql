-- The keqa extension 1.9: faster linking of a program's words, the same results
-- (extensions/keqa/keqa--1.8--1.9.sql).
-- depends: 0022_memory_agents

ALTER EXTENSION keqa UPDATE TO '1.9';
