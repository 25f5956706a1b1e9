-- The curated K-EQA knowledge graph: the review of every candidate knowledge clause (kept or
-- dropped, why, the phrase as questions say it, the types a person would include) and the
-- (type, relation, entity) triplets it keeps, which the extension 1.3's objects_with reads.
-- The review is data shipped with keqa (keqa/kg/curated/clauses.tsv); `keqa kg import` loads it.
-- depends: 0012_memory_segments

CREATE TABLE keqa.kg_curated_clauses (
    relation            text NOT NULL REFERENCES keqa.kg_relations,
    entity              text NOT NULL CHECK (entity ~ '^/c/en/'),   -- the ConceptNet entity it came from
    verdict             text NOT NULL CHECK (verdict IN ('keep', 'drop')),
    phrase              text,              -- as a question says it ("washing dishes"); kept clauses
    phrase_norm         text,              -- keqa.normalize_phrase(phrase)
    phrase_key          text,              -- keqa.phrase_key(phrase): the stems of its words
    categories          text[] NOT NULL,   -- the types a person would include (kept clauses)
    proposed_phrase     text NOT NULL,     -- ConceptNet's label
    proposed_categories text[] NOT NULL,   -- the types ConceptNet links to it, own edges or IsA chains
    reason              text NOT NULL,
    PRIMARY KEY (relation, entity),
    CHECK (verdict = 'drop' OR (phrase IS NOT NULL AND cardinality(categories) > 0))
);
CREATE INDEX kg_curated_clauses_phrase ON keqa.kg_curated_clauses (relation, phrase_norm) WHERE verdict = 'keep';
CREATE INDEX kg_curated_clauses_key ON keqa.kg_curated_clauses (relation, phrase_key) WHERE verdict = 'keep';

-- The paper's hand-filtered triplets: one row per type a kept clause selects.
CREATE TABLE keqa.knowledge_graph_curated (
    category text NOT NULL REFERENCES keqa.object_categories ON DELETE CASCADE,
    relation text NOT NULL,
    entity   text NOT NULL,
    phrase   text NOT NULL,
    origin   text NOT NULL CHECK (origin IN ('conceptnet', 'review')),   -- proposed by ConceptNet, or added by the review
    PRIMARY KEY (relation, entity, category),
    FOREIGN KEY (relation, entity) REFERENCES keqa.kg_curated_clauses ON DELETE CASCADE
);
CREATE INDEX knowledge_graph_curated_category ON keqa.knowledge_graph_curated (category);

GRANT SELECT ON keqa.kg_curated_clauses, keqa.knowledge_graph_curated TO keqa_reader;

ALTER EXTENSION keqa UPDATE TO '1.3';
