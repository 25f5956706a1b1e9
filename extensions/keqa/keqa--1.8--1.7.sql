-- keqa 1.8 -> 1.7: keqa.link_by_meaning reads a phrase's embedding from keqa.phrase_embeddings alone.
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.7'" to load this file. \quit

-- The graph phrase nearest in meaning to a phrase (among a relation's clauses, or all targets), if
-- it reaches the floor. Needs the phrase's embedding in keqa.phrase_embeddings (keqa embeds the
-- phrases programs quote before they run; `keqa kg link` too); a server without pgvector has no
-- such table, and nothing links by meaning there.
CREATE OR REPLACE FUNCTION keqa.link_by_meaning(phrase text, relation text DEFAULT NULL)
RETURNS TABLE (entity text, label text, similarity real)
LANGUAGE plpgsql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
BEGIN
    IF to_regclass('keqa.phrase_embeddings') IS NULL THEN
        RETURN;
    END IF;
    RETURN QUERY
    SELECT t.entity, t.phrase_norm, (1 - (e.embedding OPERATOR(public.<=>) q.embedding))::real
      FROM keqa.phrase_embeddings q
      JOIN keqa.meaning_targets() t
        ON link_by_meaning.relation IS NULL OR t.relation = keqa.kg_relation(link_by_meaning.relation)
      JOIN keqa.phrase_embeddings e ON e.phrase_norm = t.phrase_norm
     WHERE q.phrase_norm = keqa.normalize_phrase(link_by_meaning.phrase)
       AND 1 - (e.embedding OPERATOR(public.<=>) q.embedding) >= keqa.meaning_floor()
     ORDER BY e.embedding OPERATOR(public.<=>) q.embedding, t.entity
     LIMIT 1;
END
$$;
