-- keqa 1.9 -> 2.0: a phrase linked once is read back (issue 14.11). named_categories and
-- clause_categories read the categories phrase_categories and curated_categories gave a phrase from
-- keqa.linked_names and keqa.linked_clauses (migration 0025), and link anew where no row is kept;
-- link_phrases fills them. objects_named, objects_with, categories_named and categories_with read
-- through them: the same results (sql/linking.sql, sql/scene_graph.sql).
\echo Use "ALTER EXTENSION keqa UPDATE TO '2.0'" to load this file. \quit

CREATE FUNCTION keqa.named_categories(phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(
        (SELECT l.categories FROM keqa.linked_names l WHERE l.phrase_norm = (SELECT keqa.normalize_phrase($1))),
        ARRAY(SELECT c.category FROM keqa.phrase_categories($1) c ORDER BY 1))
$$;

CREATE FUNCTION keqa.clause_categories(relation text, phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(
        (SELECT l.categories FROM keqa.linked_clauses l
          WHERE l.relation = $1 AND l.phrase_norm = (SELECT keqa.normalize_phrase($2))),
        ARRAY(SELECT keqa.curated_categories($1, $2)))
$$;

CREATE FUNCTION keqa.link_phrases() RETURNS integer
LANGUAGE plpgsql VOLATILE AS $$
DECLARE
    clauses integer;
    names   integer;
BEGIN
    DELETE FROM keqa.linked_clauses;
    DELETE FROM keqa.linked_names;
    INSERT INTO keqa.linked_clauses (relation, phrase_norm, categories)
    SELECT DISTINCT r.name, k.phrase_norm, ARRAY(SELECT keqa.curated_categories(r.name, k.phrase_norm))
      FROM keqa.kg_curated_clauses k JOIN keqa.kg_relations r ON r.relation = k.relation
     WHERE k.verdict = 'keep' AND k.phrase_norm IS NOT NULL;
    GET DIAGNOSTICS clauses = ROW_COUNT;
    INSERT INTO keqa.linked_names (phrase_norm, categories)
    WITH singular AS (
        SELECT f.form AS phrase FROM keqa.category_forms f
        UNION
        SELECT k.phrase_norm FROM keqa.kg_curated_clauses k WHERE k.verdict = 'keep' AND k.relation = '/r/IsA'
        UNION
        SELECT keqa.normalize_phrase(e.label)
          FROM keqa.category_entities c
          JOIN keqa.knowledge_graph_relations g ON g.entity1 = c.entity AND g.relation = '/r/IsA'
          JOIN keqa.kg_entities e ON e.entity = g.entity2
    ), split AS (
        SELECT s.phrase, coalesce(substring(s.phrase FROM '^(.* )[^ ]+$'), '') AS head,
               substring(s.phrase FROM '([^ ]+)$') AS last
          FROM singular s WHERE s.phrase IS NOT NULL
    ), said AS (
        SELECT phrase FROM split
        UNION
        SELECT p.head || w.plural
          FROM split p,
               LATERAL (SELECT p.last || 's' UNION SELECT p.last || 'es' UNION SELECT left(p.last, -1) || 'ies'
                        UNION SELECT left(p.last, -1) || 'ves' UNION SELECT left(p.last, -2) || 'ves'
                        UNION SELECT i.key FROM jsonb_each_text(keqa.irregular_forms()) i WHERE i.value = p.last) w(plural)
         WHERE p.phrase IN (SELECT keqa.phrase_variants(p.head || w.plural))
    )
    SELECT s.phrase, ARRAY(SELECT c.category FROM keqa.phrase_categories(s.phrase) c ORDER BY 1) FROM said s;
    GET DIAGNOSTICS names = ROW_COUNT;
    RETURN clauses + names;
END
$$;

CREATE OR REPLACE FUNCTION keqa.objects_named(phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}')
      FROM keqa.scene_graph_objects o
     WHERE o.category = ANY (keqa.named_categories($1))
$$;

CREATE OR REPLACE FUNCTION keqa.objects_with(relation text, phrase text, max_hops integer DEFAULT 1) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}')
      FROM keqa.scene_graph_objects o
     WHERE $3 >= 1 AND o.category = ANY (keqa.clause_categories($1, $2))
$$;

CREATE OR REPLACE FUNCTION keqa.categories_named(phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT keqa.named_categories($1)
$$;

CREATE OR REPLACE FUNCTION keqa.categories_with(relation text, phrase text, max_hops integer DEFAULT 1) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT CASE WHEN $3 >= 1 THEN keqa.clause_categories($1, $2) ELSE '{}' END
$$;
