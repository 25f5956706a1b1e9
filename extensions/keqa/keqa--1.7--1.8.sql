-- keqa 1.7 -> 1.8: keqa.link_by_meaning takes the embedding of a phrase a question says from the
-- transaction's setting keqa.asked_meaning where the graph has none, so that keqa no longer writes
-- what questions say into keqa.phrase_embeddings (sql/linking.sql).
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.8'" to load this file. \quit

-- The graph phrase nearest in meaning to a phrase (among a relation's clauses, or all targets), if
-- it reaches the floor. The phrase's embedding is the graph's own (keqa.phrase_embeddings, where
-- keqa embeds the graph's phrases) or one the caller set for its transaction in the setting
-- keqa.asked_meaning, a JSON object of normalized phrase to vector: keqa embeds the phrases a program
-- quotes before it runs, so what a question says is never written to the database. A server without
-- pgvector has no embeddings table, and nothing links by meaning there.
CREATE OR REPLACE FUNCTION keqa.link_by_meaning(phrase text, relation text DEFAULT NULL)
RETURNS TABLE (entity text, label text, similarity real)
LANGUAGE plpgsql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
BEGIN
    IF to_regclass('keqa.phrase_embeddings') IS NULL THEN
        RETURN;
    END IF;
    RETURN QUERY
    WITH q AS (
        SELECT coalesce(
            (SELECT p.embedding FROM keqa.phrase_embeddings p
              WHERE p.phrase_norm = keqa.normalize_phrase(link_by_meaning.phrase)),
            (nullif(current_setting('keqa.asked_meaning', true), '')::jsonb
                ->> keqa.normalize_phrase(link_by_meaning.phrase))::public.vector) AS embedding)
    SELECT t.entity, t.phrase_norm, (1 - (e.embedding OPERATOR(public.<=>) q.embedding))::real
      FROM q
      JOIN keqa.meaning_targets() t
        ON link_by_meaning.relation IS NULL OR t.relation = keqa.kg_relation(link_by_meaning.relation)
      JOIN keqa.phrase_embeddings e ON e.phrase_norm = t.phrase_norm
     WHERE q.embedding IS NOT NULL
       AND 1 - (e.embedding OPERATOR(public.<=>) q.embedding) >= keqa.meaning_floor()
     ORDER BY e.embedding OPERATOR(public.<=>) q.embedding, t.entity
     LIMIT 1;
END
$$;
