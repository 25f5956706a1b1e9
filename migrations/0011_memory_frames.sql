-- Memory written a frame at a time and folded into the voxel tables a few frames at a time.
-- depends: 0010_memory_seams

-- Each voxel's (i, j, k) packed into one bigint (21 bits an axis, offset by 2^20 so negative
-- indices stay positive: keqa.perception.fusion packs them the same way), and primary keys on
-- (run_id, key): run ids are unique by themselves, and a key of two bigints is a smaller index
-- than (room_id, run_id, i, j, k) and quicker to compare. i, j, k stay, for the readers. The key is
-- computed from them here, once, then is a plain column (a fold writes both, from the frame's
-- packed keys): a stored generated column made every update of the row 2.5 times slower.
-- Fillfactor 70: a page keeps room for new versions of its rows, so more of a fold's updates are
-- HOT (no index entry written).
ALTER TABLE keqa.memory_voxel_labels DROP CONSTRAINT memory_voxel_labels_room_id_run_id_i_j_k_fkey;
ALTER TABLE keqa.memory_voxels DROP CONSTRAINT memory_voxels_pkey;
ALTER TABLE keqa.memory_voxel_labels DROP CONSTRAINT memory_voxel_labels_pkey;
ALTER TABLE keqa.memory_voxels SET (fillfactor = 70);
ALTER TABLE keqa.memory_voxel_labels SET (fillfactor = 70);
ALTER TABLE keqa.memory_voxels ADD COLUMN key bigint NOT NULL
    GENERATED ALWAYS AS ((((i + 1048576)::bigint) << 42) | (((j + 1048576)::bigint) << 21) | (k + 1048576)) STORED;
ALTER TABLE keqa.memory_voxel_labels ADD COLUMN key bigint NOT NULL
    GENERATED ALWAYS AS ((((i + 1048576)::bigint) << 42) | (((j + 1048576)::bigint) << 21) | (k + 1048576)) STORED;
ALTER TABLE keqa.memory_voxels ALTER COLUMN key DROP EXPRESSION;
ALTER TABLE keqa.memory_voxel_labels ALTER COLUMN key DROP EXPRESSION;
ALTER TABLE keqa.memory_voxels ADD PRIMARY KEY (run_id, key);
ALTER TABLE keqa.memory_voxel_labels ADD PRIMARY KEY (run_id, key, category),
    ADD FOREIGN KEY (run_id, key) REFERENCES keqa.memory_voxels (run_id, key) ON DELETE CASCADE;

-- The frames fused since the last fold: per frame, its voxel and label observations as arrays,
-- one row a frame (a few milliseconds to write, where upserting its ~9,000 rows took ~100).
-- keqa.memory.store folds them into memory_voxels and memory_voxel_labels every few frames and
-- when a run is done, inside a frame's transaction, and deletes them.
CREATE TABLE keqa.memory_frames (
    room_id     text NOT NULL,
    run_id      bigint NOT NULL,
    step        integer NOT NULL,
    voxel_key   bigint[] NOT NULL,      -- every voxel the frame touched, packed, each once
    occupied    smallint[] NOT NULL,    -- 1 where a surface point fell in it
    label_key   bigint[] NOT NULL,      -- per (voxel, category) of labelled pixels:
    category    smallint[] NOT NULL,    --   an index into categories, from 0
    categories  text[] NOT NULL,        -- the frame's categories
    score       real[] NOT NULL,        --   the mean pixel score
    x0 real[] NOT NULL, y0 real[] NOT NULL, z0 real[] NOT NULL,   -- the extent of its points
    x1 real[] NOT NULL, y1 real[] NOT NULL, z1 real[] NOT NULL,
    seam        smallint[] NOT NULL,    --   1 where one of them lay on a seam
    PRIMARY KEY (room_id, run_id, step),
    FOREIGN KEY (room_id, run_id, step) REFERENCES keqa.memory_steps ON DELETE CASCADE
);

-- The frames not folded yet, summed per voxel and per (voxel, category): what a fold adds to
-- the voxel tables.
CREATE VIEW keqa.memory_frame_voxels AS
SELECT room_id, run_id, key, ((key >> 42) - 1048576)::integer AS i, (((key >> 21) & 2097151) - 1048576)::integer AS j,
       ((key & 2097151) - 1048576)::integer AS k, seen, occupied
  FROM (SELECT f.room_id, f.run_id, u.key, count(*)::integer AS seen, sum(u.occupied)::integer AS occupied
          FROM keqa.memory_frames f, unnest(f.voxel_key, f.occupied) AS u(key, occupied)
         GROUP BY f.room_id, f.run_id, u.key) s;

CREATE VIEW keqa.memory_frame_labels AS
SELECT room_id, run_id, key, ((key >> 42) - 1048576)::integer AS i, (((key >> 21) & 2097151) - 1048576)::integer AS j,
       ((key & 2097151) - 1048576)::integer AS k, category, score, observations, x0, y0, z0, x1, y1, z1, seams
  FROM (SELECT f.room_id, f.run_id, u.key, f.categories[u.c + 1] AS category, sum(u.score) AS score,
               count(*)::integer AS observations, min(u.x0) AS x0, min(u.y0) AS y0, min(u.z0) AS z0,
               max(u.x1) AS x1, max(u.y1) AS y1, max(u.z1) AS z1, sum(u.seam)::integer AS seams
          FROM keqa.memory_frames f,
               unnest(f.label_key, f.category, f.score, f.x0, f.y0, f.z0, f.x1, f.y1, f.z1, f.seam)
                   AS u(key, c, score, x0, y0, z0, x1, y1, z1, seam)
         GROUP BY f.room_id, f.run_id, u.key, f.categories[u.c + 1]) s;

-- A run's memory as its readers see it (objects, export, counts): the folded voxels and labels
-- with the frames not folded yet added, as a fold would add them.
CREATE VIEW keqa.memory_voxels_fused AS
SELECT room_id, run_id, i, j, k, sum(seen)::integer AS seen, sum(occupied)::integer AS occupied
  FROM (SELECT room_id, run_id, key, i, j, k, seen, occupied FROM keqa.memory_voxels
        UNION ALL
        SELECT room_id, run_id, key, i, j, k, seen, occupied FROM keqa.memory_frame_voxels) o
 GROUP BY room_id, run_id, key, i, j, k;

CREATE VIEW keqa.memory_voxel_labels_fused AS
SELECT room_id, run_id, i, j, k, category, sum(score)::real AS score, sum(observations)::integer AS observations,
       min(x0) AS x0, min(y0) AS y0, min(z0) AS z0, max(x1) AS x1, max(y1) AS y1, max(z1) AS z1,
       sum(seams)::integer AS seams
  FROM (SELECT room_id, run_id, key, i, j, k, category, score, observations, x0, y0, z0, x1, y1, z1, seams
          FROM keqa.memory_voxel_labels
        UNION ALL
        SELECT room_id, run_id, key, i, j, k, category, score, observations, x0, y0, z0, x1, y1, z1, seams
          FROM keqa.memory_frame_labels) o
 GROUP BY room_id, run_id, key, i, j, k, category;
