-- keqa 2.0 -> 1.9: programs link their phrases anew on every call again.
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.9'" to load this file. \quit

CREATE OR REPLACE FUNCTION keqa.objects_named(phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}')
      FROM keqa.scene_graph_objects o
     WHERE o.category = ANY (ARRAY(SELECT c.category FROM keqa.phrase_categories($1) c))
$$;

CREATE OR REPLACE FUNCTION keqa.objects_with(relation text, phrase text, max_hops integer DEFAULT 1) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}')
      FROM keqa.scene_graph_objects o
     WHERE $3 >= 1 AND o.category IN (SELECT keqa.curated_categories($1, $2))
$$;

CREATE OR REPLACE FUNCTION keqa.categories_named(phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT ARRAY(SELECT c.category FROM keqa.phrase_categories($1) c ORDER BY 1)
$$;

CREATE OR REPLACE FUNCTION keqa.categories_with(relation text, phrase text, max_hops integer DEFAULT 1) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT coalesce(array_agg(c ORDER BY c), '{}')
      FROM keqa.curated_categories($1, $2) c
     WHERE $3 >= 1
$$;

DROP FUNCTION keqa.link_phrases();
DROP FUNCTION keqa.clause_categories(text, text);
DROP FUNCTION keqa.named_categories(text);
