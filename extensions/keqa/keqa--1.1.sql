-- keqa extension 1.1 (released; frozen: never edit a released script, add an upgrade instead)
\echo Use "CREATE EXTENSION keqa" to load this file. \quit

-- ---- knowledge.sql ----
-- Knowledge look-ups over the K-EQA graph with the IsA closure: which object categories have a
-- relation to an entity, themselves or through an entity up to 3 IsA hops above them.
-- max_hops counts the edges of the whole chain: "knife UsedFor cut food" is one hop;
-- "basketball IsA ball IsA game equipment" two. The default, 1, is the type's own knowledge:
-- ConceptNet's general statements ("kitchen utensil UsedFor cut food") are true of some members
-- of a class, not all, so inheriting them is a choice a program makes explicitly.

-- '/r/UsedFor', 'UsedFor' or 'used for' -> '/r/UsedFor'.
CREATE FUNCTION keqa.kg_relation(relation text) RETURNS text
LANGUAGE sql STABLE STRICT PARALLEL SAFE AS $$
    SELECT r.relation
      FROM keqa.kg_relations r
     WHERE r.relation = $1
        OR lower(r.name) = lower(replace(replace($1, ' ', ''), '_', ''))
     ORDER BY (r.relation = $1) DESC
     LIMIT 1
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

