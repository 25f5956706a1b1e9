-- keqa 1.3 -> 1.2: knowledge look-ups of programs read ConceptNet's K-EQA graph with the IsA closure again
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.2'" to load this file. \quit

-- The objects whose category has knowledge: ('UsedFor', 'cut food') -> the room's knives.
CREATE OR REPLACE FUNCTION keqa.objects_with(relation text, phrase text, max_hops integer DEFAULT 1) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}')
      FROM keqa.scene_graph_objects o
     WHERE o.category IN (SELECT keqa.categories_with_knowledge($1, keqa.word_to_knowledge_graph_entity($2), $3))
$$;

CREATE OR REPLACE FUNCTION keqa.categories_with(relation text, phrase text, max_hops integer DEFAULT 1) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT coalesce(array_agg(c ORDER BY c), '{}')
      FROM keqa.categories_with_knowledge($1, keqa.word_to_knowledge_graph_entity($2), $3) c
$$;

DROP FUNCTION keqa.curated_categories(relation text, phrase text);
