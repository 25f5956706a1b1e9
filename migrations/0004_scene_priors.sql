-- Scene priors: how often objects of one category stand in a relation to another, counted over
-- the training rooms; and the paper's joint view with the knowledge graph that plan programs read.
-- A small shared table (a Citus reference table).
-- depends: 0003_memory

CREATE TABLE keqa.scene_priors (
    object1_category text NOT NULL REFERENCES keqa.object_categories,
    relation         text NOT NULL CHECK (relation IN ('in', 'contain', 'on', 'holding', 'above', 'below', 'near')),
    object2_category text NOT NULL REFERENCES keqa.object_categories,
    count            integer NOT NULL CHECK (count > 0),
    probability      real NOT NULL CHECK (probability > 0 AND probability <= 1),
    PRIMARY KEY (object1_category, relation, object2_category)
);

CREATE VIEW keqa.scene_priori_relations_joint AS
    SELECT p.object1_category, c1.entity AS object1_entity,
           p.relation,
           p.object2_category, c2.entity AS object2_entity,
           p.count, p.probability
      FROM keqa.scene_priors p
      JOIN keqa.object_categories c1 ON c1.category = p.object1_category
      JOIN keqa.object_categories c2 ON c2.category = p.object2_category;
