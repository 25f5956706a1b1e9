-- Knowledge look-ups over the K-EQA graph with the IsA closure: which object categories have a
-- relation to an entity, themselves or through an entity up to 3 IsA hops above them.
-- max_hops counts the edges of the whole chain: "knife UsedFor cut food" is one hop;
-- "basketball IsA ball IsA game equipment" two. The default, 1, is the type's own knowledge:
-- ConceptNet's general statements ("kitchen utensil UsedFor cut food") are true of some members
-- of a class, not all, so inheriting them is a choice a program makes explicitly.

-- '/r/UsedFor', 'UsedFor' or 'used for' -> '/r/UsedFor'.
CREATE FUNCTION keqa.kg_relation(relation text) RETURNS text
LANGUAGE sql STABLE STRICT PARALLEL SAFE AS $$
    -- by its id, then its name as written (both indexed), then its name in any case and spacing
    SELECT coalesce(
        (SELECT r.relation FROM keqa.kg_relations r WHERE r.relation = $1),
        (SELECT r.relation FROM keqa.kg_relations r WHERE r.name = $1),
        (SELECT r.relation FROM keqa.kg_relations r
          WHERE lower(r.name COLLATE "C") = lower(replace(replace($1, ' ', ''), '_', '') COLLATE "C")
          ORDER BY r.relation LIMIT 1))
$$;

CREATE FUNCTION keqa.categories_with_knowledge(relation text, entity text, max_hops integer DEFAULT 1)
RETURNS SETOF text
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT DISTINCT c.category
      FROM keqa.knowledge_graph_relations k
      JOIN keqa.category_isa_closure c ON c.ancestor = k.entity1
     WHERE k.relation = keqa.kg_relation($1)
       AND k.entity2 = $2
       AND c.hops <= least($3, 4) - 1
     ORDER BY 1
$$;

CREATE FUNCTION keqa.category_has_knowledge(category text, relation text, entity text, max_hops integer DEFAULT 1)
RETURNS boolean
LANGUAGE sql STABLE STRICT PARALLEL SAFE AS $$
    SELECT EXISTS (
        SELECT 1
          FROM keqa.category_isa_closure c
          JOIN keqa.knowledge_graph_relations k ON k.entity1 = c.ancestor
         WHERE c.category = $1
           AND k.relation = keqa.kg_relation($2)
           AND k.entity2 = $3
           AND c.hops <= least($4, 4) - 1)
$$;

-- Why a category has the knowledge: the shortest chain for each category, as text.
CREATE FUNCTION keqa.knowledge_paths(relation text, entity text, max_hops integer DEFAULT 1)
RETURNS TABLE (category text, hops integer, path text)
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT DISTINCT ON (c.category)
           c.category, c.hops + 1,
           c.category || ': ' || array_to_string(
               array(SELECT e.label FROM unnest(c.path) WITH ORDINALITY AS p(entity, n)
                       JOIN keqa.kg_entities e ON e.entity = p.entity ORDER BY p.n),
               ' -IsA-> ')
           || ' -' || r.name || '-> ' || t.label
      FROM keqa.knowledge_graph_relations k
      JOIN keqa.category_isa_closure c ON c.ancestor = k.entity1
      JOIN keqa.kg_relations r ON r.relation = k.relation
      JOIN keqa.kg_entities t ON t.entity = k.entity2
     WHERE k.relation = keqa.kg_relation($1)
       AND k.entity2 = $2
       AND c.hops <= least($3, 4) - 1
     ORDER BY c.category, c.hops, c.path
$$;

-- The curated K-EQA graph (migration 0013): the types a reviewed clause selects, found by the
-- phrase a question says ("washing dishes"), then by the lemmas and stems of its words ("wash
-- dishes", "for washing the dishes"), then by the entity its words link to, then, for a phrase whose
-- words name no clause the review judged, by the kept clause of the relation nearest in meaning
-- (keqa.link_by_meaning): a dropped clause still selects nothing. Each curated triplet is a type's
-- own knowledge, as the review states it: the IsA chains that proposed it are already followed.
CREATE FUNCTION keqa.curated_categories(relation text, phrase text) RETURNS SETOF text
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    -- the relation, the phrase's variants and the entity, each found once; then the entity's types
    WITH q AS MATERIALIZED (
        SELECT keqa.kg_relation($1) AS relation, keqa.normalize_phrase($2) AS norm,
               ARRAY(SELECT keqa.phrase_variants($2)) AS variants
    ), w AS MATERIALIZED (
        SELECT l.entity FROM q, keqa.phrase_link($2, q.relation) l
    ), l AS MATERIALIZED (
        SELECT q.relation, coalesce(
            (SELECT k.entity FROM keqa.kg_curated_clauses k
              WHERE k.verdict = 'keep' AND k.relation = q.relation AND k.phrase_norm = ANY (q.variants)
              ORDER BY (k.phrase_norm = q.norm) DESC, k.entity LIMIT 1),
            (SELECT k.entity FROM keqa.kg_curated_clauses k
              WHERE k.verdict = 'keep' AND k.relation = q.relation
                AND k.lemma_key = ANY (ARRAY(SELECT keqa.lemma_key(v) FROM unnest(q.variants) AS v))
              ORDER BY k.entity LIMIT 1),
            -- the entity its words link to, where the review judged its clause, kept or dropped
            (SELECT w.entity FROM w WHERE EXISTS (SELECT FROM keqa.kg_curated_clauses k
                                                   WHERE k.relation = q.relation AND k.entity = w.entity)),
            (SELECT m.entity FROM keqa.link_by_meaning($2, q.relation) m)) AS entity
          FROM q
    )
    SELECT g.category
      FROM l JOIN keqa.knowledge_graph_curated g ON g.relation = l.relation AND g.entity = l.entity
     ORDER BY 1
$$;
