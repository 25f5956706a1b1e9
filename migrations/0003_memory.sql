-- Memory: what an agent's run has perceived of a room. Voxels with occupancy and per-category
-- scores, and the objects and relations clustered from them: the same shape as the ground
-- truth, so one program runs on either. Keyed by room like every scene table.
-- depends: 0002_scenes

CREATE TABLE keqa.memory_runs (
    room_id    text NOT NULL REFERENCES keqa.scene_rooms ON DELETE CASCADE,
    run_id     bigint GENERATED ALWAYS AS IDENTITY,
    started_at timestamptz NOT NULL DEFAULT now(),
    agents     integer NOT NULL DEFAULT 1 CHECK (agents >= 1),
    settings   jsonb NOT NULL DEFAULT '{}',
    status     text NOT NULL DEFAULT 'running' CHECK (status IN ('running', 'done', 'interrupted')),
    PRIMARY KEY (room_id, run_id)
);

CREATE TABLE keqa.memory_voxels (
    room_id     text NOT NULL,
    run_id      bigint NOT NULL,
    i           integer NOT NULL,
    j           integer NOT NULL,
    k           integer NOT NULL,
    seen        integer NOT NULL DEFAULT 0,       -- observations of this voxel, free space included
    occupied    integer NOT NULL DEFAULT 0,       -- observations that hit a surface in it
    PRIMARY KEY (room_id, run_id, i, j, k),
    FOREIGN KEY (room_id, run_id) REFERENCES keqa.memory_runs ON DELETE CASCADE
);

CREATE TABLE keqa.memory_voxel_labels (
    room_id      text NOT NULL,
    run_id       bigint NOT NULL,
    i            integer NOT NULL,
    j            integer NOT NULL,
    k            integer NOT NULL,
    category     text NOT NULL REFERENCES keqa.object_categories,
    score        real NOT NULL,
    observations integer NOT NULL DEFAULT 1,
    PRIMARY KEY (room_id, run_id, i, j, k, category),
    FOREIGN KEY (room_id, run_id, i, j, k) REFERENCES keqa.memory_voxels ON DELETE CASCADE
);

CREATE TABLE keqa.perceived_objects (
    room_id     text NOT NULL,
    run_id      bigint NOT NULL,
    object_id   text NOT NULL,
    category    text NOT NULL REFERENCES keqa.object_categories,
    box         cube NOT NULL,
    score       real NOT NULL,
    voxel_count integer NOT NULL,
    PRIMARY KEY (room_id, run_id, object_id),
    FOREIGN KEY (room_id, run_id) REFERENCES keqa.memory_runs ON DELETE CASCADE
);

CREATE TABLE keqa.perceived_relations (
    room_id    text NOT NULL,
    run_id     bigint NOT NULL,
    subject_id text NOT NULL,
    relation   text NOT NULL CHECK (relation IN ('in', 'contain', 'on', 'holding', 'above', 'below', 'near')),
    object_id  text NOT NULL,
    PRIMARY KEY (room_id, run_id, subject_id, relation, object_id),
    FOREIGN KEY (room_id, run_id, subject_id) REFERENCES keqa.perceived_objects ON DELETE CASCADE,
    FOREIGN KEY (room_id, run_id, object_id) REFERENCES keqa.perceived_objects ON DELETE CASCADE
);
