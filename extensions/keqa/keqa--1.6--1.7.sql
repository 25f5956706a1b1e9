-- keqa 1.6 -> 1.7: linking that forgives form and finds meaning (sql/linking.sql, sql/knowledge.sql,
-- sql/scene_graph.sql). keqa.lemma_key compares lemmas (keqa.irregular_forms) without articles,
-- possessives or a leading "for"/"to"; keqa.phrase_link says how a phrase linked and how sure it is,
-- and links by meaning (keqa.link_by_meaning, over the sentence embeddings of migration 0020) where
-- no words match; a generic noun names every category the graph puts under it (keqa.phrase_categories),
-- which objects_named and categories_named read.
\echo Use "ALTER EXTENSION keqa UPDATE TO '1.7'" to load this file. \quit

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
-- it reaches the floor. Needs the phrase's embedding in keqa.phrase_embeddings (keqa embeds the
-- phrases programs quote before they run; `keqa kg link` too); a server without pgvector has no
-- such table, and nothing links by meaning there.
CREATE FUNCTION keqa.link_by_meaning(phrase text, relation text DEFAULT NULL)
RETURNS TABLE (entity text, label text, similarity real)
LANGUAGE plpgsql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
BEGIN
    IF to_regclass('keqa.phrase_embeddings') IS NULL THEN
        RETURN;
    END IF;
    RETURN QUERY
    SELECT t.entity, t.phrase_norm, (1 - (e.embedding OPERATOR(public.<=>) q.embedding))::real
      FROM keqa.phrase_embeddings q
      JOIN keqa.meaning_targets() t
        ON link_by_meaning.relation IS NULL OR t.relation = keqa.kg_relation(link_by_meaning.relation)
      JOIN keqa.phrase_embeddings e ON e.phrase_norm = t.phrase_norm
     WHERE q.phrase_norm = keqa.normalize_phrase(link_by_meaning.phrase)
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
CREATE OR REPLACE FUNCTION keqa.word_to_knowledge_graph_entity(phrase text) RETURNS text
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT l.entity FROM keqa.phrase_link($1) l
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

-- The curated K-EQA graph (migration 0013): the types a reviewed clause selects, found by the
-- phrase a question says ("washing dishes"), then by the lemmas and stems of its words ("wash
-- dishes", "for washing the dishes"), then by the entity its words link to, then, for a phrase whose
-- words name no clause the review judged, by the kept clause of the relation nearest in meaning
-- (keqa.link_by_meaning): a dropped clause still selects nothing. Each curated triplet is a type's
-- own knowledge, as the review states it: the IsA chains that proposed it are already followed.
CREATE OR REPLACE FUNCTION keqa.curated_categories(relation text, phrase text) RETURNS SETOF text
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

-- The objects of the categories a phrase names: "salt shakers" -> the ids of the room's SaltShaker
-- objects; "tables" -> its dining, coffee and side tables, desks and counter tops.
CREATE OR REPLACE FUNCTION keqa.objects_named(phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE SET plan_cache_mode = force_generic_plan AS $$
    SELECT coalesce(array_agg(o.object_id ORDER BY o.object_id), '{}')
      FROM keqa.scene_graph_objects o
     WHERE o.category = ANY (ARRAY(SELECT c.category FROM keqa.phrase_categories($1) c))
$$;

-- Category sets for plan programs, read against keqa.scene_priori_relations_joint.
CREATE OR REPLACE FUNCTION keqa.categories_named(phrase text) RETURNS text[]
LANGUAGE sql STABLE PARALLEL SAFE AS $$
    SELECT ARRAY(SELECT c.category FROM keqa.phrase_categories($1) c ORDER BY 1)
$$;
