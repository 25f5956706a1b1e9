-- Memory runs that can be resumed, and boxes that voxel quantisation does not pad.
-- depends: 0008_reader_role

-- A run's progress: the frames fused so far, each with the pose it was taken from (the agent's
-- path). A frame's voxels and its step row are written in one transaction, so the last step
-- stored is exactly how far the memory got, and a resumed run continues after it.
CREATE TABLE keqa.memory_steps (
    room_id  text NOT NULL,
    run_id   bigint NOT NULL,
    step     integer NOT NULL CHECK (step >= 0),
    agent    integer NOT NULL DEFAULT 0,
    x        real NOT NULL,
    y        real NOT NULL,
    z        real NOT NULL,
    yaw      real NOT NULL,
    horizon  real NOT NULL,
    voxels   integer NOT NULL,            -- voxels this frame touched (free space included)
    PRIMARY KEY (room_id, run_id, step),
    FOREIGN KEY (room_id, run_id) REFERENCES keqa.memory_runs ON DELETE CASCADE
);

-- The extent of the surface points of a category seen in a voxel. An object's box is the extent
-- of its voxels' points: voxel bounds would pad every side by up to one voxel, which turns an
-- object resting on a surface into one that overlaps it (never 'above') and shifts 'near' at
-- the 0.25 m threshold. NULL in rows written before this step: their voxel's bounds stand in.
ALTER TABLE keqa.memory_voxel_labels
    ADD COLUMN x0 real, ADD COLUMN y0 real, ADD COLUMN z0 real,
    ADD COLUMN x1 real, ADD COLUMN y1 real, ADD COLUMN z1 real;
