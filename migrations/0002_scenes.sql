-- Scenes: AI2-THOR layouts (FloorPlans), rooms (a layout's variant) and their ground-truth
-- scene graphs. Every scene table carries room_id in its key, so a distributed PostgreSQL
-- (Citus) can shard them all by room.
-- depends: 0001_knowledge_graph

CREATE TABLE keqa.scene_layouts (
    layout_id text PRIMARY KEY,                     -- 'FloorPlan28'
    floorplan integer NOT NULL UNIQUE,
    room_type text NOT NULL CHECK (room_type IN ('kitchen', 'living_room', 'bedroom', 'bathroom')),
    split     text NOT NULL CHECK (split IN ('train', 'test'))
);

CREATE TABLE keqa.scene_rooms (
    room_id        text PRIMARY KEY,                 -- 'FloorPlan28_v3'
    layout_id      text NOT NULL REFERENCES keqa.scene_layouts,
    variant        integer NOT NULL CHECK (variant >= 0),
    agent_position double precision[] CHECK (agent_position IS NULL OR cardinality(agent_position) = 3),
    agent_yaw      double precision,
    UNIQUE (layout_id, variant)
);

CREATE TABLE keqa.scene_objects (
    room_id    text NOT NULL REFERENCES keqa.scene_rooms ON DELETE CASCADE,
    object_id  text NOT NULL,                         -- AI2-THOR objectId
    category   text NOT NULL REFERENCES keqa.object_categories,
    name       text,
    box        cube NOT NULL,                         -- axis-aligned box, (x, y up, z) in metres
    position   double precision[] NOT NULL CHECK (cardinality(position) = 3),
    rotation   double precision[] NOT NULL CHECK (cardinality(rotation) = 3),
    parent_id  text,
    pickupable boolean NOT NULL DEFAULT false,
    PRIMARY KEY (room_id, object_id),
    FOREIGN KEY (room_id, parent_id) REFERENCES keqa.scene_objects (room_id, object_id)
);
CREATE INDEX scene_objects_category ON keqa.scene_objects (room_id, category);

CREATE TABLE keqa.scene_relations (
    room_id    text NOT NULL,
    subject_id text NOT NULL,
    relation   text NOT NULL CHECK (relation IN ('in', 'contain', 'on', 'holding', 'above', 'below', 'near')),
    object_id  text NOT NULL,
    PRIMARY KEY (room_id, subject_id, relation, object_id),
    FOREIGN KEY (room_id, subject_id) REFERENCES keqa.scene_objects (room_id, object_id) ON DELETE CASCADE,
    FOREIGN KEY (room_id, object_id) REFERENCES keqa.scene_objects (room_id, object_id) ON DELETE CASCADE
);
CREATE INDEX scene_relations_object ON keqa.scene_relations (room_id, object_id, relation);
