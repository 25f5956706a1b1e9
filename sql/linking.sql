-- Linking words to the graphs: a phrase as a question says it ("a game", "the apples",
-- "paper towel roll", "for brushing teeth") to its ConceptNet entity or its AI2-THOR object categories.
-- Matching goes from strict to loose: the phrase or its singular (exact), then the same lemmas and
-- word stems (lemma), then trigram similarity (spelling), then, where keqa has the phrase's sentence
-- embedding (pgvector, migration 0020), the graph phrase nearest in meaning above a floor (meaning).
-- Nothing close enough gives NULL. A phrase's variants are made once per look-up and every step
-- reads them. The look-ups keep generic plans (plan_cache_mode): planning them anew for every
-- phrase cost more than running them.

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
LANGUAGE plpgsql IMMUTABLE STRICT PARALLEL SAFE ROWS 4 AS $$
DECLARE
    norm text := keqa.normalize_phrase(phrase);
    head text;
    last text;
    found text[];
BEGIN
    IF norm IS NULL THEN
        RETURN;
    END IF;
    head := coalesce(substring(norm FROM '^(.* )[^ ]+$'), '');
    last := substring(norm FROM '([^ ]+)$');
    found := ARRAY[norm, head || CASE last
        WHEN 'knives' THEN 'knife' WHEN 'wives' THEN 'wife' WHEN 'lives' THEN 'life' WHEN 'leaves' THEN 'leaf'
        WHEN 'loaves' THEN 'loaf' WHEN 'shelves' THEN 'shelf' WHEN 'halves' THEN 'half' WHEN 'wolves' THEN 'wolf'
        WHEN 'men' THEN 'man' WHEN 'women' THEN 'woman' WHEN 'children' THEN 'child' WHEN 'feet' THEN 'foot'
        WHEN 'teeth' THEN 'tooth' WHEN 'geese' THEN 'goose' WHEN 'mice' THEN 'mouse' WHEN 'people' THEN 'person'
        WHEN 'dice' THEN 'die' WHEN 'cacti' THEN 'cactus' WHEN 'fungi' THEN 'fungus' WHEN 'oxen' THEN 'ox' END];
    IF last ~ '[^aeiou]ies$' THEN
        found := found || (head || left(last, -3) || 'y');
    END IF;
    IF last ~ 'ves$' THEN
        found := found || (head || left(last, -3) || 'f') || (head || left(last, -3) || 'fe');
    END IF;
    IF last ~ '(s|x|z|ch|sh|o)es$' THEN
        found := found || (head || left(last, -2));
    END IF;
    IF last ~ '[^su]s$' AND length(last) > 2 THEN
        found := found || (head || left(last, -1));
    END IF;
    RETURN QUERY SELECT DISTINCT v FROM unnest(found) AS v WHERE v IS NOT NULL ORDER BY v;
END
$$;

