"""Several agents in one room, one memory (issue 12, item 1): frames of several agents in one run,
written side by side by processes of their own, and the exploring loop with N agents."""

from __future__ import annotations

import multiprocessing

import numpy as np
import psycopg
import pytest

from conftest import load_rooms

ROOM = "FloorPlan401_v0"
FRAMES = 30            # per agent
FOLD = 3               # a fold every 3 of an agent's frames: many folds, side by side


@pytest.fixture(scope="module")
def url(db_url):
    load_rooms(db_url, [401], 1)
    return db_url


def synthetic_frame(agent: int, step: int):
    """A frame of ``agent``'s ``step``: 4,000 voxels of a 6,000-voxel block (the agents' frames overlap
    much), a tenth of them labelled with one of two categories, segments numbered."""
    from keqa.perception import categories
    from keqa.perception.fusion import FrameVoxels, pack

    rng = np.random.default_rng(1000 * agent + step)
    block = np.stack(np.meshgrid(np.arange(30), np.arange(20), np.arange(10), indexing="ij"), -1).reshape(-1, 3)
    keys = np.sort(pack(block[np.sort(rng.choice(len(block), 4000, replace=False))]))
    occupied = (rng.random(len(keys)) < 0.3).astype(np.int16)
    labelled = keys[::10]
    cats = np.array([categories().index("Apple"), categories().index("Bowl")], np.int16)[rng.integers(0, 2, len(labelled))]
    lo = rng.random((len(labelled), 3)).astype(np.float32)
    return FrameVoxels(keys, occupied, labelled, cats, rng.random(len(labelled)).astype(np.float32),
                       lo, lo + 0.01, (rng.random(len(labelled)) < 0.1).astype(np.int16),
                       segment_key=labelled, segment=rng.integers(0, 3, len(labelled)).astype(np.int16),
                       segment_category=cats)


def _write(url: str, run_id: int, agent: int, folder: bool, start) -> None:
    """One agent's frames into run ``run_id``, as a process of its own writes them."""
    from keqa.memory import store
    from keqa.perception.fusion import Pose

    store.FOLD_EVERY = FOLD
    with psycopg.connect(url) as conn:
        run = store.get_run(conn, run_id)
        fold = store.Folder(conn) if folder else None
        start.wait(60)
        for step in range(FRAMES):
            store.write_frame(conn, run, step, Pose(agent, 0.9, step * 0.25, 90.0 * (step % 4), 30),
                              synthetic_frame(agent, step), agent=agent, folder=fold)
        if fold is not None:
            fold.close()


MEMORY = {
    "voxels": "SELECT i, j, k, seen, occupied FROM keqa.memory_voxels{} WHERE run_id = %s ORDER BY 1, 2, 3",
    "labels": "SELECT i, j, k, category, observations, seams, x0, y0, z0, x1, y1, z1 "
              "FROM keqa.memory_voxel_labels{} WHERE run_id = %s ORDER BY 1, 2, 3, 4",
    "scores": "SELECT score FROM keqa.memory_voxel_labels{} WHERE run_id = %s ORDER BY i, j, k, category",
}


def _memory(conn, run_id: int, fused: bool = True) -> dict:
    return {k: conn.execute(sql.format("_fused" if fused else ""), (run_id,)).fetchall() for k, sql in MEMORY.items()}


