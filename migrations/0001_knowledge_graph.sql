-- The knowledge graph: ConceptNet entities and edges, the AI2-THOR object categories linked to
-- them, and the IsA closure above each category. Also installs the keqa extension (version 1.0),
-- whose look-up functions read these tables.
--
-- Knowledge-side tables are small and shared by every room: a distributed PostgreSQL (Citus)
-- would replicate them as reference tables.

CREATE SCHEMA IF NOT EXISTS keqa;
CREATE EXTENSION IF NOT EXISTS cube;
CREATE EXTENSION IF NOT EXISTS pg_trgm;

CREATE TABLE keqa.kg_relations (
    relation  text PRIMARY KEY CHECK (relation ~ '^/r/'),   -- '/r/UsedFor'
    name      text NOT NULL UNIQUE,                          -- 'UsedFor'
    is_symmetric boolean NOT NULL DEFAULT false
);

CREATE TABLE keqa.kg_entities (
    entity    text PRIMARY KEY CHECK (entity ~ '^/c/en/'),   -- '/c/en/cut_food'
    label     text NOT NULL,                                 -- 'cut food'
    match_key text,                                          -- keqa.phrase_key(label): stems of the words
    degree    integer NOT NULL DEFAULT 0                     -- edges at either end, all sources
);
CREATE INDEX kg_entities_label ON keqa.kg_entities (label);
CREATE INDEX kg_entities_match_key ON keqa.kg_entities (match_key);
CREATE INDEX kg_entities_label_trgm ON keqa.kg_entities USING gin (label gin_trgm_ops);

CREATE TABLE keqa.kg_edges (
    edge_id    bigint GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    head       text NOT NULL REFERENCES keqa.kg_entities ON DELETE CASCADE,
    relation   text NOT NULL REFERENCES keqa.kg_relations,
    tail       text NOT NULL REFERENCES keqa.kg_entities ON DELETE CASCADE,
    weight     real NOT NULL DEFAULT 1.0,
    restricted boolean NOT NULL DEFAULT false,   -- in the K-EQA graph: touches a type, directly or by IsA
    UNIQUE (head, relation, tail)
);
CREATE INDEX kg_edges_relation_tail ON keqa.kg_edges (relation, tail);
CREATE INDEX kg_edges_tail ON keqa.kg_edges (tail);

-- Which source files asserted an edge; an edge found in several is merged, its sources kept.
CREATE TABLE keqa.kg_edge_sources (
    edge_id      bigint NOT NULL REFERENCES keqa.kg_edges ON DELETE CASCADE,
    source       text NOT NULL,        -- 'cn100k' | 'twc' | 'aloof' | 'rdf'
    dataset      text,                 -- ConceptNet dataset, e.g. '/d/conceptnet/4/en'
    weight       real,
    license      text,
    surface_text text,
    PRIMARY KEY (edge_id, source)
);

-- Edges left out because they use an entity of an object type in another sense ("Apple", the company).
CREATE TABLE keqa.kg_rejected_edges (
    head     text NOT NULL,
    relation text NOT NULL,
    tail     text NOT NULL,
    source   text NOT NULL,
    reason   text NOT NULL,
    PRIMARY KEY (head, relation, tail, source)
);

CREATE TABLE keqa.object_categories (
    category text PRIMARY KEY,                        -- the AI2-THOR objectType: 'SaltShaker'
    label    text NOT NULL,                           -- 'salt shaker'
    entity   text REFERENCES keqa.kg_entities ON DELETE SET NULL   -- its main entity, if ConceptNet has it
);

-- The words that name a category: its name, true synonyms, and head-noun fallbacks ("lamp").
CREATE TABLE keqa.category_forms (
    category  text NOT NULL REFERENCES keqa.object_categories ON DELETE CASCADE,
    form      text NOT NULL,
    kind      text NOT NULL CHECK (kind IN ('name', 'synonym', 'fallback')),
    match_key text,
    PRIMARY KEY (category, form)
);
CREATE INDEX category_forms_form ON keqa.category_forms (form);
CREATE INDEX category_forms_match_key ON keqa.category_forms (match_key);
CREATE INDEX category_forms_form_trgm ON keqa.category_forms USING gin (form gin_trgm_ops);

CREATE TABLE keqa.category_entities (
    category text NOT NULL REFERENCES keqa.object_categories ON DELETE CASCADE,
    entity   text NOT NULL REFERENCES keqa.kg_entities ON DELETE CASCADE,
    kind     text NOT NULL CHECK (kind IN ('exact', 'fallback')),   -- a fallback counts as one IsA hop
    PRIMARY KEY (category, entity)
);

-- Every entity up to 3 IsA hops above a category, by its shortest chain.
CREATE TABLE keqa.category_isa_closure (
    category text NOT NULL REFERENCES keqa.object_categories ON DELETE CASCADE,
    ancestor text NOT NULL REFERENCES keqa.kg_entities ON DELETE CASCADE,
    hops     smallint NOT NULL CHECK (hops BETWEEN 0 AND 3),
    path     text[] NOT NULL,          -- the entities from the category's own up to the ancestor
    PRIMARY KEY (category, ancestor)
);
CREATE INDEX category_isa_closure_ancestor ON keqa.category_isa_closure (ancestor, hops);

-- The K-EQA knowledge graph as programs read it (the paper's table name); symmetric relations
-- are listed both ways.
CREATE VIEW keqa.knowledge_graph_relations AS
    SELECT e.head AS entity1, e.relation, e.tail AS entity2, e.weight
      FROM keqa.kg_edges e
     WHERE e.restricted
    UNION ALL
    SELECT e.tail, e.relation, e.head, e.weight
      FROM keqa.kg_edges e JOIN keqa.kg_relations r ON r.relation = e.relation
     WHERE e.restricted AND r.is_symmetric AND e.head <> e.tail;

-- The whole imported graph, unrestricted.
CREATE VIEW keqa.knowledge_graph_relations_all AS
    SELECT e.head AS entity1, e.relation, e.tail AS entity2, e.weight
      FROM keqa.kg_edges e
    UNION ALL
    SELECT e.tail, e.relation, e.head, e.weight
      FROM keqa.kg_edges e JOIN keqa.kg_relations r ON r.relation = e.relation
     WHERE r.is_symmetric AND e.head <> e.tail;

CREATE EXTENSION keqa VERSION '1.0' SCHEMA keqa;