-- Irregular inflections of the words of the phrases keqa links (kept clauses, their entities, the
-- categories' names and entities), whose english_stem differs from their lemma's, form -> lemma:
-- "kept" -> "keep", "teeth" -> "tooth". A form that is a base form itself ("left") means itself; a
-- regular form has its lemma's stem already. Written by keqa.kg.lemmas from lemminflect's noun and
-- verb inflections (tests/test_linking.py checks they agree).
CREATE FUNCTION keqa.irregular_forms() RETURNS jsonb
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$
    SELECT '{
      "apparati": "apparatus", "ate": "eat", "auditoria": "auditorium", "became": "become",
      "beeves": "beef", "beings": "being", "blew": "blow", "blown": "blow", "blued": "blue",
      "bluing": "blue", "bookshelves": "bookshelf", "borne": "bear", "bought": "buy", "bras": "bra",
      "bred": "breed", "built": "build", "burnt": "burn", "bused": "bus", "buses": "bus",
      "busing": "bus", "bussed": "bus", "busses": "bus", "bussing": "bus", "came": "come",
      "canvased": "canvas", "canvases": "canvas", "canvasing": "canvas", "caught": "catch",
      "children": "child", "clued": "clue", "cluing": "clue", "could": "can", "did": "do",
      "does": "do", "doings": "doing", "drank": "drink", "dreamt": "dream", "drew": "draw",
      "dustmen": "dustman", "dwelt": "dwell", "eaten": "eat", "evidenced": "evidence",
      "evidencing": "evidence", "excreta": "excretion", "exes": "ex", "experiencing": "experience",
      "fed": "feed", "feet": "foot", "foci": "focus", "focussed": "focus", "focusses": "focus",
      "focussing": "focus", "fought": "fight", "freed": "free", "froze": "freeze", "fuelled": "fuel",
      "fuelling": "fuel", "gases": "gas", "gassed": "gas", "gasses": "gas", "gassing": "gas",
      "gave": "give", "goes": "go", "gone": "go", "got": "get", "gotten": "get", "grew": "grow",
      "grown": "grow", "gymnasia": "gymnasium", "had": "have", "halves": "half", "has": "have",
      "having": "have", "held": "hold", "hid": "hide", "hidden": "hide", "hung": "hang",
      "indices": "index", "kept": "keep", "knew": "know", "knives": "knife", "laid": "lay",
      "learnt": "learn", "leaves": "leaf", "led": "lead", "lit": "light", "lives": "life",
      "made": "make", "meatloaves": "meatloaf", "men": "man", "met": "meet", "monies": "money",
      "ova": "ovum", "peed": "pee", "phenomena": "phenomenon", "queued": "queue", "queuing": "queue",
      "ran": "run", "rang": "ring", "ridden": "ride", "risen": "rise", "rode": "ride",
      "rooves": "roof", "sank": "sink", "sat": "sit", "sawn": "saw", "seen": "see", "selves": "self",
      "sent": "send", "shat": "shit", "shelves": "shelf", "shod": "shoe", "shoed": "shoe",
      "shone": "shine", "shown": "show", "skiis": "ski", "slept": "sleep", "spas": "spa",
      "spectra": "spectrum", "sped": "speed", "spilt": "spill", "stadia": "stadium", "stood": "stand",
      "strata": "stratum", "strung": "string", "stuffed": "stuff", "sunk": "sink", "swam": "swim",
      "swum": "swim", "taken": "take", "taught": "teach", "teeth": "tooth", "threw": "throw",
      "thrown": "throw", "told": "tell", "took": "take", "tori": "torus", "treed": "tree",
      "tubera": "tuber", "vacua": "vacuum", "warehoused": "warehouse", "went": "go", "whies": "why",
      "woke": "wake", "woken": "wake", "women": "woman", "wove": "weave", "woven": "weave",
      "written": "write", "wrote": "write"
    }'::jsonb
$$;

-- The stems of the words of a phrase, as english_stem gives them; a stop word stays itself.
CREATE FUNCTION keqa.phrase_key(phrase text) RETURNS text
LANGUAGE sql STABLE STRICT PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT string_agg(coalesce((ts_lexize('english_stem', word))[1], word), ' ' ORDER BY n)
      FROM regexp_split_to_table(keqa.normalize_phrase(phrase), ' ') WITH ORDINALITY AS t(word, n)
$$;

