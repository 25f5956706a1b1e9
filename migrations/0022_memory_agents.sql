-- Several agents in one memory run (issue 12, item 1): every frame, segment and planned step says
-- which agent took it, and each agent numbers its own steps from 0, so agents writing one run side
-- by side (one process each, too) never take each other's keys. Today's single agent is agent 0:
-- the rows written before this step are its. Episodes record how many agents explored and each
-- one's path (the episode's path is the longest of them: they move at the same time).
-- depends: 0021_keqa_extension_1_8

ALTER TABLE keqa.memory_frames DROP CONSTRAINT memory_frames_room_id_run_id_step_fkey;
ALTER TABLE keqa.memory_segments DROP CONSTRAINT memory_segments_room_id_run_id_step_fkey;
ALTER TABLE keqa.memory_frames DROP CONSTRAINT memory_frames_pkey;
ALTER TABLE keqa.memory_segments DROP CONSTRAINT memory_segments_pkey;
ALTER TABLE keqa.memory_steps DROP CONSTRAINT memory_steps_pkey;
ALTER TABLE keqa.memory_plans DROP CONSTRAINT memory_plans_pkey;

ALTER TABLE keqa.memory_steps ADD CONSTRAINT memory_steps_agent_check CHECK (agent >= 0);
ALTER TABLE keqa.memory_frames ADD COLUMN agent integer NOT NULL DEFAULT 0 CHECK (agent >= 0);
ALTER TABLE keqa.memory_segments ADD COLUMN agent integer NOT NULL DEFAULT 0 CHECK (agent >= 0);
ALTER TABLE keqa.memory_plans ADD COLUMN agent integer NOT NULL DEFAULT 0 CHECK (agent >= 0);

-- A step's frame and segments are its agent's (memory_steps has said which agent took a step since
-- 0009; only a run of several agents rolled back to 0020 and brought here again has one not 0).
UPDATE keqa.memory_frames f SET agent = s.agent FROM keqa.memory_steps s
 WHERE (f.room_id, f.run_id, f.step) = (s.room_id, s.run_id, s.step) AND s.agent <> 0;
UPDATE keqa.memory_segments g SET agent = s.agent FROM keqa.memory_steps s
 WHERE (g.room_id, g.run_id, g.step) = (s.room_id, s.run_id, s.step) AND s.agent <> 0;

ALTER TABLE keqa.memory_steps ADD PRIMARY KEY (room_id, run_id, agent, step);
ALTER TABLE keqa.memory_frames ADD PRIMARY KEY (room_id, run_id, agent, step),
    ADD FOREIGN KEY (room_id, run_id, agent, step) REFERENCES keqa.memory_steps ON DELETE CASCADE;
ALTER TABLE keqa.memory_segments ADD PRIMARY KEY (room_id, run_id, agent, step),
    ADD FOREIGN KEY (room_id, run_id, agent, step) REFERENCES keqa.memory_steps ON DELETE CASCADE;
ALTER TABLE keqa.memory_plans ADD PRIMARY KEY (room_id, run_id, agent, seq);

-- One agent's pending frames up to its step: a fold adds one agent's batch (each agent's frames
-- make batches of their own).
CREATE FUNCTION keqa.memory_agent_frame_voxels_through(agent_no integer, last_step integer)
RETURNS TABLE (room_id text, run_id bigint, key bigint, i integer, j integer, k integer, seen integer, occupied integer)
LANGUAGE sql STABLE AS $$
SELECT room_id, run_id, key, ((key >> 42) - 1048576)::integer, (((key >> 21) & 2097151) - 1048576)::integer,
       ((key & 2097151) - 1048576)::integer, seen, occupied
  FROM (SELECT f.room_id, f.run_id, u.key, count(*)::integer AS seen, sum(u.occupied)::integer AS occupied
          FROM keqa.memory_frames f, unnest(f.voxel_key, f.occupied) AS u(key, occupied)
         WHERE f.agent = agent_no AND f.step <= last_step
         GROUP BY f.room_id, f.run_id, u.key) s
$$;

CREATE FUNCTION keqa.memory_agent_frame_labels_through(agent_no integer, last_step integer)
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
         WHERE f.agent = agent_no AND f.step <= last_step
         GROUP BY f.room_id, f.run_id, u.key, f.categories[u.c + 1]) s
$$;

-- Folds of one run take turns: a transaction advisory lock per run ('keqf' in ASCII, apart from
-- the run's claim, which the writing process holds for the run's life). Writers of one run fold
-- one after the other, each adding its sums to what the one before committed: no count is lost and
-- no two folds wait on each other's voxel rows.
CREATE FUNCTION keqa.memory_run_fold_lock(run bigint) RETURNS void
LANGUAGE sql VOLATILE AS $$ SELECT pg_advisory_xact_lock(1801810278, run::integer) $$;
REVOKE EXECUTE ON FUNCTION keqa.memory_run_fold_lock(bigint) FROM PUBLIC;

-- Episodes: how many agents explored, and each one's path (metres and grid moves, in agent order).
-- path_m and moves are the longest agent's (one agent: its own).
ALTER TABLE keqa.episodes
    ADD COLUMN agents integer NOT NULL DEFAULT 1 CHECK (agents >= 1),
    ADD COLUMN agent_paths_m double precision[],
    ADD COLUMN agent_moves integer[];
DROP INDEX keqa.episodes_one_per_question;
CREATE UNIQUE INDEX episodes_one_per_question ON keqa.episodes (evaluation, question_id, policy, agents)
    WHERE evaluation IS NOT NULL AND question_id IS NOT NULL;
