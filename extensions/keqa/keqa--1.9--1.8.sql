-- keqa 1.9 -> 1.8: kg_relation and phrase_variants as 1.8 had them.
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.8'" to load this file. \quit

CREATE OR REPLACE FUNCTION keqa.kg_relation(relation text) RETURNS text
LANGUAGE sql STABLE STRICT PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT r.relation
      FROM keqa.kg_relations r
     WHERE r.relation = $1
        OR lower(r.name) = lower(replace(replace($1, ' ', ''), '_', ''))
     ORDER BY (r.relation = $1) DESC
     LIMIT 1
$$;

CREATE OR REPLACE FUNCTION keqa.phrase_variants(phrase text) RETURNS SETOF text
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE ROWS 4 SET plan_cache_mode = force_generic_plan AS $$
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