-- The key two phrases that say the same words in any form share (kg_entities.lemma_key and
-- kg_curated_clauses.lemma_key, migration 0020): each word's lemma's stem, as english_stem gives
-- it (a stop word stays itself), without articles and possessives ("dry your hair" = "dry hair"; not
-- "its", which is also "it's" without its apostrophe) or a leading "for" or "to" of purpose ("for
-- baking" = "bake", "to brush teeth" = "brushing teeth").
CREATE FUNCTION keqa.lemma_key(phrase text) RETURNS text
LANGUAGE sql STABLE STRICT PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT string_agg(coalesce((ts_lexize('english_stem', w.lemma))[1], w.lemma), ' ' ORDER BY w.n)
      FROM (SELECT t.n, coalesce(keqa.irregular_forms() ->> t.word, t.word) AS lemma
              FROM regexp_split_to_table(regexp_replace(keqa.normalize_phrase(phrase), '^(for|to) (?=.)', ''), ' ')
                   WITH ORDINALITY AS t(word, n)
             WHERE t.word NOT IN ('a', 'an', 'the', 'my', 'your', 'his', 'her', 'our', 'their', 'ones',
                                  'someones', 'somebodys')) w
$$;

-- Linking by meaning: the similarity (cosine, of all-MiniLM-L6-v2's sentence embeddings) a graph
-- phrase must reach to say the same as a question's phrase. Chosen on the graph's own phrases by
-- bench/bench_meaning_floor.py (see its rule); the robustness sets only measure it.
CREATE FUNCTION keqa.meaning_floor() RETURNS real
LANGUAGE sql IMMUTABLE PARALLEL SAFE AS $$ SELECT 0.71::real $$;

-- The graph phrases linking by meaning chooses among: each kept curated clause's phrase and its
-- entity's label (for the clause's relation), and the labels of the categories' entities (no relation).
CREATE FUNCTION keqa.meaning_targets() RETURNS TABLE (relation text, entity text, phrase_norm text)
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT k.relation, k.entity, k.phrase_norm FROM keqa.kg_curated_clauses k WHERE k.verdict = 'keep'
    UNION
    SELECT k.relation, k.entity, keqa.normalize_phrase(e.label)
      FROM keqa.kg_curated_clauses k JOIN keqa.kg_entities e ON e.entity = k.entity WHERE k.verdict = 'keep'
    UNION
    SELECT NULL, c.entity, keqa.normalize_phrase(e.label)
      FROM keqa.category_entities c JOIN keqa.kg_entities e ON e.entity = c.entity
$$;

-- The graph phrase nearest in meaning to a phrase (among a relation's clauses, or all targets), if
-- it reaches the floor. The phrase's embedding is the graph's own (keqa.phrase_embeddings, where
-- keqa embeds the graph's phrases) or one the caller set for its transaction in the setting
-- keqa.asked_meaning, a JSON object of normalized phrase to vector: keqa embeds the phrases a program
-- quotes before it runs, so what a question says is never written to the database. A server without
-- pgvector has no embeddings table, and nothing links by meaning there.
CREATE FUNCTION keqa.link_by_meaning(phrase text, relation text DEFAULT NULL)
RETURNS TABLE (entity text, label text, similarity real)
LANGUAGE plpgsql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
BEGIN
    IF to_regclass('keqa.phrase_embeddings') IS NULL THEN
        RETURN;
    END IF;
    RETURN QUERY
    WITH q AS (
        SELECT coalesce(
            (SELECT p.embedding FROM keqa.phrase_embeddings p
              WHERE p.phrase_norm = keqa.normalize_phrase(link_by_meaning.phrase)),
            (nullif(current_setting('keqa.asked_meaning', true), '')::jsonb
                ->> keqa.normalize_phrase(link_by_meaning.phrase))::public.vector) AS embedding)
    SELECT t.entity, t.phrase_norm, (1 - (e.embedding OPERATOR(public.<=>) q.embedding))::real
      FROM q
      JOIN keqa.meaning_targets() t
        ON link_by_meaning.relation IS NULL OR t.relation = keqa.kg_relation(link_by_meaning.relation)
      JOIN keqa.phrase_embeddings e ON e.phrase_norm = t.phrase_norm
     WHERE q.embedding IS NOT NULL
       AND 1 - (e.embedding OPERATOR(public.<=>) q.embedding) >= keqa.meaning_floor()
     ORDER BY e.embedding OPERATOR(public.<=>) q.embedding, t.entity
     LIMIT 1;
END
$$;

-- How a phrase links to an entity: the entity, the graph's words it matched, how (exact, lemma,
-- spelling, meaning) and how sure (1 for words; the similarity for spelling and meaning). Among
-- entities that match equally, the best connected wins. With a relation, linking by meaning keeps
-- to that relation's clauses.
CREATE FUNCTION keqa.phrase_link(phrase text, relation text DEFAULT NULL)
RETURNS TABLE (entity text, label text, how text, similarity real)
LANGUAGE plpgsql STABLE PARALLEL SAFE
-- the trigram index then skips what could never pass the 0.6 test below
SET pg_trgm.similarity_threshold = 0.6 SET plan_cache_mode = force_generic_plan AS $$
DECLARE
    norm     text := keqa.normalize_phrase(phrase);
    variants text[];
BEGIN
    IF norm IS NULL THEN
        RETURN;
    END IF;
    variants := ARRAY(SELECT keqa.phrase_variants(norm));
    RETURN QUERY
    SELECT e.entity, e.label, CASE WHEN e.label = norm THEN 'exact' ELSE 'lemma' END, 1::real
      FROM keqa.kg_entities e
     WHERE e.label = ANY (variants)
     ORDER BY e.degree DESC, (e.label = norm) DESC, e.entity
     LIMIT 1;
    IF FOUND THEN
        RETURN;
    END IF;
    RETURN QUERY
    SELECT e.entity, e.label, 'lemma', 1::real
      FROM keqa.kg_entities e
     WHERE e.lemma_key = ANY (ARRAY(SELECT keqa.lemma_key(v) FROM unnest(variants) AS v))
     ORDER BY e.degree DESC, length(e.label), e.entity
     LIMIT 1;
    IF FOUND THEN
        RETURN;
    END IF;
    IF length(norm) >= 3 THEN
        RETURN QUERY
        SELECT e.entity, e.label, 'spelling', similarity(e.label, norm)
          FROM keqa.kg_entities e
         WHERE e.label % norm AND similarity(e.label, norm) >= 0.6
         ORDER BY similarity(e.label, norm) DESC, e.degree DESC, e.entity
         LIMIT 1;
        IF FOUND THEN
            RETURN;
        END IF;
    END IF;
    RETURN QUERY
    SELECT m.entity, m.label, 'meaning', m.similarity FROM keqa.link_by_meaning(norm, relation) m;
END
$$;

-- "a game" -> '/c/en/game'.
CREATE FUNCTION keqa.word_to_knowledge_graph_entity(phrase text) RETURNS text
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT l.entity FROM keqa.phrase_link($1) l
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


-- The categories a phrase names, and how: the one category it names ("pillows" -> Pillow: name);
-- for a generic noun, every category the knowledge graph puts under it: the types of the reviewed
-- IsA clause it says ("seat": reviewed), else the categories one IsA edge below the entity its
-- words name, from the entity of a category's name or of its head noun ("table" -> CoffeeTable,
-- CounterTop, Desk, DiningTable, SideTable; "light" -> Candle and, by "lamp", the lamps: generic).
-- Longer IsA chains wander ("computer" two edges up has the blinds, by "screen"). Object names link
-- by their words only: a name nothing matches ("a knife'); DROP TABLE ...") names no object.
CREATE FUNCTION keqa.phrase_categories(phrase text) RETURNS TABLE (category text, how text)
LANGUAGE plpgsql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
DECLARE
    one      text := keqa.word_to_scene_object_category(phrase);
    norm     text := keqa.normalize_phrase(phrase);
    variants text[];
    keys     text[];
    linked   record;
BEGIN
    IF one IS NOT NULL THEN
        RETURN QUERY SELECT one, 'name';
        RETURN;
    END IF;
    IF norm IS NULL THEN
        RETURN;
    END IF;
    variants := ARRAY(SELECT keqa.phrase_variants(norm));
    keys := ARRAY(SELECT keqa.lemma_key(v) FROM unnest(variants) AS v);
    RETURN QUERY
    SELECT DISTINCT g.category, 'reviewed'
      FROM keqa.kg_curated_clauses k
      JOIN keqa.knowledge_graph_curated g ON g.relation = k.relation AND g.entity = k.entity
     WHERE k.verdict = 'keep' AND k.relation = '/r/IsA' AND (k.phrase_norm = ANY (variants) OR k.lemma_key = ANY (keys))
     ORDER BY 1;
    IF FOUND THEN
        RETURN;
    END IF;
    SELECT * INTO linked FROM keqa.phrase_link(norm) l WHERE l.how <> 'meaning' LIMIT 1;
    RETURN QUERY
    SELECT c.category, 'generic' FROM (
        SELECT f.category FROM keqa.category_forms f WHERE f.kind = 'fallback' AND f.form = ANY (variants)
        UNION
        SELECT e.category FROM keqa.category_entities e
         WHERE linked.how IN ('exact', 'lemma') AND e.entity = linked.entity AND e.kind = 'fallback'
        UNION
        SELECT e.category FROM keqa.category_entities e
          JOIN keqa.knowledge_graph_relations k ON k.entity1 = e.entity AND k.relation = '/r/IsA'
         WHERE linked.how IN ('exact', 'lemma') AND k.entity2 = linked.entity) c
     ORDER BY 1;
END
$$;

-- Linking once: what phrase_categories and curated_categories give the phrases the graph and the
-- categories know, kept in keqa.linked_names and keqa.linked_clauses (migration 0025) so that a
-- program reads one row where it linked anew. keqa.link_phrases() fills them after an import;
-- migration 0025's triggers empty them whenever a table linking reads changes, and an empty or
-- missing row links anew, with the same result. A name's categories never come from linking by
-- meaning, and a kept clause's own phrase always finds its clause by words, so what is kept holds
-- whatever embeddings the graph has.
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

-- The phrases kept: every kept clause's phrase under its relation's name (as programs write it:
-- 'UsedFor'); as names, every category's forms, every reviewed IsA clause's phrase, every entity one
-- IsA edge above a category's entity ("furniture"), and each of those with the plurals of its last
-- word that phrase_variants reads back to it ("tables", "knives"). How many rows it wrote.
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
