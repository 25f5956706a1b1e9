-- The keqa extension 1.8: a question's phrases link by meaning from the transaction's setting
-- keqa.asked_meaning, never written to keqa.phrase_embeddings (extensions/keqa/keqa--1.7--1.8.sql).
-- Rows an earlier keqa wrote there for phrases questions said stay: they are embeddings still right.
-- depends: 0020_linking_by_meaning

ALTER EXTENSION keqa UPDATE TO '1.8';
