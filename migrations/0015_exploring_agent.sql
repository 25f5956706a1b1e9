-- The exploring agent (keqa.agent): the role a policy decides as, the steps policies decided (so a
-- stopped run resumes them), and the episodes evaluations record before they score them.
-- depends: 0014_sandbox_login

-- A policy's step runs as keqa_agent (SET LOCAL ROLE): it reads what an agent has, its memory and
-- the knowledge it may use, and nothing of the ground truth (scene_objects, scene_relations, the
-- scene-graph views), so a policy that reads the ground truth fails with permission denied.
DO $$
BEGIN
    IF NOT EXISTS (SELECT FROM pg_roles WHERE rolname = 'keqa_agent') THEN
        CREATE ROLE keqa_agent NOLOGIN;
    END IF;
EXCEPTION
    WHEN duplicate_object OR unique_violation THEN
        NULL;  -- another keqa database on this server created it at the same moment
    WHEN insufficient_privilege THEN
        RAISE EXCEPTION 'keqa runs policies as the role keqa_agent, and % may not create it: ask an '
                        'administrator to run CREATE ROLE keqa_agent NOLOGIN; GRANT keqa_agent TO %',
                        current_user, current_user;
END
$$;

DO $$
BEGIN
    IF NOT (SELECT rolsuper FROM pg_roles WHERE rolname = current_user)
       AND NOT pg_has_role(current_user, 'keqa_agent', 'MEMBER') THEN
        EXECUTE format('GRANT keqa_agent TO %I', current_user);
    END IF;
EXCEPTION
    WHEN insufficient_privilege THEN
        RAISE EXCEPTION 'keqa runs policies as the role keqa_agent, and % is no member of it and may not '
                        'grant it: ask an administrator to run GRANT keqa_agent TO %', current_user, current_user;
END
$$;

-- The steps a policy decided, in order: a resumed run replays them (the memory they were decided
-- on is gone by then) and asks the policy only once they are taken.
CREATE TABLE keqa.memory_plans (
    room_id  text NOT NULL,
    run_id   bigint NOT NULL,
    seq      integer NOT NULL CHECK (seq >= 0),
    decision integer NOT NULL CHECK (decision >= 0),   -- which of the policy's decisions made it
    step     jsonb NOT NULL,                            -- {"look": [x, y, z, yaw, horizon]} | {"open": ...} | {"close": ...}
    PRIMARY KEY (room_id, run_id, seq),
    FOREIGN KEY (room_id, run_id) REFERENCES keqa.memory_runs ON DELETE CASCADE
);

-- One row an episode: a question asked, explored for and answered on memory. Evaluations write a
-- row as each episode finishes and score the rows (record, then score).
CREATE TABLE keqa.episodes (
    episode_id   bigint GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    evaluation   text,                                  -- the evaluation it belongs to (NULL: keqa ask)
    room_id      text NOT NULL,
    run_id       bigint,
    question_id  text,                                  -- the dataset question, where it is one
    question     text NOT NULL,
    answer_sql   text NOT NULL,
    plan_sql     text,
    policy       text NOT NULL,
    settings     jsonb NOT NULL DEFAULT '{}',           -- perception, seed, max steps, voxel ...
    answer       jsonb,                                 -- NULL: the program failed (error says why)
    error        text,
    stop_reason  text NOT NULL,
    frames       integer NOT NULL CHECK (frames >= 0),
    moves        integer NOT NULL CHECK (moves >= 0),   -- grid moves walked
    path_m       double precision NOT NULL CHECK (path_m >= 0),
    wall_s       double precision NOT NULL CHECK (wall_s >= 0),
    decisions    double precision[] NOT NULL DEFAULT '{}',   -- seconds each decision of the policy took
    created_at   timestamptz NOT NULL DEFAULT now(),
    FOREIGN KEY (room_id, run_id) REFERENCES keqa.memory_runs ON DELETE SET NULL (run_id)
);
CREATE INDEX episodes_evaluation ON keqa.episodes (evaluation, room_id);
CREATE UNIQUE INDEX episodes_one_per_question ON keqa.episodes (evaluation, question_id, policy)
    WHERE evaluation IS NOT NULL AND question_id IS NOT NULL;

-- What a policy may read: its memory, the categories and knowledge, the priors. Nothing else (no
-- default privileges: a table a later step adds is the agent's only when granted).
GRANT USAGE ON SCHEMA keqa TO keqa_agent;
GRANT SELECT ON keqa.memory_runs, keqa.memory_steps, keqa.memory_frames, keqa.memory_segments,
                keqa.memory_voxels, keqa.memory_voxel_labels, keqa.memory_frame_voxels, keqa.memory_frame_labels,
                keqa.memory_voxels_fused, keqa.memory_voxel_labels_fused, keqa.perceived_objects,
                keqa.perceived_relations, keqa.memory_plans, keqa.object_categories, keqa.category_receptacles,
                keqa.scene_priors, keqa.scene_priori_relations_joint TO keqa_agent;
