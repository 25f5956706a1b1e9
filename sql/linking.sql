-- Linking words to the graphs: a phrase as a question says it ("a game", "the apples",
-- "paper towel roll") to its ConceptNet entity or its AI2-THOR object category.
-- Matching goes from strict to loose: the phrase or its singular, then the same word stems
-- (PostgreSQL's english_stem), then trigram similarity. Nothing close enough gives NULL.
-- A phrase's variants are made once per look-up and every step reads them. The look-ups keep
-- generic plans (plan_cache_mode): planning them anew for every phrase cost more than running them.

-- Lower case, ASCII letters and digits only, single spaces, no leading articles or determiners
-- ("some of the pens" -> "pens").
-- The same on every server: no locale-dependent character classes. Not STRICT (NULL gives NULL
-- all the same), so PostgreSQL inlines it into its callers.
CREATE FUNCTION keqa.normalize_phrase(phrase text) RETURNS text
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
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

-- The stems of the words of a phrase, as english_stem gives them; a stop word stays itself.
CREATE FUNCTION keqa.phrase_key(phrase text) RETURNS text
LANGUAGE sql STABLE STRICT PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT string_agg(coalesce((ts_lexize('english_stem', word))[1], word), ' ' ORDER BY n)
      FROM regexp_split_to_table(keqa.normalize_phrase(phrase), ' ') WITH ORDINALITY AS t(word, n)
$$;

-- "a game" -> '/c/en/game'. Among entities that match equally, the best connected wins.
CREATE FUNCTION keqa.word_to_knowledge_graph_entity(phrase text) RETURNS text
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

-- "pillows" -> 'Pillow', "tv" -> 'Television'. A head-noun fallback ("lamp") counts only when
-- one category alone claims it.
CREATE FUNCTION keqa.word_to_scene_object_category(phrase text) RETURNS text
LANGUAGE plpgsql STABLE PARALLEL SAFE
-- the trigram index then skips what could never pass the 0.6 test below
SET pg_trgm.similarity_threshold = 0.6 SET plan_cache_mode = force_generic_plan AS $$
DECLARE
    norm     text := keqa.normalize_phrase(phrase);
    variants text[];
    found    text;
    claimed  boolean;
BEGIN
    IF norm IS NULL THEN
        RETURN NULL;
    END IF;
    variants := ARRAY(SELECT keqa.phrase_variants(norm));
    SELECT f.category INTO found
      FROM keqa.category_forms f
     WHERE f.kind <> 'fallback' AND f.form = ANY (variants)
     ORDER BY (f.form = norm) DESC, (f.kind = 'name') DESC, f.category
     LIMIT 1;
    IF found IS NULL THEN
        SELECT CASE WHEN count(DISTINCT f.category) = 1 THEN min(f.category) END, count(*) > 0
          INTO found, claimed
          FROM keqa.category_forms f
         WHERE f.kind = 'fallback' AND f.form = ANY (variants);
        IF claimed AND found IS NULL THEN
            RETURN NULL;  -- a known word of several categories ("table"): no guess
        END IF;
    END IF;
    IF found IS NULL THEN
        SELECT f.category INTO found
          FROM keqa.category_forms f
         WHERE f.kind <> 'fallback'
           AND f.match_key = ANY (ARRAY(SELECT keqa.phrase_key(v) FROM unnest(variants) AS v))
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
