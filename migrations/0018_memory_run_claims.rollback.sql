-- The views of 0011 again (their sums written out, not read from the functions this step adds).
CREATE OR REPLACE VIEW keqa.memory_frame_voxels AS
SELECT room_id, run_id, key, ((key >> 42) - 1048576)::integer AS i, (((key >> 21) & 2097151) - 1048576)::integer AS j,
       ((key & 2097151) - 1048576)::integer AS k, seen, occupied
  FROM (SELECT f.room_id, f.run_id, u.key, count(*)::integer AS seen, sum(u.occupied)::integer AS occupied
          FROM keqa.memory_frames f, unnest(f.voxel_key, f.occupied) AS u(key, occupied)
         GROUP BY f.room_id, f.run_id, u.key) s;

CREATE OR REPLACE VIEW keqa.memory_frame_labels AS
SELECT room_id, run_id, key, ((key >> 42) - 1048576)::integer AS i, (((key >> 21) & 2097151) - 1048576)::integer AS j,
       ((key & 2097151) - 1048576)::integer AS k, category, score, observations, x0, y0, z0, x1, y1, z1, seams
  FROM (SELECT f.room_id, f.run_id, u.key, f.categories[u.c + 1] AS category, sum(u.score) AS score,
               count(*)::integer AS observations, min(u.x0) AS x0, min(u.y0) AS y0, min(u.z0) AS z0,
               max(u.x1) AS x1, max(u.y1) AS y1, max(u.z1) AS z1, sum(u.seam)::integer AS seams
          FROM keqa.memory_frames f,
               unnest(f.label_key, f.category, f.score, f.x0, f.y0, f.z0, f.x1, f.y1, f.z1, f.seam)
                   AS u(key, c, score, x0, y0, z0, x1, y1, z1, seam)
         GROUP BY f.room_id, f.run_id, u.key, f.categories[u.c + 1]) s;

DROP FUNCTION keqa.memory_frame_labels_through(integer), keqa.memory_frame_voxels_through(integer);
DROP VIEW keqa.memory_run_states;
DROP FUNCTION keqa.memory_run_progress_lost(text, bigint), keqa.memory_run_locked(bigint),
              keqa.memory_run_unlock(bigint), keqa.memory_run_try_lock(bigint);
