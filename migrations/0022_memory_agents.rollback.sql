-- Back to one agent a run. A run of several agents keeps its memory: its pending frames are folded,
-- and its steps (and their segments) and its plan are numbered again in one sequence, by step and
-- then agent (the order the agents took their frames in); memory_steps still says which agent took
-- each (its column since 0009), and migrating again gives that step's segments to that agent. Episodes of several agents stay, their
-- evaluation named with the number of agents (the unique index of 0015 holds again).

CREATE TEMP TABLE multi AS
SELECT DISTINCT room_id, run_id FROM keqa.memory_steps WHERE agent > 0
UNION SELECT DISTINCT room_id, run_id FROM keqa.memory_plans WHERE agent > 0;

INSERT INTO keqa.memory_voxels AS v (room_id, run_id, key, i, j, k, seen, occupied)
SELECT f.room_id, f.run_id, f.key, f.i, f.j, f.k, f.seen, f.occupied
  FROM keqa.memory_frame_voxels f JOIN multi USING (room_id, run_id) ORDER BY f.run_id, f.key
ON CONFLICT (run_id, key) DO UPDATE SET seen = v.seen + EXCLUDED.seen, occupied = v.occupied + EXCLUDED.occupied;

INSERT INTO keqa.memory_voxel_labels AS l
       (room_id, run_id, key, i, j, k, category, score, observations, x0, y0, z0, x1, y1, z1, seams)
SELECT f.room_id, f.run_id, f.key, f.i, f.j, f.k, f.category, f.score, f.observations, f.x0, f.y0, f.z0,
       f.x1, f.y1, f.z1, f.seams
  FROM keqa.memory_frame_labels f JOIN multi USING (room_id, run_id) ORDER BY f.run_id, f.key, f.category
ON CONFLICT (run_id, key, category) DO UPDATE SET
       score = l.score + EXCLUDED.score, observations = l.observations + EXCLUDED.observations,
       seams = l.seams + EXCLUDED.seams,
       x0 = least(l.x0, EXCLUDED.x0), y0 = least(l.y0, EXCLUDED.y0), z0 = least(l.z0, EXCLUDED.z0),
       x1 = greatest(l.x1, EXCLUDED.x1), y1 = greatest(l.y1, EXCLUDED.y1), z1 = greatest(l.z1, EXCLUDED.z1);

DELETE FROM keqa.memory_frames f USING multi m WHERE f.room_id = m.room_id AND f.run_id = m.run_id;

ALTER TABLE keqa.memory_frames DROP CONSTRAINT memory_frames_room_id_run_id_agent_step_fkey;
ALTER TABLE keqa.memory_segments DROP CONSTRAINT memory_segments_room_id_run_id_agent_step_fkey;
ALTER TABLE keqa.memory_frames DROP CONSTRAINT memory_frames_pkey;
ALTER TABLE keqa.memory_segments DROP CONSTRAINT memory_segments_pkey;
ALTER TABLE keqa.memory_steps DROP CONSTRAINT memory_steps_pkey;
ALTER TABLE keqa.memory_plans DROP CONSTRAINT memory_plans_pkey;

CREATE TEMP TABLE renumbered AS
SELECT s.room_id, s.run_id, s.agent, s.step,
       (row_number() OVER (PARTITION BY s.room_id, s.run_id ORDER BY s.step, s.agent) - 1)::integer AS new_step
  FROM keqa.memory_steps s JOIN multi USING (room_id, run_id);
UPDATE keqa.memory_segments g SET step = r.new_step
  FROM renumbered r WHERE (g.room_id, g.run_id, g.agent, g.step) = (r.room_id, r.run_id, r.agent, r.step);
UPDATE keqa.memory_steps s SET step = r.new_step
  FROM renumbered r WHERE (s.room_id, s.run_id, s.agent, s.step) = (r.room_id, r.run_id, r.agent, r.step);
UPDATE keqa.memory_plans p SET seq = r.new_seq
  FROM (SELECT p.room_id, p.run_id, p.agent, p.seq,
               (row_number() OVER (PARTITION BY p.room_id, p.run_id ORDER BY p.seq, p.agent) - 1)::integer AS new_seq
          FROM keqa.memory_plans p JOIN multi USING (room_id, run_id)) r
 WHERE (p.room_id, p.run_id, p.agent, p.seq) = (r.room_id, r.run_id, r.agent, r.seq);

ALTER TABLE keqa.memory_frames DROP COLUMN agent;
ALTER TABLE keqa.memory_segments DROP COLUMN agent;
ALTER TABLE keqa.memory_plans DROP COLUMN agent;
ALTER TABLE keqa.memory_steps DROP CONSTRAINT memory_steps_agent_check;
ALTER TABLE keqa.memory_steps ADD PRIMARY KEY (room_id, run_id, step);
ALTER TABLE keqa.memory_frames ADD PRIMARY KEY (room_id, run_id, step),
    ADD FOREIGN KEY (room_id, run_id, step) REFERENCES keqa.memory_steps ON DELETE CASCADE;
ALTER TABLE keqa.memory_segments ADD PRIMARY KEY (room_id, run_id, step),
    ADD FOREIGN KEY (room_id, run_id, step) REFERENCES keqa.memory_steps ON DELETE CASCADE;
ALTER TABLE keqa.memory_plans ADD PRIMARY KEY (room_id, run_id, seq);
DROP TABLE renumbered, multi;

DROP FUNCTION keqa.memory_run_fold_lock(bigint);
DROP FUNCTION keqa.memory_agent_frame_labels_through(integer, integer),
              keqa.memory_agent_frame_voxels_through(integer, integer);

DROP INDEX keqa.episodes_one_per_question;
UPDATE keqa.episodes SET evaluation = evaluation || ' (' || agents || ' agents)' WHERE agents > 1 AND evaluation IS NOT NULL;
ALTER TABLE keqa.episodes DROP COLUMN agents, DROP COLUMN agent_paths_m, DROP COLUMN agent_moves;
CREATE UNIQUE INDEX episodes_one_per_question ON keqa.episodes (evaluation, question_id, policy)
    WHERE evaluation IS NOT NULL AND question_id IS NOT NULL;
