-- The keqa extension 1.6: the planner's regions several times faster with the same cells; the
-- spatial predicates inline where they are called (extensions/keqa/keqa--1.5--1.6.sql).
-- depends: 0018_memory_run_claims

ALTER EXTENSION keqa UPDATE TO '1.6';
