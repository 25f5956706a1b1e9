-- What perception told apart. Per fused frame, the voxels of each instance it segmented there (its
-- per-frame number: never an object id), so that clustering can join the pieces of one object that
-- a frame saw as one (a table top and its inside seen through a hole, a chair split by a table's
-- edge) and keep apart neighbours of one category that a frame saw as two (a row of cabinets).
-- Written with the frame, in its transaction; kept for the run's life (clustering reads them all).
-- depends: 0011_memory_frames

CREATE TABLE keqa.memory_segments (
    room_id     text NOT NULL,
    run_id      bigint NOT NULL,
    step        integer NOT NULL,
    voxel_key   bigint[] NOT NULL,      -- voxels (packed as keqa.perception.fusion packs them)
    segment     smallint[] NOT NULL,    --   the frame's instance number that fell in each
    category    smallint[] NOT NULL,    --   its category: an index into categories, from 0
    categories  text[] NOT NULL,        -- the frame's categories
    PRIMARY KEY (room_id, run_id, step),
    FOREIGN KEY (room_id, run_id, step) REFERENCES keqa.memory_steps ON DELETE CASCADE
);