-- ---- linking.sql ----
-- Linking words to the graphs: a phrase as a question says it ("a game", "the apples",
-- "paper towel roll") to its ConceptNet entity or its AI2-THOR object category.
-- Matching goes from strict to loose: the phrase or its singular, then the same word stems
-- (PostgreSQL's english_stem), then trigram similarity. Nothing close enough gives NULL.

-- Lower case, ASCII letters and digits only, single spaces, no leading articles or determiners
-- ("some of the pens" -> "pens").
-- The same on every server: no locale-dependent character classes.
CREATE FUNCTION keqa.normalize_phrase(phrase text) RETURNS text
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT CASE WHEN length(phrase) > 200 THEN NULL ELSE nullif(
        regexp_replace(
            btrim(regexp_replace(
                regexp_replace(lower(replace(phrase, '''', '')), '[^a-z0-9]+', ' ', 'g'),
                ' +', ' ', 'g')),
            '^((a|an|the|some|any|all|each|every|this|that|these|those|my|your|his|her|its|our|their|of) )+', ''),
        '') END
$$;

-- The phrase and the singular forms its last word may have ("knives" -> "knife", "cookies" ->
-- "cookie" or "cooky"). Callers keep the variants that exist in their vocabulary.
CREATE FUNCTION keqa.phrase_variants(phrase text) RETURNS SETOF text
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

-- The stems of the words of a phrase, as english_stem gives them; a stop word stays itself.
CREATE FUNCTION keqa.phrase_key(phrase text) RETURNS text
LANGUAGE sql STABLE STRICT PARALLEL SAFE AS $$
    SELECT string_agg(coalesce((ts_lexize('english_stem', word))[1], word), ' ' ORDER BY n)
      FROM regexp_split_to_table(keqa.normalize_phrase(phrase), ' ') WITH ORDINALITY AS t(word, n)
$$;

-- "a game" -> '/c/en/game'. Among entities that match equally, the best connected wins.
CREATE FUNCTION keqa.word_to_knowledge_graph_entity(phrase text) RETURNS text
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

-- "pillows" -> 'Pillow', "tv" -> 'Television'. A head-noun fallback ("lamp") counts only when
-- one category alone claims it.
CREATE FUNCTION keqa.word_to_scene_object_category(phrase text) RETURNS text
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

-- ---- spatial.sql ----
-- The spatial predicates of the K-EQA scene graph (Tan et al.), over 3D boxes as cube values in
-- AI2-THOR's axes: x and z on the floor, y up, metres. The same relations hold between a voxel
-- (a point) and a box, so the planner can ask which unseen space could hold a relevant object.
-- Which categories count as containers (in) or surfaces (on) is the caller's to say: these
-- predicates are the geometry.

-- Distance between the top-down (x, z) rectangles of two boxes; 0 when they overlap.
CREATE FUNCTION keqa.box_footprint_distance(a cube, b cube) RETURNS double precision
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT sqrt(
        greatest(cube_ll_coord(a, 1) - cube_ur_coord(b, 1), cube_ll_coord(b, 1) - cube_ur_coord(a, 1), 0) ^ 2 +
        greatest(cube_ll_coord(a, 3) - cube_ur_coord(b, 3), cube_ll_coord(b, 3) - cube_ur_coord(a, 3), 0) ^ 2)
$$;

CREATE FUNCTION keqa.box_volume(a cube) RETURNS double precision
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT (cube_ur_coord(a, 1) - cube_ll_coord(a, 1))
         * (cube_ur_coord(a, 2) - cube_ll_coord(a, 2))
         * (cube_ur_coord(a, 3) - cube_ll_coord(a, 3))
$$;

-- Near: the boxes are closer than the threshold (0.25 m). Symmetric. (Callers leave out the pair
-- of an object with itself: two objects may share a box.)
CREATE FUNCTION keqa.box_near(a cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT cube_distance(a, b) < threshold
$$;

-- A rests in or on B (Contain/In for a container B, Holding/On for a surface B): the boxes
-- overlap (touching counts, within tolerance), A's footprint centre lies over B's footprint,
-- A does not reach below B's bottom, and A is the smaller.
CREATE FUNCTION keqa.box_supported_by(a cube, b cube, tolerance double precision DEFAULT 0.02) RETURNS boolean
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT cube_distance(a, b) <= tolerance
       AND (cube_ll_coord(a, 1) + cube_ur_coord(a, 1)) / 2 BETWEEN cube_ll_coord(b, 1) AND cube_ur_coord(b, 1)
       AND (cube_ll_coord(a, 3) + cube_ur_coord(a, 3)) / 2 BETWEEN cube_ll_coord(b, 3) AND cube_ur_coord(b, 3)
       AND cube_ll_coord(a, 2) >= cube_ll_coord(b, 2) - tolerance
       AND keqa.box_volume(a) < keqa.box_volume(b)
$$;

-- Above: the footprints overlap or are within the threshold, and B's top is below A's bottom.
CREATE FUNCTION keqa.box_above(a cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT keqa.box_footprint_distance(a, b) <= threshold
       AND cube_ur_coord(b, 2) <= cube_ll_coord(a, 2)
$$;

CREATE FUNCTION keqa.box_below(a cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT keqa.box_above(b, a, threshold)
$$;

-- A voxel (a point) inside a box.
CREATE FUNCTION keqa.point_in(p cube, b cube) RETURNS boolean
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT cube_contains(b, p)
$$;

-- A voxel on a box: over its footprint, in the layer up to the threshold above its top face.
CREATE FUNCTION keqa.point_on(p cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT keqa.box_footprint_distance(p, b) = 0
       AND cube_ll_coord(p, 2) >= cube_ur_coord(b, 2)
       AND cube_ll_coord(p, 2) <= cube_ur_coord(b, 2) + threshold
$$;

-- A voxel above a box: within the threshold of its footprint and more than the threshold higher
-- than its top.
CREATE FUNCTION keqa.point_above(p cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT keqa.box_footprint_distance(p, b) <= threshold
       AND cube_ll_coord(p, 2) > cube_ur_coord(b, 2) + threshold
$$;

-- A voxel below a box: within the threshold of its footprint and lower than its bottom.
CREATE FUNCTION keqa.point_below(p cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT keqa.box_footprint_distance(p, b) <= threshold
       AND cube_ur_coord(p, 2) < cube_ll_coord(b, 2)
$$;

CREATE FUNCTION keqa.point_near(p cube, b cube, threshold double precision DEFAULT 0.25) RETURNS boolean
LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE AS $$
    SELECT cube_distance(p, b) < threshold
$$;
