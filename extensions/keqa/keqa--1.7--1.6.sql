-- keqa 1.7 -> 1.6: linking by words as 1.6 had it; one category per phrase.
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.6'" to load this file. \quit

CREATE OR REPLACE FUNCTION keqa.word_to_knowledge_graph_entity(phrase text) RETURNS text
LANGUAGE plpgsql STABLE PARALLEL SAFE
-- the trigram index then skips what could never pass the 0.6 test below
SET pg_trgm.similarity_threshold = 0.6 SET plan_cache_mode = force_generic_plan AS $$
DECLARE
    norm     text := keqa.normalize_phrase(phrase);
    variants text[];
    found    text;
BEGIN
    IF norm IS NULL THEN
        RETURN NULL;
    END IF;
    variants := ARRAY(SELECT keqa.phrase_variants(norm));
    SELECT e.entity INTO found
      FROM keqa.kg_entities e
     WHERE e.label = ANY (variants)
     ORDER BY e.degree DESC, (e.label = norm) DESC, e.entity
     LIMIT 1;
    IF found IS NULL THEN
        SELECT e.entity INTO found
          FROM keqa.kg_entities e
         WHERE e.match_key = ANY (ARRAY(SELECT keqa.phrase_key(v) FROM unnest(variants) AS v))
         ORDER BY e.degree DESC, length(e.label), e.entity
         LIMIT 1;
    END IF;
    IF found IS NULL AND length(norm) >= 3 THEN
        SELECT e.entity INTO found
          FROM keqa.kg_entities e
         WHERE e.label % norm AND similarity(e.label, norm) >= 0.6
         ORDER BY similarity(e.label, norm) DESC, e.degree DESC, e.entity
         LIMIT 1;
    END IF;
    RETURN found;
END
$$;

CREATE OR REPLACE FUNCTION keqa.curated_categories(relation text, phrase text) RETURNS SETOF text
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    -- the relation, the phrase's variants and the entity, each found once; then the entity's types
    WITH q AS MATERIALIZED (
        SELECT keqa.kg_relation($1) AS relation, keqa.normalize_phrase($2) AS norm,
               ARRAY(SELECT keqa.phrase_variants($2)) AS variants
    ), l AS MATERIALIZED (
        SELECT q.relation, coalesce(
            (SELECT k.entity FROM keqa.kg_curated_clauses k
              WHERE k.verdict = 'keep' AND k.relation = q.relation AND k.phrase_norm = ANY (q.variants)
              ORDER BY (k.phrase_norm = q.norm) DESC, k.entity LIMIT 1),
            (SELECT k.entity FROM keqa.kg_curated_clauses k
              WHERE k.verdict = 'keep' AND k.relation = q.relation
                AND k.phrase_key = ANY (ARRAY(SELECT keqa.phrase_key(v) FROM unnest(q.variants) AS v))
              ORDER BY k.entity LIMIT 1),
            keqa.word_to_knowledge_graph_entity($2)) AS entity
          FROM q
    )
    SELECT g.category
      FROM l JOIN keqa.knowledge_graph_curated g ON g.relation = l.relation AND g.entity = l.entity
     ORDER BY 1
$$;

CREATE OR REPLACE FUNCTION keqa.objects_named(phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}')
      FROM keqa.scene_graph_objects o
     WHERE o.category = (SELECT keqa.word_to_scene_object_category($1))
$$;

CREATE OR REPLACE FUNCTION keqa.categories_named(phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT coalesce(array_remove(ARRAY[keqa.word_to_scene_object_category($1)], NULL), '{}')
$$;

DROP FUNCTION keqa.phrase_categories(text);
DROP FUNCTION keqa.phrase_link(text, text);
DROP FUNCTION keqa.link_by_meaning(text, text);
DROP FUNCTION keqa.meaning_targets();
DROP FUNCTION keqa.meaning_floor();
DROP FUNCTION keqa.lemma_key(text);
DROP FUNCTION keqa.irregular_forms();