def test_two_agents_write_one_memory_concurrently_with_no_lost_or_conflicting_rows(url, monkeypatch):
    """Two processes, one agent each (one folding on a thread of its own, one in its frames'
    transactions), write 30 frames each into one run at the same time, folding every 3 of their
    frames: every step, frame and segment row is there under its agent, and the memory is the one the
    same frames written one after the other give, seen counts and label sums equal (no fold lost a
    count, none deadlocked)."""
    from keqa.memory import store
    from keqa.perception.fusion import Pose

    monkeypatch.setattr(store, "FOLD_EVERY", FOLD)
    with psycopg.connect(url) as conn:
        settings = {"voxel": 0.05}
        together = store.create_run(conn, ROOM, settings, agents=2)
        apart = store.create_run(conn, ROOM, settings, agents=2)
        for agent in (0, 1):
            for step in range(FRAMES):
                store.write_frame(conn, apart, step, Pose(agent, 0.9, step * 0.25, 90.0 * (step % 4), 30),
                                  synthetic_frame(agent, step), agent=agent)
        fork = multiprocessing.get_context("fork")
        start = fork.Barrier(2)
        writers = [fork.Process(target=_write, args=(url, together.run_id, agent, agent == 0, start))
                   for agent in (0, 1)]
        for w in writers:
            w.start()
        for w in writers:
            w.join(300)
        assert [w.exitcode for w in writers] == [0, 0]
        rows = conn.execute("SELECT agent, count(*), min(step), max(step), sum(voxels) FROM keqa.memory_steps "
                            "WHERE run_id = %s GROUP BY agent ORDER BY agent", (together.run_id,)).fetchall()
        assert [r[:4] for r in rows] == [(0, FRAMES, 0, FRAMES - 1), (1, FRAMES, 0, FRAMES - 1)]
        assert conn.execute("SELECT agent, count(*) FROM keqa.memory_segments WHERE run_id = %s GROUP BY 1 ORDER BY 1",
                            (together.run_id,)).fetchall() == [(0, FRAMES), (1, FRAMES)]
        # each agent's batches folded: 30 frames, folds every 3, none pending
        assert conn.execute("SELECT count(*) FROM keqa.memory_frames WHERE run_id = %s",
                            (together.run_id,)).fetchone()[0] == 0
        seen = conn.execute("SELECT sum(seen) FROM keqa.memory_voxels WHERE run_id = %s", (together.run_id,)).fetchone()[0]
        assert seen == sum(r[4] for r in rows) == 2 * FRAMES * 4000
        a, b = _memory(conn, together.run_id, fused=False), _memory(conn, apart.run_id)
        assert a["voxels"] == b["voxels"] and a["labels"] == b["labels"]
        # float score sums, added in another order: equal to the last bits
        assert np.allclose([r[0] for r in a["scores"]], [r[0] for r in b["scores"]], rtol=1e-5, atol=0)
        conn.commit()
        for run in (together, apart):
            store.set_status(conn, store.get_run(conn, run.run_id), "done")
        assert _memory(conn, apart.run_id, fused=False)["voxels"] == a["voxels"]


