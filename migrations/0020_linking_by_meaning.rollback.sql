ALTER EXTENSION keqa UPDATE TO '1.6';
DROP TABLE IF EXISTS keqa.phrase_embeddings;
ALTER TABLE keqa.kg_curated_clauses DROP COLUMN lemma_key;
ALTER TABLE keqa.kg_entities DROP COLUMN lemma_key;
