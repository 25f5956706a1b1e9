-- keqa 1.2 -> 1.3: knowledge look-ups of programs read the curated K-EQA graph (migration 0013)
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.3'" to load this file. \quit

-- The curated K-EQA graph (migration 0013): the types a reviewed clause selects, found by the
-- phrase a question says ("washing dishes"), then by the stems of its words ("wash dishes"),
-- then by the entity the phrase links to. Each curated triplet is a type's own knowledge, as
-- the review states it: the IsA chains that proposed it are already followed.
CREATE FUNCTION keqa.curated_categories(relation text, phrase text) RETURNS SETOF text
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

-- The objects whose category has knowledge in the curated graph: ('UsedFor', 'cut food') -> the
-- room's knives. Curated triplets are one edge each (a type's own knowledge, as reviewed), so
-- any max_hops of 1 or more reads them all.
CREATE OR REPLACE FUNCTION keqa.objects_with(relation text, phrase text, max_hops integer DEFAULT 1) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}')
      FROM keqa.scene_graph_objects o
     WHERE $3 >= 1 AND o.category IN (SELECT keqa.curated_categories($1, $2))
$$;

-- Category sets for plan programs, from the curated graph too.
CREATE OR REPLACE FUNCTION keqa.categories_with(relation text, phrase text, max_hops integer DEFAULT 1) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT coalesce(array_agg(c ORDER BY c), '{}')
      FROM keqa.curated_categories($1, $2) c
     WHERE $3 >= 1
$$;