def test_migration_0022_keeps_a_run_as_agent_0s_and_its_rollback_keeps_a_run_of_two(db_url, monkeypatch):
    """A run written at 0021 (steps, a pending frame, segments, its plan) is agent 0's at 0022, value for
    value; a second agent's frames added, the rollback folds the run's pending frames and numbers its
    steps in one sequence again (by step, then agent): the memory is the one 0022's views showed, and
    no step, segment or planned step is lost."""
    from keqa.db import fresh_database, migrate
    from keqa.memory import store
    from keqa.perception.fusion import Pose
    from test_memory import _a_room_and_its_run

    url = fresh_database(db_url, "keqa_memory_agents_upgrade")
    migrate.migrate(url, target="0021_keqa_extension_1_8")
    frame = synthetic_frame(0, 0)
    tables = {t: f"SELECT * FROM keqa.{t} ORDER BY 1, 2, 3" for t in
              ("memory_steps", "memory_frames", "memory_segments", "memory_plans")}
    with psycopg.connect(url) as conn:
        run_id = _a_room_and_its_run(conn, "Apple", "Bowl")
        for step in (0, 1):
            conn.execute("INSERT INTO keqa.memory_steps (room_id, run_id, step, x, y, z, yaw, horizon, voxels) "
                         "VALUES ('FloorPlan1_v0', %s, %s, 1, 0.9, 2, 90, 30, %s)", (run_id, step, len(frame.voxel_key)))
            conn.execute("INSERT INTO keqa.memory_segments VALUES ('FloorPlan1_v0', %s, %s, %s, %s, %s, %s)",
                         (run_id, step, frame.segment_key.tolist(), frame.segment.tolist(), [0] * len(frame.segment),
                          ["Apple"]))
            conn.execute("INSERT INTO keqa.memory_plans VALUES ('FloorPlan1_v0', %s, %s, 0, %s)",
                         (run_id, step, '{"look": {"x": 1, "z": 2, "yaw": 90, "horizon": 30}}'))
        conn.execute("INSERT INTO keqa.memory_voxels (room_id, run_id, key, i, j, k, seen, occupied) "
                     "SELECT 'FloorPlan1_v0', %s, key, (key >> 42) - 1048576, ((key >> 21) & 2097151) - 1048576, "
                     "(key & 2097151) - 1048576, 1, 0 FROM unnest(%s::bigint[]) key",
                     (run_id, frame.voxel_key.tolist()))
        conn.execute("INSERT INTO keqa.memory_frames VALUES ('FloorPlan1_v0', %s, 1, %s, %s, %s, %s, %s, %s, "
                     "%s, %s, %s, %s, %s, %s, %s)",
                     (run_id, frame.voxel_key.tolist(), frame.occupied.tolist(), frame.label_key.tolist(),
                      [0] * len(frame.label_key), ["Apple"], frame.label_score.tolist(),
                      *[frame.label_lo[:, a].tolist() for a in range(3)], *[frame.label_hi[:, a].tolist() for a in range(3)],
                      frame.label_seam.tolist()))
        conn.commit()
        before = {t: conn.execute(sql).fetchall() for t, sql in tables.items()}
    assert migrate.migrate(url, target="0022_memory_agents") == ["0022_memory_agents"]
    with psycopg.connect(url) as conn:
        after = {t: conn.execute(sql).fetchall() for t, sql in tables.items()}
        for t in tables:
            names = [c.name for c in conn.execute(f"SELECT * FROM keqa.{t} LIMIT 0").description]
            agent = names.index("agent")
            assert [r[agent] for r in after[t]] == [0] * len(before[t]), t
            assert [r[:agent] + r[agent + 1:] for r in after[t]] == [
                r[:agent] + r[agent + 1:] if t == "memory_steps" else r for r in before[t]], t
        # a second agent's two frames, pending, and its plan
        monkeypatch.setattr(store, "FOLD_EVERY", 100)
        run = store.get_run(conn, run_id)
        assert run.steps == 2 and run.lost is None
        conn.commit()      # the writers own their transactions
        for step in (0, 1):
            store.write_frame(conn, run, step, Pose(3, 0.9, 1, 0, 0), synthetic_frame(1, step), agent=1)
        with conn.transaction():
            conn.execute("INSERT INTO keqa.memory_plans SELECT room_id, run_id, seq, decision, step, 1 "
                         "FROM keqa.memory_plans WHERE run_id = %s", (run_id,))
        fused = _memory(conn, run_id)
        assert conn.execute("SELECT count(*) FROM keqa.memory_frames").fetchone()[0] == 3
    assert migrate.rollback(url, to="0021_keqa_extension_1_8") == ["0022_memory_agents"]
    with psycopg.connect(url) as conn:
        folded = _memory(conn, run_id, fused=False)
        assert folded["voxels"] == fused["voxels"] and folded["labels"] == fused["labels"]
        assert conn.execute("SELECT count(*) FROM keqa.memory_frames").fetchone()[0] == 0
        assert conn.execute("SELECT step, x FROM keqa.memory_steps ORDER BY step").fetchall() == \
            [(0, 1.0), (1, 3.0), (2, 1.0), (3, 3.0)]
        assert conn.execute("SELECT step FROM keqa.memory_segments ORDER BY step").fetchall() == [(0,), (1,), (2,), (3,)]
        assert conn.execute("SELECT seq FROM keqa.memory_plans ORDER BY seq").fetchall() == [(0,), (1,), (2,), (3,)]
        assert store.get_run(conn, run_id).lost is None      # its steps account for its memory
        assert conn.execute("SELECT agent FROM keqa.memory_steps ORDER BY step").fetchall() == [(0,), (1,), (0,), (1,)]
    assert migrate.migrate(url, target="0022_memory_agents") == ["0022_memory_agents"]
    with psycopg.connect(url) as conn:     # each step's segments its agent's again
        assert conn.execute("SELECT agent, step FROM keqa.memory_segments ORDER BY step").fetchall() == \
            [(0, 0), (1, 1), (0, 2), (1, 3)]


