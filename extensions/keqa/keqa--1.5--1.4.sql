-- keqa 1.5 -> 1.4: the answer programs' functions as 1.4 wrote them
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.4'" to load this file. \quit

CREATE OR REPLACE FUNCTION keqa.normalize_phrase(phrase text) RETURNS text
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT CASE WHEN length(phrase) > 200 THEN NULL ELSE nullif(
        regexp_replace(
            btrim(regexp_replace(
                regexp_replace(lower(replace(phrase, '''', '')), '[^a-z0-9]+', ' ', 'g'),
                ' +', ' ', 'g')),
            '^((a|an|the|some|any|all|each|every|this|that|these|those|my|your|his|her|its|our|their|of) )+', ''),
        '') END
$$;

CREATE OR REPLACE FUNCTION keqa.phrase_variants(phrase text) RETURNS SETOF text
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE ROWS 4 AS $$
    WITH p AS (
        SELECT keqa.normalize_phrase(phrase) AS norm
    ), w AS (
        SELECT norm,
               coalesce(substring(norm FROM '^(.* )[^ ]+$'), '') AS head,
               substring(norm FROM '([^ ]+)$') AS last
          FROM p WHERE norm IS NOT NULL
    ), irregular(plural, singular) AS (VALUES
        ('knives', 'knife'), ('wives', 'wife'), ('lives', 'life'), ('leaves', 'leaf'),
        ('loaves', 'loaf'), ('shelves', 'shelf'), ('halves', 'half'), ('wolves', 'wolf'),
        ('men', 'man'), ('women', 'woman'), ('children', 'child'), ('feet', 'foot'),
        ('teeth', 'tooth'), ('geese', 'goose'), ('mice', 'mouse'), ('people', 'person'),
        ('dice', 'die'), ('cacti', 'cactus'), ('fungi', 'fungus'), ('oxen', 'ox')
    )
    SELECT DISTINCT v FROM (
        SELECT norm AS v FROM w
        UNION ALL SELECT head || i.singular FROM w JOIN irregular i ON i.plural = w.last
        UNION ALL SELECT head || left(last, -3) || 'y' FROM w WHERE last ~ '[^aeiou]ies$'
        UNION ALL SELECT head || left(last, -3) || 'f' FROM w WHERE last ~ 'ves$'
        UNION ALL SELECT head || left(last, -3) || 'fe' FROM w WHERE last ~ 'ves$'
        UNION ALL SELECT head || left(last, -2) FROM w WHERE last ~ '(s|x|z|ch|sh|o)es$'
        UNION ALL SELECT head || left(last, -1) FROM w WHERE last ~ '[^su]s$' AND length(last) > 2
    ) variants
$$;

CREATE OR REPLACE FUNCTION keqa.phrase_key(phrase text) RETURNS text
LANGUAGE sql STABLE STRICT PARALLEL SAFE AS $$
    SELECT string_agg(coalesce((ts_lexize('english_stem', word))[1], word), ' ' ORDER BY n)
      FROM regexp_split_to_table(keqa.normalize_phrase(phrase), ' ') WITH ORDINALITY AS t(word, n)
$$;

CREATE OR REPLACE FUNCTION keqa.word_to_knowledge_graph_entity(phrase text) RETURNS text
LANGUAGE plpgsql STABLE PARALLEL SAFE
-- the trigram index then skips what could never pass the 0.6 test below
SET pg_trgm.similarity_threshold = 0.6 AS $$
DECLARE
    norm  text := keqa.normalize_phrase(phrase);
    found text;
BEGIN
    IF norm IS NULL THEN
        RETURN NULL;
    END IF;
    SELECT e.entity INTO found
      FROM keqa.kg_entities e
     WHERE e.label IN (SELECT keqa.phrase_variants(norm))
     ORDER BY e.degree DESC, (e.label = norm) DESC, e.entity
     LIMIT 1;
    IF found IS NULL THEN
        SELECT e.entity INTO found
          FROM keqa.kg_entities e
         WHERE e.match_key IN (SELECT keqa.phrase_key(v) FROM keqa.phrase_variants(norm) AS v)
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

CREATE OR REPLACE FUNCTION keqa.word_to_scene_object_category(phrase text) RETURNS text
LANGUAGE plpgsql STABLE PARALLEL SAFE
-- the trigram index then skips what could never pass the 0.6 test below
SET pg_trgm.similarity_threshold = 0.6 AS $$
DECLARE
    norm    text := keqa.normalize_phrase(phrase);
    found   text;
    claimed boolean;
BEGIN
    IF norm IS NULL THEN
        RETURN NULL;
    END IF;
    SELECT f.category INTO found
      FROM keqa.category_forms f
     WHERE f.kind <> 'fallback' AND f.form IN (SELECT keqa.phrase_variants(norm))
     ORDER BY (f.form = norm) DESC, (f.kind = 'name') DESC, f.category
     LIMIT 1;
    IF found IS NULL THEN
        SELECT CASE WHEN count(DISTINCT f.category) = 1 THEN min(f.category) END, count(*) > 0
          INTO found, claimed
          FROM keqa.category_forms f
         WHERE f.kind = 'fallback' AND f.form IN (SELECT keqa.phrase_variants(norm));
        IF claimed AND found IS NULL THEN
            RETURN NULL;  -- a known word of several categories ("table"): no guess
        END IF;
    END IF;
    IF found IS NULL THEN
        SELECT f.category INTO found
          FROM keqa.category_forms f
         WHERE f.kind <> 'fallback'
           AND f.match_key IN (SELECT keqa.phrase_key(v) FROM keqa.phrase_variants(norm) AS v)
         ORDER BY (f.kind = 'name') DESC, f.category
         LIMIT 1;
    END IF;
    IF found IS NULL AND length(norm) >= 3 THEN
        SELECT f.category INTO found
          FROM keqa.category_forms f
         WHERE f.kind <> 'fallback' AND f.form % norm AND similarity(f.form, norm) >= 0.6
         ORDER BY similarity(f.form, norm) DESC, f.category
         LIMIT 1;
    END IF;
    RETURN found;
END
$$;

CREATE OR REPLACE FUNCTION keqa.kg_relation(relation text) RETURNS text
LANGUAGE sql STABLE STRICT PARALLEL SAFE AS $$
    SELECT r.relation
      FROM keqa.kg_relations r
     WHERE r.relation = $1
        OR lower(r.name) = lower(replace(replace($1, ' ', ''), '_', ''))
     ORDER BY (r.relation = $1) DESC
     LIMIT 1
$$;

CREATE OR REPLACE FUNCTION keqa.curated_categories(relation text, phrase text) RETURNS SETOF text
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT g.category
      FROM keqa.knowledge_graph_curated g
     WHERE g.relation = keqa.kg_relation($1)
       AND g.entity = coalesce(
           (SELECT k.entity FROM keqa.kg_curated_clauses k
             WHERE k.verdict = 'keep' AND k.relation = keqa.kg_relation($1)
               AND k.phrase_norm IN (SELECT keqa.phrase_variants($2))
             ORDER BY (k.phrase_norm = keqa.normalize_phrase($2)) DESC, k.entity LIMIT 1),
           (SELECT k.entity FROM keqa.kg_curated_clauses k
             WHERE k.verdict = 'keep' AND k.relation = keqa.kg_relation($1)
               AND k.phrase_key IN (SELECT keqa.phrase_key(v) FROM keqa.phrase_variants($2) AS v)
             ORDER BY k.entity LIMIT 1),
           keqa.word_to_knowledge_graph_entity($2))
     ORDER BY 1
$$;

CREATE OR REPLACE FUNCTION keqa.objects_named(phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}')
      FROM keqa.scene_graph_objects o
     WHERE o.category = keqa.word_to_scene_object_category($1)
$$;

CREATE OR REPLACE FUNCTION keqa.objects_all() RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}') FROM keqa.scene_graph_objects o
$$;

CREATE OR REPLACE FUNCTION keqa.objects_with(relation text, phrase text, max_hops integer DEFAULT 1) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}')
      FROM keqa.scene_graph_objects o
     WHERE $3 >= 1 AND o.category IN (SELECT keqa.curated_categories($1, $2))
$$;

CREATE OR REPLACE FUNCTION keqa.objects_related(subjects text[], relation text, targets text[]) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT coalesce(array_agg(DISTINCT r.subject_id ORDER BY r.subject_id), '{}')
      FROM keqa.scene_graph_relations r
     WHERE r.subject_id = ANY($1) AND r.relation = $2 AND r.object_id = ANY($3)
$$;

CREATE OR REPLACE FUNCTION keqa.enumerate_objects(ids text[]) RETURNS jsonb
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT coalesce(jsonb_agg(jsonb_build_object('category', category, 'count', n) ORDER BY category COLLATE "C"), '[]')
      FROM (SELECT o.category, count(*)::integer AS n FROM keqa.scene_graph_objects o
             WHERE o.object_id = ANY($1) GROUP BY o.category) c
$$;
