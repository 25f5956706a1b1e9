-- The scene graph a program reads: the room (and, later, the memory run) a session has chosen,
-- through views, and the facts about object types that building rooms and relations needs.
-- Installs the keqa extension 1.2, whose object-set functions read these views.
-- depends: 0006_keqa_extension_1_1

-- Walls, floor and ceiling are no objects of questions.
ALTER TABLE keqa.object_categories ADD COLUMN structural boolean NOT NULL DEFAULT false;

-- Receptacle types and whether objects rest in them (Fridge, Bowl) or on them (CounterTop, Bed).
CREATE TABLE keqa.category_receptacles (
    category text PRIMARY KEY REFERENCES keqa.object_categories ON DELETE CASCADE,
    kind     text NOT NULL CHECK (kind IN ('in', 'on')),
    source   text NOT NULL            -- which list of the data says so
);

-- In how many of the 30 FloorPlans of a room type a category occurs: the objects "possible in
-- the room type" that questions are asked about.
CREATE TABLE keqa.category_room_types (
    category   text NOT NULL REFERENCES keqa.object_categories ON DELETE CASCADE,
    room_type  text NOT NULL CHECK (room_type IN ('kitchen', 'living_room', 'bedroom', 'bathroom')),
    floorplans integer NOT NULL CHECK (floorplans BETWEEN 1 AND 30),
    PRIMARY KEY (category, room_type)
);

-- Where an object of a room comes from: the FloorPlan's default pose, a pose of the layout's
-- re-randomisation, or an object added to randomise quantities.
ALTER TABLE keqa.scene_objects ADD COLUMN placement text NOT NULL DEFAULT 'default'
    CHECK (placement IN ('default', 'moved', 'added'));

-- The graph of the session's room. keqa.graph says which: 'gt' (the default) is the ground
-- truth; 'memory' is what run keqa.run has perceived.
CREATE VIEW keqa.scene_graph_objects AS
    SELECT o.object_id, o.category, o.box
      FROM keqa.scene_objects o JOIN keqa.object_categories c ON c.category = o.category
     WHERE o.room_id = current_setting('keqa.room')
       AND coalesce(nullif(current_setting('keqa.graph', true), ''), 'gt') = 'gt'
       AND NOT c.structural
    UNION ALL
    SELECT p.object_id, p.category, p.box
      FROM keqa.perceived_objects p JOIN keqa.object_categories c ON c.category = p.category
     WHERE p.room_id = current_setting('keqa.room')
       AND current_setting('keqa.graph', true) = 'memory'
       AND p.run_id::text = current_setting('keqa.run', true)
       AND NOT c.structural;

CREATE VIEW keqa.scene_graph_relations AS
    SELECT r.subject_id, r.relation, r.object_id
      FROM keqa.scene_relations r
     WHERE r.room_id = current_setting('keqa.room')
       AND coalesce(nullif(current_setting('keqa.graph', true), ''), 'gt') = 'gt'
    UNION ALL
    SELECT r.subject_id, r.relation, r.object_id
      FROM keqa.perceived_relations r
     WHERE r.room_id = current_setting('keqa.room')
       AND current_setting('keqa.graph', true) = 'memory'
       AND r.run_id::text = current_setting('keqa.run', true);

ALTER EXTENSION keqa UPDATE TO '1.2';