# ---- agents in each other's frames -----------------------------------------------------------------

def test_agents_are_drawn_in_each_others_frames_and_not_fused(url):
    """Agent 1 a metre in front of agent 0: agent 0's frame shows its body (depth to its front, no object
    nor category there), and fusion with the body's box excluded puts no voxel in it."""
    import math

    from keqa.agent import BODY_MARGIN
    from keqa.env import make_controller
    from keqa.env.controller import agent_body
    from keqa.perception import make_perception
    from keqa.perception.fusion import frame_voxels, unpack

    c = make_controller(scene=ROOM, width=120, height=120, fieldOfView=90, agentCount=2)
    try:
        reach = np.array([[p["x"], p["z"]] for p in c.step(action="GetReachablePositions").metadata["actionReturn"]])
        y = c.last_event.events[0].metadata["agent"]["position"]["y"]
        pairs = [(a, b) for a in reach for b in reach if 0.99 < np.linalg.norm(a - b) < 1.01]
        a, b = pairs[0]
        yaw = math.degrees(math.atan2(b[0] - a[0], b[1] - a[1])) % 360
        c.step(action="Teleport", position={"x": float(b[0]), "y": y, "z": float(b[1])}, agentId=1, forceAction=True)
        seen = c.step(action="Teleport", position={"x": float(a[0]), "y": y, "z": float(a[1])},
                      rotation={"x": 0, "y": yaw, "z": 0}, horizon=0.0, agentId=0).events[0]
        centre = seen.depth_frame[60, 60]
        assert abs(centre - 0.8) < 0.05 and seen.instance_ids[60, 60] == -1
        percept = make_perception("gt").perceive(seen)
        assert percept.labels[60, 60] == -1
        box = agent_body((b[0], y, b[1]), y - 2.0, 0.675)
        box = np.concatenate([box[0] - BODY_MARGIN, box[1] + BODY_MARGIN])
        inside = lambda fv: ((unpack(fv.voxel_key[fv.occupied == 1]) + 0.5) * 0.05 >= box[:3]).all(1) & \
            ((unpack(fv.voxel_key[fv.occupied == 1]) + 0.5) * 0.05 <= box[3:]).all(1)  # noqa: E731
        assert inside(frame_voxels(seen, percept)).sum() > 10
        assert inside(frame_voxels(seen, percept, exclude=[tuple(box)])).sum() == 0
        c.step(action="Teleport", position={"x": float(reach[-1][0]), "y": y, "z": float(reach[-1][1])}, agentId=1,
               forceAction=True)
        alone = c.step(action="Teleport", position={"x": float(a[0]), "y": y, "z": float(a[1])},
                       rotation={"x": 0, "y": yaw, "z": 0}, horizon=0.0, agentId=0).events[0]
        assert alone.depth_frame[60, 60] > centre + 0.1 or not np.array_equal(alone.depth_frame, seen.depth_frame)
    finally:
        c.stop()


# ---- the loop with N agents ----------------------------------------------------------------------

TRIPLETS = [{"object1_category": "SoapBar", "relation": "on", "object2_category": "CounterTop"},
            {"object1_category": "SoapBar", "relation": "near", "object2_category": "Sink"}]


