-- The keqa extension 1.7: linking that forgives form and finds meaning (extensions/keqa/keqa--1.6--1.7.sql).
-- kg_entities.lemma_key and kg_curated_clauses.lemma_key: keqa.lemma_key of the label and of a kept
-- clause's phrase (the words' lemmas' stems), which linking by form compares; `keqa kg import` and
-- `keqa kg curate load` write them too. Where the server has pgvector, keqa.phrase_embeddings keeps
-- the sentence embeddings (all-MiniLM-L6-v2, unit length) of the graph's phrases and of the phrases
-- questions said, keyed by keqa.normalize_phrase: keqa.kg.meaning writes them, keqa.link_by_meaning
-- reads them. A server without pgvector gets no such table, and nothing links by meaning there.
-- depends: 0019_keqa_extension_1_6

ALTER TABLE keqa.kg_entities ADD COLUMN lemma_key text;
ALTER TABLE keqa.kg_curated_clauses ADD COLUMN lemma_key text;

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

UPDATE keqa.kg_entities SET lemma_key = keqa.lemma_key(label);
UPDATE keqa.kg_curated_clauses SET lemma_key = keqa.lemma_key(phrase) WHERE verdict = 'keep';
CREATE INDEX kg_entities_lemma_key ON keqa.kg_entities (lemma_key);
CREATE INDEX kg_curated_clauses_lemma_key ON keqa.kg_curated_clauses (relation, lemma_key) WHERE verdict = 'keep';
