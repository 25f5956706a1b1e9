-- The keqa extension 1.7: linking that forgives form and finds meaning (extensions/keqa/keqa--1.6--1.7.sql).
-- Where the server has pgvector, keqa.phrase_embeddings keeps the sentence embeddings (all-MiniLM-L6-v2,
-- unit length) of the graph's phrases and of the phrases questions said, keyed by keqa.normalize_phrase:
-- keqa.kg.meaning writes them, keqa.link_by_meaning reads them. A server without pgvector gets no table,
-- and nothing links by meaning there. The stored phrase keys are made again with 1.7's phrase_key.
-- depends: 0019_keqa_extension_1_6

DO $$
BEGIN
    IF EXISTS (SELECT FROM pg_available_extensions WHERE name = 'vector') THEN
        CREATE EXTENSION IF NOT EXISTS vector SCHEMA public;
        CREATE TABLE keqa.phrase_embeddings (
            phrase_norm text PRIMARY KEY,
            embedding   public.vector(384) NOT NULL
        );
        GRANT SELECT ON keqa.phrase_embeddings TO keqa_reader, keqa_sandbox;
    END IF;
EXCEPTION
    WHEN insufficient_privilege THEN
        RAISE NOTICE 'pgvector is installed but % may not create it in this database: no linking by meaning',
                     current_user;
END
$$;

ALTER EXTENSION keqa UPDATE TO '1.7';

UPDATE keqa.kg_entities SET match_key = keqa.phrase_key(label)
 WHERE match_key IS DISTINCT FROM keqa.phrase_key(label);
UPDATE keqa.category_forms SET match_key = keqa.phrase_key(form)
 WHERE match_key IS DISTINCT FROM keqa.phrase_key(form);
UPDATE keqa.kg_curated_clauses SET phrase_key = keqa.phrase_key(phrase)
 WHERE phrase IS NOT NULL AND phrase_key IS DISTINCT FROM keqa.phrase_key(phrase);
