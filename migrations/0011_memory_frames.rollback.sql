-- Frames not folded yet are folded first (nothing of a run is lost), then the old keys come back.
INSERT INTO keqa.memory_voxels AS v (room_id, run_id, key, i, j, k, seen, occupied)
SELECT room_id, run_id, key, i, j, k, seen, occupied FROM keqa.memory_frame_voxels
    ON CONFLICT (run_id, key) DO UPDATE SET seen = v.seen + EXCLUDED.seen, occupied = v.occupied + EXCLUDED.occupied;
INSERT INTO keqa.memory_voxel_labels AS l
       (room_id, run_id, key, i, j, k, category, score, observations, x0, y0, z0, x1, y1, z1, seams)
SELECT room_id, run_id, key, i, j, k, category, score, observations, x0, y0, z0, x1, y1, z1, seams
  FROM keqa.memory_frame_labels
    ON CONFLICT (run_id, key, category) DO UPDATE SET
       score = l.score + EXCLUDED.score, observations = l.observations + EXCLUDED.observations,
       seams = l.seams + EXCLUDED.seams,
       x0 = least(l.x0, EXCLUDED.x0), y0 = least(l.y0, EXCLUDED.y0), z0 = least(l.z0, EXCLUDED.z0),
       x1 = greatest(l.x1, EXCLUDED.x1), y1 = greatest(l.y1, EXCLUDED.y1), z1 = greatest(l.z1, EXCLUDED.z1);
DROP VIEW keqa.memory_voxel_labels_fused, keqa.memory_voxels_fused, keqa.memory_frame_labels, keqa.memory_frame_voxels;
DROP TABLE keqa.memory_frames;

ALTER TABLE keqa.memory_voxel_labels DROP CONSTRAINT memory_voxel_labels_run_id_key_fkey;
ALTER TABLE keqa.memory_voxel_labels DROP CONSTRAINT memory_voxel_labels_pkey;
ALTER TABLE keqa.memory_voxels DROP CONSTRAINT memory_voxels_pkey;
ALTER TABLE keqa.memory_voxels DROP COLUMN key;
ALTER TABLE keqa.memory_voxel_labels DROP COLUMN key;
ALTER TABLE keqa.memory_voxels RESET (fillfactor);
ALTER TABLE keqa.memory_voxel_labels RESET (fillfactor);
ALTER TABLE keqa.memory_voxels ADD PRIMARY KEY (room_id, run_id, i, j, k);
ALTER TABLE keqa.memory_voxel_labels ADD PRIMARY KEY (room_id, run_id, i, j, k, category),
    ADD FOREIGN KEY (room_id, run_id, i, j, k) REFERENCES keqa.memory_voxels ON DELETE CASCADE;
