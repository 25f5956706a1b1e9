-- Memory runs a process claims while it writes them, runs whose progress is lost, and folds of one
-- batch of frames at a time (issue 14, items 6, 8 and 12).
-- depends: 0017_keqa_extension_1_5

-- A process writing a run holds a session advisory lock on it (keqa.memory.store takes it): a
-- second process resuming the run is refused, and a run marked running whose lock no session holds
-- is one whose process died. The lock's first key says "a keqa memory run" ('keqa' in ASCII).
CREATE FUNCTION keqa.memory_run_try_lock(run bigint) RETURNS boolean
LANGUAGE sql VOLATILE AS $$ SELECT pg_try_advisory_lock(1801810273, run::integer) $$;

CREATE FUNCTION keqa.memory_run_unlock(run bigint) RETURNS boolean
LANGUAGE sql VOLATILE AS $$ SELECT pg_advisory_unlock(1801810273, run::integer) $$;

-- Only keqa's own login claims runs: no program or policy may hold one.
REVOKE EXECUTE ON FUNCTION keqa.memory_run_try_lock(bigint), keqa.memory_run_unlock(bigint) FROM PUBLIC;

CREATE FUNCTION keqa.memory_run_locked(run bigint) RETURNS boolean
LANGUAGE sql STABLE AS $$
SELECT EXISTS (SELECT FROM pg_locks
                WHERE locktype = 'advisory' AND granted AND classid = 1801810273 AND objid::bigint = run
                  AND objsubid = 2 AND database = (SELECT oid FROM pg_database WHERE datname = current_database()))
$$;

-- Why a run's recorded progress cannot be trusted to resume from, or NULL. Every frame adds one
-- observation (seen) to each voxel it touched and records their number in its step row, so a
-- memory holding observations its steps do not account for lost its steps (a rollback past 0009
-- drops them, and a resume would fuse its first frames again); a resume replays the run's plan up
-- to its last step, so a plan with fewer looks than the run has frames was lost (past 0015).
CREATE FUNCTION keqa.memory_run_progress_lost(room text, run bigint) RETURNS text
LANGUAGE sql STABLE AS $$
SELECT CASE
       WHEN coalesce((SELECT sum(voxels) FROM keqa.memory_steps WHERE room_id = room AND run_id = run), 0)
            <> coalesce((SELECT sum(seen) FROM keqa.memory_voxels WHERE room_id = room AND run_id = run), 0)
             + coalesce((SELECT sum(cardinality(voxel_key)) FROM keqa.memory_frames WHERE room_id = room AND run_id = run), 0)
       THEN 'its memory holds frames its recorded steps do not account for'
       WHEN (SELECT count(*) FROM keqa.memory_plans WHERE room_id = room AND run_id = run AND step ? 'look')
            < (SELECT count(*) FROM keqa.memory_steps WHERE room_id = room AND run_id = run)
       THEN 'the plan its frames were taken by is gone'
       END
$$;

-- Runs as a user sees them: 'running' only while a process holds the run; one marked running that
-- nobody holds was killed ('interrupted', resumable); an unfinished run whose progress was lost
-- is 'lost' (lost says why).
CREATE VIEW keqa.memory_run_states AS
SELECT room_id, run_id, status AS recorded_status,
       CASE WHEN lost IS NOT NULL THEN 'lost'
            WHEN status = 'running' AND NOT keqa.memory_run_locked(run_id) THEN 'interrupted'
            ELSE status END AS status,
       lost
  FROM (SELECT room_id, run_id, status,
               CASE WHEN status <> 'done' THEN keqa.memory_run_progress_lost(room_id, run_id) END AS lost
          FROM keqa.memory_runs) r;

-- The frames fused up to a step and not folded yet, summed per voxel and per (voxel, category):
-- a fold adds one batch of them (keqa.memory.store folds a batch while the next is being fused),
-- and the views of 0011 are these with every step.
CREATE FUNCTION keqa.memory_frame_voxels_through(last_step integer)
RETURNS TABLE (room_id text, run_id bigint, key bigint, i integer, j integer, k integer, seen integer, occupied integer)
LANGUAGE sql STABLE AS $$
SELECT room_id, run_id, key, ((key >> 42) - 1048576)::integer, (((key >> 21) & 2097151) - 1048576)::integer,
       ((key & 2097151) - 1048576)::integer, seen, occupied
  FROM (SELECT f.room_id, f.run_id, u.key, count(*)::integer AS seen, sum(u.occupied)::integer AS occupied
          FROM keqa.memory_frames f, unnest(f.voxel_key, f.occupied) AS u(key, occupied)
         WHERE f.step <= last_step
         GROUP BY f.room_id, f.run_id, u.key) s
$$;

CREATE FUNCTION keqa.memory_frame_labels_through(last_step integer)
RETURNS TABLE (room_id text, run_id bigint, key bigint, i integer, j integer, k integer, category text, score real,
               observations integer, x0 real, y0 real, z0 real, x1 real, y1 real, z1 real, seams integer)
LANGUAGE sql STABLE AS $$
SELECT room_id, run_id, key, ((key >> 42) - 1048576)::integer, (((key >> 21) & 2097151) - 1048576)::integer,
       ((key & 2097151) - 1048576)::integer, category, score, observations, x0, y0, z0, x1, y1, z1, seams
  FROM (SELECT f.room_id, f.run_id, u.key, f.categories[u.c + 1] AS category, sum(u.score) AS score,
               count(*)::integer AS observations, min(u.x0) AS x0, min(u.y0) AS y0, min(u.z0) AS z0,
               max(u.x1) AS x1, max(u.y1) AS y1, max(u.z1) AS z1, sum(u.seam)::integer AS seams
          FROM keqa.memory_frames f,
               unnest(f.label_key, f.category, f.score, f.x0, f.y0, f.z0, f.x1, f.y1, f.z1, f.seam)
                   AS u(key, c, score, x0, y0, z0, x1, y1, z1, seam)
         WHERE f.step <= last_step
         GROUP BY f.room_id, f.run_id, u.key, f.categories[u.c + 1]) s
$$;

CREATE OR REPLACE VIEW keqa.memory_frame_voxels AS
SELECT * FROM keqa.memory_frame_voxels_through(2147483647);

CREATE OR REPLACE VIEW keqa.memory_frame_labels AS
SELECT * FROM keqa.memory_frame_labels_through(2147483647);