def _rows(conn, run_id: int) -> dict:
    return {"steps": conn.execute("SELECT agent, step, x, z, yaw, horizon, voxels FROM keqa.memory_steps "
                                  "WHERE run_id = %s ORDER BY agent, step", (run_id,)).fetchall(),
            "plan": conn.execute("SELECT agent, seq, decision, step FROM keqa.memory_plans WHERE run_id = %s "
                                 "ORDER BY agent, seq", (run_id,)).fetchall(),
            "objects": conn.execute("SELECT object_id, category, box::text FROM keqa.perceived_objects "
                                    "WHERE run_id = %s ORDER BY 1", (run_id,)).fetchall()}


def test_two_agents_explore_one_memory_the_longest_path_is_the_episodes_and_the_same_seed_the_same(url):
    from keqa.agent import explore
    from keqa.planner.policies import MCTSPolicy

    out = []
    with psycopg.connect(url) as conn:
        for _ in range(2):
            e = explore(conn, ROOM, MCTSPolicy(TRIPLETS), max_steps=40, seed=3, agents=2)
            out.append((e, _rows(conn, e.run.run_id)))
        conn.commit()
        (e, rows), (_, again) = out
        assert rows == again and e.stop_reason in ("covered", "budget")
        assert len(e.agent_moves) == 2 and e.moves == max(e.agent_moves) and e.path_m == e.moves * 0.25
        agents = {r[0] for r in rows["steps"]}
        assert agents == {0, 1} and e.frames == len(rows["steps"]) <= 40
        for agent in (0, 1):        # each agent's own steps from 0, and its own look-around first
            steps = [r for r in rows["steps"] if r[0] == agent]
            assert [r[1] for r in steps] == list(range(len(steps))) and len(steps) >= 12
        first = [next(r for r in rows["steps"] if r[0] == a) for a in (0, 1)]
        assert (first[0][2], first[0][3]) != (first[1][2], first[1][3])      # two starts, apart
        assert conn.execute("SELECT agents, settings->'agents' FROM keqa.memory_runs WHERE run_id = %s",
                            (e.run.run_id,)).fetchone() == (2, 2)


def test_spread_starts_are_farthest_apart_on_the_grid():
    from keqa.agent import Grid, spread_starts

    grid = Grid([{"x": x * 0.25, "y": 0.9, "z": 0.0} for x in range(9)])      # a corridor of 9 positions
    assert spread_starts(grid, 0, 3) == [0, 8, 4]


