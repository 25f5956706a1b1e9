-- The keqa extension 1.5: the answer programs' functions link a phrase once per call and keep
-- generic plans; the same answers, several times faster (extensions/keqa/keqa--1.4--1.5.sql).
-- depends: 0016_keqa_extension_1_4

ALTER EXTENSION keqa UPDATE TO '1.5';