def test_ask_explore_with_two_agents_answers_and_records_each_path(url, tmp_path):
    import json
    import subprocess

    from conftest import KEQA

    question = "How many towels are there in the room?"
    done = subprocess.run([*KEQA, "ask", question, "--scene", ROOM, "--explore", "--agents", "2", "--max-steps", "30",
                           "--json"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    out = json.loads(done.stdout)
    assert isinstance(out["answer"], int) and out["agents"] == 2 and len(out["agent_paths_m"]) == 2
    assert out["path_m"] == max(out["agent_paths_m"])
    with psycopg.connect(url) as conn:
        row = conn.execute("SELECT agents, agent_paths_m, path_m, moves, agent_moves FROM keqa.episodes "
                           "WHERE episode_id = %s", (out["episode"],)).fetchone()
    assert row[0] == 2 and row[1] == out["agent_paths_m"] and row[2] == max(row[1]) and row[3] == max(row[4])
    # the episode's picture draws each agent's own walk: the walks it draws are the moves recorded
    from keqa.agent import Grid
    from keqa.env import make_controller
    from keqa.memory import store
    from keqa.planner.topdown import planned_by_agent, walks

    with psycopg.connect(url) as conn:
        run = store.get_run(conn, out["run"])
        plans = planned_by_agent(conn, run)
    controller = make_controller(scene=ROOM)
    try:
        reach = controller.step(action="GetReachablePositions")
        grid, start = Grid(reach.metadata["actionReturn"]), reach.metadata["agent"]["position"]
    finally:
        controller.stop()
    drawn = walks(grid, grid.nearest(start["x"], start["z"]), plans, 2)
    assert sorted(drawn) == [0, 1] and [len(nodes) - 1 for nodes, _ in drawn.values()] == row[4]
    png = tmp_path / "two.png"
    shown = subprocess.run([*KEQA, "memory", "episode", str(out["episode"]), "--png", str(png)], capture_output=True,
                           text=True)
    assert shown.returncode == 0, shown.stderr
    assert png.read_bytes()[:4] == b"\x89PNG"
    bad = subprocess.run([*KEQA, "ask", question, "--scene", ROOM, "--explore", "--agents", "2", "--policy", "full"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and len(bad.stderr.strip().splitlines()) <= 2


def test_eval_agents_records_resumes_and_scores_against_one_agent(url):
    import json
    import subprocess

    from conftest import KEQA
    from keqa.dataset import generate as gen

    load_rooms(url, [426], 1)
    gen.generate("keqa", ["FloorPlan426_v0"], workers=1, seed=7, progress=False)
    base = [*KEQA, "eval", "agents", "--name", "agents-tiny", "--rooms", "1", "--agents", "1,2", "--max-steps", "13",
            "--json"]
    first = subprocess.run([*base, "--limit", "1"], capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    second = subprocess.run(base, capture_output=True, text=True)
    assert second.returncode == 0, second.stderr
    with psycopg.connect(url) as conn:
        rows = conn.execute("SELECT agents, frames, path_m, agent_paths_m FROM keqa.episodes "
                            "WHERE evaluation = 'agents-tiny' ORDER BY episode_id").fetchall()
    assert [r[0] for r in rows] == [1, 2] and all(r[1] <= 13 and r[2] == max(r[3]) for r in rows)
    report = json.loads(second.stdout)
    assert list(report["settings"]) == ["1", "2"] and report["settings"]["1"]["accuracy_vs_one"] == 0.0
    again = subprocess.run(base, capture_output=True, text=True)       # nothing left to run: the same rows
    assert again.returncode == 0 and json.loads(again.stdout) == report


def test_eval_agents_takes_one_agents_episode_recorded_with_the_same_settings(url):
    """One agent's episode of a question that `keqa eval explore` recorded with the same programs,
    policy, perception, seed and budget is the agents evaluation's one-agent row (the same run, path,
    frames and wall time, answered again); another budget is a new episode."""
    import subprocess

    from conftest import KEQA
    from keqa.dataset import generate as gen

    load_rooms(url, [426], 1)
    gen.generate("keqa", ["FloorPlan426_v0"], workers=1, seed=7, progress=False)
    explored = subprocess.run([*KEQA, "eval", "explore", "--name", "reuse-gt", "--rooms", "1", "--policy", "mcts",
                               "--subset", "keqa", "--max-steps", "11", "--json"], capture_output=True, text=True)
    assert explored.returncode == 0, explored.stderr    # a budget no other test's episodes have
    fields = "episode_id, run_id, question_id, answer, stop_reason, frames, moves, path_m, wall_s, decisions, settings"
    for name, steps in (("reuse-agents", "11"), ("reuse-other", "10")):
        ran = subprocess.run([*KEQA, "eval", "agents", "--name", name, "--rooms", "1", "--agents", "1",
                              "--max-steps", steps, "--json"], capture_output=True, text=True)
        assert ran.returncode == 0, ran.stderr
    with psycopg.connect(url) as conn:
        (mine,) = conn.execute(f"SELECT {fields} FROM keqa.episodes WHERE evaluation = 'reuse-gt'").fetchall()
        (taken,) = conn.execute(f"SELECT {fields} FROM keqa.episodes WHERE evaluation = 'reuse-agents'").fetchall()
        (other,) = conn.execute(f"SELECT {fields} FROM keqa.episodes WHERE evaluation = 'reuse-other'").fetchall()
    assert taken[1:10] == mine[1:10] and taken[10]["reused_episode"] == mine[0]
    assert other[1] != mine[1] and "reused_episode" not in other[10] and other[5] <= 10
