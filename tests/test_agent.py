"""The exploring agent: the episode loop, its guard against ground truth, the planners, `keqa ask --explore`.
Real rooms, the real simulator, real PostgreSQL; episodes kept to a few dozen frames."""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import psycopg
import pytest

from conftest import KEQA, load_rooms

BEDROOM = "FloorPlan301_v0"     # a training bedroom: a bed in view from the start
BATHROOM = "FloorPlan401_v0"
TEST_ROOM = "FloorPlan426_v0"   # a test bathroom: small, quick to explore


@pytest.fixture(scope="module")
def url(db_url):
    load_rooms(db_url, [301, 401, 426], 1)
    return db_url


# ---- no ground truth in a policy's decisions ---------------------------------------------------

class _Cheat:
    """A policy that looks around once, then reads what no agent has."""

    name = "cheat"
    wants_objects = False

    def __init__(self, how: str):
        self.how = how

    def settings(self):
        return {}

    def next(self, ctx):
        from keqa.agent import Look

        if ctx.decision == 0:
            x, z = map(float, ctx.grid.xz[ctx.here])
            return [Look(x, z, 0.0, 30.0)]
        if self.how == "metadata":
            ctx.last.metadata["objects"]
        elif self.how == "masks":
            ctx.last.instance_masks
        elif self.how == "scene_objects":
            ctx.conn.execute("SELECT object_id FROM keqa.scene_objects LIMIT 1").fetchall()
        elif self.how == "scene_relations":
            ctx.conn.execute("SELECT count(*) FROM keqa.scene_relations").fetchall()
        elif self.how == "scene_graph":
            ctx.conn.execute("SET keqa.room = 'FloorPlan401_v0'")
            ctx.conn.execute("SELECT keqa.objects_all()").fetchall()
        return [Look(*map(float, ctx.grid.xz[ctx.here]), 90.0, 30.0)]


@pytest.mark.parametrize("how", ["metadata", "masks", "scene_objects", "scene_relations", "scene_graph"])
def test_a_policy_that_reads_ground_truth_fails(url, how):
    from keqa.agent import GroundTruthRead, explore

    with psycopg.connect(url) as conn:
        with pytest.raises(GroundTruthRead):
            explore(conn, BATHROOM, _Cheat(how), max_steps=5)


def test_an_honest_policy_reads_its_memory_as_the_agent(url):
    """What a policy may read it reads: its memory, the categories, the priors."""
    from keqa.agent import Look, Stop, explore

    class Honest(_Cheat):
        def next(self, ctx):
            if ctx.decision == 0:
                return super().next(ctx)
            assert ctx.conn.execute("SELECT current_user").fetchone()[0] == "keqa_agent"
            ctx.conn.execute("SELECT count(*) FROM keqa.memory_voxels_occupied").fetchone()
            ctx.conn.execute("SELECT count(*) FROM keqa.scene_priori_relations_joint").fetchone()
            assert ctx.last.frame.shape[2] == 3 and ctx.last.metadata["lastActionSuccess"]
            return Stop("enough")

    with psycopg.connect(url) as conn:
        episode = explore(conn, BATHROOM, Honest("none"), max_steps=5)
        assert episode.stop_reason == "enough" and episode.frames == 1 and episode.run.status == "done"
        assert isinstance(Look(0, 0, 0, 0), Look)


# ---- regions ------------------------------------------------------------------------------------

def test_objects_on_the_bed_never_send_the_agent_above_the_bed(url):
    """"Pillows on a bed": once memory has the bed, the relevant cells are the layer on it and nothing
    above that layer, and every view the planner then wants to take looks at those cells only."""
    from keqa.agent import explore
    from keqa.memory import store
    from keqa.planner import regions
    from keqa.planner.policies import MCTSPolicy

    triplets = [{"object1_category": "Pillow", "relation": "on", "object2_category": "Bed"}]
    policy = MCTSPolicy(triplets)
    with psycopg.connect(url) as conn:
        episode = explore(conn, BEDROOM, policy, max_steps=24, seed=0)
        run = episode.run
        beds = conn.execute("SELECT cube_ll_coord(box, 2), cube_ur_coord(box, 2), cube_ll_coord(box, 1), "
                            "cube_ur_coord(box, 1), cube_ll_coord(box, 3), cube_ur_coord(box, 3) "
                            "FROM keqa.perceived_objects WHERE run_id = %s AND category = 'Bed'", (run.run_id,)).fetchall()
        assert beds, "the bed is in view of the first look-around"
        r = regions.compute(conn, run.room_id, run.run_id, store.get_run(conn, run.run_id).voxel,
                            regions.triplets_json(triplets), policy.bounds)
        conn.rollback()
    assert not r.unanchored and r.relevant.any()
    centres = policy.bounds.lo + (np.argwhere(r.relevant) + 0.5) * regions.CELL
    top = max(b[1] for b in beds)
    # the layer on a bed: from its top up 0.25 m (and a cell that straddles its edge), over its footprint
    assert centres[:, 1].max() <= top + 0.25 + regions.CELL
    assert centres[:, 1].min() >= min(b[1] for b in beds) - regions.CELL
    assert all(any(b[2] - 0.5 <= c[0] <= b[3] + 0.5 and b[4] - 0.5 <= c[2] <= b[5] + 0.5 for b in beds)
               for c in centres)
    # and it stopped because nothing relevant it could see was left unobserved, or at its budget
    assert episode.stop_reason in ("covered", "budget")


# ---- viewpoints ----------------------------------------------------------------------------------

def test_a_later_question_tries_again_what_its_regions_were_shown_only_from_afar(url, monkeypatch):
    """A run taken further: the cells the earlier question's views should have shown are tried
    already, but of the new question's own regions only those within EARLIER_REACH of such a view
    (the rest it may look at again, from closer)."""
    from keqa.agent import explore
    from keqa.planner import policies, regions

    triplets = [{"object1_category": "Pillow", "relation": "on", "object2_category": "Bed"}]
    monkeypatch.setattr(policies, "EARLIER_REACH", 1.0)
    with psycopg.connect(url) as conn:
        first = explore(conn, BEDROOM, policies.MCTSPolicy(triplets), max_steps=24, seed=0)
        later = policies.MCTSPolicy(triplets)
        explore(conn, None, later, max_steps=1, seed=0, extend=first.run.run_id)
        stands = np.array(conn.execute("SELECT x, z FROM keqa.memory_steps WHERE run_id = %s AND step < 24",
                                       (first.run.run_id,)).fetchall())
        conn.rollback()
    assert later.earlier.any() and (later.earlier <= later.earlier_far).all()
    assert later.earlier.sum() < later.earlier_far.sum()
    centres = (later.bounds.lo + (np.argwhere(later.earlier) + 0.5) * regions.CELL)[:, [0, 2]]
    nearest = np.min(np.linalg.norm(centres[:, None, :] - stands[None, :, :], axis=2), axis=1)
    assert (nearest <= 1.0 + regions.CELL).all()     # along the floor: no farther than in space
    # what the later question wants: its anchored cells shown only from afar are not left out
    r = later.last_regions
    assert r is not None and (r.anchored <= r.relevant).all()


def test_a_wall_blocks_the_rays_and_a_caster_kept_between_decisions_casts_as_a_new_one():
    """A view facing a wall sees the cells up to it, none behind; the caster keeps where its views'
    samples fall, and what they see follows the occupancy of each decision."""
    from keqa.planner import regions, viewpoints

    xz = np.array([[x, z] for x in np.arange(0, 3.01, 0.25) for z in np.arange(0, 3.01, 0.25)])
    bounds = regions.Bounds.of(xz, 0.0)
    views = viewpoints.views_of(viewpoints.candidates(xz))
    kept = viewpoints.Caster(bounds, 0.05)
    lo = kept.lo_voxel
    wall = np.array([(40, j, k) for j in range(lo[1], lo[1] + kept.shape[1])
                     for k in range(lo[2], lo[2] + kept.shape[2])])
    everything = np.ones(bounds.shape, dtype=bool)
    seen = {}
    for name, occupied in (("empty", np.zeros((0, 3), dtype=np.int64)), ("wall", wall), ("empty again", wall[:0])):
        got = viewpoints.gains(kept, kept.occupancy(occupied), views, xz, 0.0, 0.675, everything)
        fresh = viewpoints.Caster(bounds, 0.05)
        assert all(np.array_equal(a, b) for a, b in zip(got, viewpoints.gains(
            fresh, fresh.occupancy(occupied), views, xz, 0.0, 0.675, everything)))
        seen[name] = got
    assert all(np.array_equal(a, b) for a, b in zip(seen["empty"], seen["empty again"]))
    # from x <= 1.5 facing +x (yaw 90, level): with the wall at x = 2.0 m no cell beyond it
    beyond = int(np.floor((2.05 - bounds.lo[0]) / regions.CELL)) + 1
    facing = [v for v in range(len(views.node)) if views.yaw[v] == 90.0 and views.horizon[v] == 0.0
              and xz[views.node[v], 0] <= 1.5]
    assert facing
    for v in facing:
        x = np.unravel_index(seen["wall"][v], bounds.shape)[0]
        assert x.max() < beyond and np.unravel_index(seen["empty"][v], bounds.shape)[0].max() >= beyond


def test_a_view_within_a_reach_sees_the_near_part_of_what_it_sees_and_nothing_farther():
    """``reach`` cuts a view's rays at that many metres: the cells it gives are among the whole
    view's, none farther than the reach (and a cell) from the camera, the near ones all there;
    0 gives none, the rays' range all."""
    from keqa.planner import regions, viewpoints

    xz = np.array([[x, z] for x in np.arange(0, 4.01, 0.25) for z in np.arange(0, 4.01, 0.25)])
    bounds = regions.Bounds.of(xz, 0.0)
    views = viewpoints.views_of(viewpoints.candidates(xz)[:6])
    caster = viewpoints.Caster(bounds, 0.05)
    occupancy = caster.occupancy(np.zeros((0, 3), dtype=np.int64))
    everything = np.ones(bounds.shape, dtype=bool)
    whole = viewpoints.gains(caster, occupancy, views, xz, 0.0, 0.675, everything)
    assert all(np.array_equal(a, b) for a, b in zip(whole, viewpoints.gains(
        caster, occupancy, views, xz, 0.0, 0.675, everything, reach=viewpoints.RANGE)))
    assert all(len(s) == 0 for s in viewpoints.gains(caster, occupancy, views, xz, 0.0, 0.675, everything, reach=0.0))
    near = viewpoints.gains(caster, occupancy, views, xz, 0.0, 0.675, everything, reach=1.5)
    centres = lambda cells: bounds.lo + (np.array(np.unravel_index(cells, bounds.shape)).T + 0.5) * regions.CELL  # noqa: E731
    for v, (n, w) in enumerate(zip(near, whole)):
        assert 0 < len(n) <= len(w) and np.isin(n, w).all()
        eye = np.array([xz[views.node[v], 0], 0.675, xz[views.node[v], 1]])
        assert (np.linalg.norm(centres(n) - eye, axis=1) <= 1.5 + regions.CELL).all()
        # the whole view's cells within a metre of the camera are reached within 1.5 m too
        close = w[np.linalg.norm(centres(w) - eye, axis=1) <= 1.0]
        assert np.isin(close, n).all()
    assert sum(map(len, near)) < sum(map(len, whole))       # level views see past 1.5 m


# ---- objects rebuilt before each decision -------------------------------------------------------

def test_objects_rebuilt_before_each_decision_are_those_a_whole_build_gives(url, monkeypatch):
    """The loop rebuilds the run's objects incrementally (keqa.memory.objects.Builder): at every
    decision of an MCTS episode in a real room, the objects are those a build from nothing gives, and
    some categories were kept as they were."""
    from keqa.agent import explore
    from keqa.memory import objects
    from keqa.planner.policies import MCTSPolicy

    objects_of = lambda conn, run: conn.execute(   # noqa: E731
        "SELECT object_id, category, box::text, score, voxel_count FROM keqa.perceived_objects WHERE run_id = %s "
        "ORDER BY 1", (run.run_id,)).fetchall()
    built, kept = [], []
    incremental = objects.Builder.build

    def checked(self, conn, relations=True):
        out = incremental(self, conn, relations)
        got = objects_of(conn, self.run)
        assert incremental(objects.Builder(self.run), conn, relations) == out
        assert objects_of(conn, self.run) == got
        built.append(len(got))
        kept.append(len(self.kept))
        return out

    monkeypatch.setattr(objects.Builder, "build", checked)
    triplets = [{"object1_category": "SoapBar", "relation": "on", "object2_category": "CounterTop"},
                {"object1_category": "SoapBar", "relation": "near", "object2_category": "Sink"}]
    with psycopg.connect(url) as conn:
        episode = explore(conn, BATHROOM, MCTSPolicy(triplets), max_steps=40, seed=5)
    assert len(built) == len(episode.rebuilds) + 1 >= 3 and min(built) > 5
    assert max(kept) > 0


# ---- the same seed, the same episode ------------------------------------------------------------

def _episode_rows(conn, run_id: int) -> dict:
    return {"steps": conn.execute("SELECT step, x, z, yaw, horizon, voxels FROM keqa.memory_steps WHERE run_id = %s "
                                  "ORDER BY step", (run_id,)).fetchall(),
            "plan": conn.execute("SELECT seq, decision, step FROM keqa.memory_plans WHERE run_id = %s ORDER BY seq",
                                 (run_id,)).fetchall(),
            "objects": conn.execute("SELECT object_id, category, box::text FROM keqa.perceived_objects "
                                    "WHERE run_id = %s ORDER BY 1", (run_id,)).fetchall()}


def test_the_same_seed_gives_the_same_episode_row_for_row(url):
    from keqa.agent import explore
    from keqa.planner.policies import MCTSPolicy

    triplets = [{"object1_category": "SoapBar", "relation": "on", "object2_category": "CounterTop"},
                {"object1_category": "SoapBar", "relation": "near", "object2_category": "Sink"}]
    rows = []
    with psycopg.connect(url) as conn:
        for _ in range(2):
            episode = explore(conn, BATHROOM, MCTSPolicy(triplets), max_steps=30, seed=5)
            rows.append(_episode_rows(conn, episode.run.run_id) | {"why": episode.stop_reason,
                                                                  "path": episode.path_m})
        conn.rollback()
    assert rows[0] == rows[1]
    assert len(rows[0]["steps"]) > 12 and rows[0]["path"] > 0       # it went somewhere after looking around


# ---- keqa ask --explore -------------------------------------------------------------------------

def test_ask_explore_on_a_test_room_answers_and_says_path_and_stop_reason(url):
    question = "How many towels are there in the room?"
    done = subprocess.run([*KEQA, "ask", question, "--scene", TEST_ROOM, "--explore", "--max-steps", "40", "--json"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    out = json.loads(done.stdout)
    assert isinstance(out["answer"], int) and out["graph"] == "memory"
    assert out["stop_reason"] in ("covered", "budget") and out["frames"] <= 40 and out["path_m"] >= 0
    with psycopg.connect(url) as conn:
        row = conn.execute("SELECT question, policy, stop_reason, frames, path_m, answer FROM keqa.episodes "
                           "WHERE episode_id = %s", (out["episode"],)).fetchone()
        assert row == (question, "mcts", out["stop_reason"], out["frames"], out["path_m"], out["answer"])
        # the same run answers again without exploring
        again = subprocess.run([*KEQA, "ask", question, "--scene", TEST_ROOM, "--graph", "memory",
                                "--run", str(out["run"])], capture_output=True, text=True)
        assert again.returncode == 0 and again.stdout.strip() == str(out["answer"]), again.stderr
    human = subprocess.run([*KEQA, "ask", question, "--scene", TEST_ROOM, "--explore", "--policy", "greedy",
                            "--max-steps", "14"], capture_output=True, text=True)
    assert human.returncode == 0, human.stderr
    assert "path" in human.stdout and "grid moves" in human.stdout and "stopped:" in human.stdout


def test_a_second_question_in_an_open_run_takes_fewer_frames_than_the_first(url):
    """Questions in turn: the second explores the first's finished run further, from where the agent
    stopped, and looks only at what its own regions still want; it answers as the ground truth does."""
    first = subprocess.run([*KEQA, "ask", "How many towels are there in the room?", "--scene", TEST_ROOM, "--explore",
                            "--json"], capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    one = json.loads(first.stdout)
    question = "Is there a towel in the room?"
    second = subprocess.run([*KEQA, "ask", question, "--scene", TEST_ROOM, "--explore", "--run", str(one["run"]),
                             "--json"], capture_output=True, text=True)
    assert second.returncode == 0, second.stderr
    two = json.loads(second.stdout)
    assert two["run"] == one["run"] and two["stop_reason"] == "covered"
    assert two["frames"] < one["frames"] and two["moves"] <= one["moves"]
    truth = subprocess.run([*KEQA, "ask", question, "--scene", TEST_ROOM, "--json"], capture_output=True, text=True)
    assert two["answer"] == json.loads(truth.stdout)["answer"]
    with psycopg.connect(url) as conn:
        steps, settings = conn.execute(
            "SELECT (SELECT count(*) FROM keqa.memory_steps s WHERE s.run_id = e.run_id), e.settings "
            "FROM keqa.episodes e WHERE episode_id = %s", (two["episode"],)).fetchone()
    assert steps == one["frames"] + two["frames"] and settings["extended_run"] == one["run"]


def test_ask_explore_bad_input_is_one_line(url):
    for args in (["--explore", "--policy", "nope"], ["--graph", "memory"], ["--explore", "--run", "999999"],
                 ["--explore", "--policy", "full", "--run", "1"]):
        done = subprocess.run([*KEQA, "ask", "How many towels are there?", "--scene", TEST_ROOM, *args],
                              capture_output=True, text=True)
        assert done.returncode == 2 and "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) <= 2


def test_one_rule_compares_answers():
    from keqa.answer import same

    a = [{"category": "Apple", "count": 2}, {"category": "Mug", "count": 1}]
    assert same(a, list(reversed(a))) and not same(a, a[:1])
    assert same(True, True) and not same(1, True) and not same(0, False) and same(3, 3)


def test_fusion_packs_voxel_keys_as_the_database_defines_them(conn):
    from keqa.perception.fusion import pack

    rng = np.random.default_rng(0)
    ijk = rng.integers(-2000, 2000, size=(50, 3))
    sql = conn.execute("SELECT array_agg(keqa.voxel_key(i, j, k) ORDER BY n) FROM unnest(%s::int[], %s::int[], %s::int[]) "
                       "WITH ORDINALITY AS t(i, j, k, n)", (ijk[:, 0].tolist(), ijk[:, 1].tolist(),
                                                            ijk[:, 2].tolist())).fetchone()[0]
    assert sql == pack(ijk).tolist()


# ---- keqa eval explore: record, then score ------------------------------------------------------

def test_eval_explore_records_resumes_and_rescores_without_running_twice(url, tmp_path):
    """Episodes are rows as they finish: --limit stops after one, the next run goes on with the other,
    a third runs nothing, and --score-only scores the rows (with intervals) into Markdown and CSV."""
    from keqa.dataset import generate as gen

    gen.generate("keqa", [TEST_ROOM], workers=1, seed=7, progress=False)
    base = [*KEQA, "eval", "explore", "--name", "tiny", "--rooms", "1", "--subset", "keqa", "--policy", "greedy",
            "--policy", "frontier", "--max-steps", "13", "--json"]

    def recorded():
        with psycopg.connect(url) as conn:
            return conn.execute("SELECT policy, question_id, frames, stop_reason FROM keqa.episodes "
                                "WHERE evaluation = 'tiny' ORDER BY episode_id").fetchall()

    for n in (1, 2):
        done = subprocess.run([*base, "--limit", "1"], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        rows = recorded()
        assert [r[0] for r in rows] == ["greedy", "frontier"][:n]
    assert rows[0][1] == rows[1][1] and all(r[2] <= 13 and r[3] in ("budget", "covered") for r in rows)
    again = subprocess.run(base, capture_output=True, text=True)
    assert again.returncode == 0 and recorded() == rows
    md, table = tmp_path / "t.md", tmp_path / "t.csv"
    scored = subprocess.run([*base, "--score-only", "--markdown", str(md), "--csv", str(table)],
                            capture_output=True, text=True)
    report = json.loads(scored.stdout)
    assert set(report["policies"]) == {"greedy", "frontier"} and report["common"]["pairs"] == 1
    for p in report["policies"].values():
        low, high = p["accuracy_ci"]
        assert p["episodes"] == 1 and 0.0 <= low <= p["accuracy"] <= high <= 100.0 and high - low > 50
    assert md.read_text().count("\n") == 4 and table.read_text().splitlines()[0].startswith("policy,rooms,")


def test_eval_explore_workers_side_by_side_run_each_episode_once(url):
    """Two worker processes on two episodes: each is run and recorded once, and --limit counts both."""
    from keqa.dataset import generate as gen

    gen.generate("keqa", [TEST_ROOM], workers=1, seed=7, progress=False)
    base = [*KEQA, "eval", "explore", "--name", "pair", "--rooms", "1", "--subset", "keqa", "--policy", "greedy",
            "--policy", "frontier", "--max-steps", "13", "--workers", "2", "--json"]
    done = subprocess.run([*base, "--limit", "1"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    with psycopg.connect(url) as conn:
        assert conn.execute("SELECT count(*) FROM keqa.episodes WHERE evaluation = 'pair'").fetchone()[0] == 1
    done = subprocess.run(base, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["common"]["pairs"] == 1       # nothing but the JSON on stdout
    with psycopg.connect(url) as conn:
        rows = conn.execute("SELECT policy, count(*) FROM keqa.episodes WHERE evaluation = 'pair' "
                            "GROUP BY policy ORDER BY policy").fetchall()
    assert rows == [("frontier", 1), ("greedy", 1)]


def test_a_reused_full_scan_has_the_path_its_episode_walked(url):
    """The full scan does not depend on the question: another evaluation's full scan of the room reuses a
    finished one, and its path is the one the scanning episode walked (with the walks back to close what
    it opened), not one recomputed from the steps."""
    from keqa.dataset import generate as gen

    gen.generate("keqa", [TEST_ROOM], workers=1, seed=7, progress=False)
    for name in ("scan-a", "scan-b"):
        done = subprocess.run([*KEQA, "eval", "explore", "--name", name, "--rooms", "1", "--subset", "keqa",
                               "--policy", "full", "--json"], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
    with psycopg.connect(url) as conn:
        (reused,) = conn.execute("SELECT run_id, moves, path_m, frames, settings FROM keqa.episodes "
                                 "WHERE evaluation = 'scan-b'").fetchall()
        scanned = conn.execute("SELECT run_id, moves, path_m, frames FROM keqa.episodes WHERE run_id = %s "
                               "AND NOT (settings->>'reused_run')::boolean", (reused[0],)).fetchall()
    assert reused[4]["reused_run"] and scanned and reused[:4] == scanned[0] and reused[1] > 0


SECOND_TEST_ROOM = "FloorPlan429_v0"     # another test bathroom (tests/test_fuzz.py loads it too)


def test_eval_explore_as_ray_tasks_records_what_local_processes_do(url):
    """Issue 12.4: two rooms' episodes as Ray tasks on a local Ray instance, stopped by --limit after one
    (two slots, one episode handed out) and resumed, record the rows the local backend records (answer,
    frames, moves, path, the poses walked, stop reason), each episode once."""
    from keqa.dataset import generate as gen

    load_rooms(url, [429], 1)
    gen.generate("keqa", [TEST_ROOM, SECOND_TEST_ROOM], workers=1, seed=7, progress=False)
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    base = [*KEQA, "eval", "explore", "--rooms", "2", "--subset", "keqa", "--policy", "frontier", "--max-steps", "13",
            "--json"]

    def episodes(name):
        with psycopg.connect(url) as conn:
            return conn.execute(
                """SELECT e.room_id, e.question_id, e.policy, e.answer, e.error, e.frames, e.moves, e.path_m,
                          e.stop_reason, array_agg(ARRAY[s.x, s.z, s.yaw, s.horizon] ORDER BY s.step)
                     FROM keqa.episodes e JOIN keqa.memory_steps s USING (room_id, run_id)
                    WHERE e.evaluation = %s GROUP BY e.episode_id ORDER BY e.room_id""", (name,)).fetchall()

    try:
        ray = ["--backend", "ray", "--workers", "2"]      # a local Ray instance of 2 CPUs
        for name, more in (("by-processes", []), ("by-ray", [*ray, "--limit", "1"]), ("by-ray", ray)):
            done = subprocess.run([*base, "--name", name, *more], capture_output=True, text=True, env=env)
            assert done.returncode == 0, done.stderr[-3000:]
            assert json.loads(done.stdout)["evaluation"] == name        # nothing but the JSON on stdout
            if "--limit" in more:
                assert len(episodes("by-ray")) == 1
        local = episodes("by-processes")
        assert [r[0] for r in local] == [TEST_ROOM, SECOND_TEST_ROOM] and all(r[5] > 0 for r in local)
        assert episodes("by-ray") == local
    finally:
        with psycopg.connect(url) as conn:     # the dataset tests count the questions of their own rooms
            conn.execute("DELETE FROM keqa.dataset_questions WHERE room_id = %s", (SECOND_TEST_ROOM,))


def test_wilson_interval_and_path_ratio():
    from keqa.eval.explore import path_ratio, wilson

    low, high = wilson(95, 100)
    assert (round(low, 1), round(high, 1)) == (88.8, 97.8)
    assert wilson(10, 10)[1] == 100.0 and wilson(0, 10)[0] == 0.0
    r = path_ratio([1.0, 2.0, 3.0], [2.0, 4.0, 6.0])
    assert r["ratio"] == 0.5 and r["ci"] == [0.5, 0.5]
    assert path_ratio([1.0, 5.0], [2.0, 2.0], seed=1) == path_ratio([1.0, 5.0], [2.0, 2.0], seed=1)


def test_eval_turns_asks_in_turn_on_one_run_and_goes_on_from_the_last_turn(url):
    """Questions in turn: the second question's episode takes the first's run further; a stopped
    evaluation goes on from its last recorded turn; the score has one row per setting."""
    from keqa.dataset import generate as gen

    gen.generate("keqa", [TEST_ROOM], workers=1, seed=7, progress=False)
    base = [*KEQA, "eval", "turns", "--name", "two", "--rooms", "1", "--turns", "2", "--max-steps", "13", "--json"]
    first = subprocess.run([*base, "--limit", "1"], capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    second = subprocess.run(base, capture_output=True, text=True)
    assert second.returncode == 0, second.stderr
    with psycopg.connect(url) as conn:
        rows = conn.execute("SELECT run_id, frames, settings->>'extended_run', question_id FROM keqa.episodes "
                            "WHERE evaluation = 'two' ORDER BY episode_id").fetchall()
        steps = conn.execute("SELECT count(*) FROM keqa.memory_steps WHERE run_id = %s", (rows[0][0],)).fetchone()[0]
    assert len(rows) == 2 and rows[0][0] == rows[1][0] and rows[0][2] is None and rows[1][2] == str(rows[0][0])
    assert rows[0][3] != rows[1][3] and steps == rows[0][1] + rows[1][1] and rows[1][1] <= 13
    report = json.loads(second.stdout)
    assert list(report["settings"]) == ["1", "2"] and report["settings"]["2"]["episodes"] == 2
    one = report["settings"]["1"]
    assert one["speed_up"] == 1.0 or (one["path_per_question_m"] == 0 and one["speed_up"] is None)


def test_eval_paper_runs_its_parts_resumes_and_writes_the_tables_beside_the_papers(url, tmp_path):
    """Issue 12.3: the paper's tables from four recorded parts. --limit stops after three episodes, the
    next run goes on with the rest and runs none twice, --score-only re-scores; the ablation's rows,
    the agents' settings, the paper's figures beside ours, CSV and PNGs."""
    from keqa.dataset import generate as gen
    from keqa.eval.paper import PAPER_ABLATION

    gen.generate("keqa", [TEST_ROOM], workers=1, seed=7, progress=False)
    base = [*KEQA, "eval", "paper", "--name", "tables", "--rooms", "1", "--max-steps", "13", "--json"]

    def recorded():
        with psycopg.connect(url) as conn:
            return conn.execute("SELECT evaluation, policy, agents, frames FROM keqa.episodes "
                                "WHERE evaluation LIKE 'tables/%' ORDER BY episode_id").fetchall()

    first = subprocess.run([*base, "--parts", "gt,learned", "--limit", "3"], capture_output=True, text=True)
    assert first.returncode == 0, first.stderr[-3000:]
    assert [r[:2] for r in recorded()] == [("tables/gt", "full"), ("tables/gt", "mcts"), ("tables/learned", "full")]
    out = tmp_path / "tables"
    for _ in range(2):          # the second run finds everything recorded and runs nothing
        done = subprocess.run([*base, "--parts", "gt,learned,agents", "--out", str(out)], capture_output=True,
                              text=True)
        assert done.returncode == 0, done.stderr[-3000:]
        rows = recorded()
        assert [r[:3] for r in rows[3:]] == [("tables/learned", "mcts", 1),
                                             *[("tables/agents", "mcts", n) for n in range(1, 6)]]
        assert all(r[3] <= 13 for r in rows)
    report = json.loads(subprocess.run([*base, "--score-only"], capture_output=True, text=True).stdout)
    ablation = report["ablation"]
    assert ablation["rooms"] == [TEST_ROOM] and report["turns"] is None
    assert set(ablation["rows"]) == set(PAPER_ABLATION) - {"extension"}
    assert all(r["questions"] == 1 and r["accuracy"] in (0.0, 100.0) for r in ablation["rows"].values())
    assert ablation["rows"]["gt_graph"]["accuracy"] == 100.0        # the pointer's programs on the ground truth
    assert ablation["rows"]["full_scan"]["path_vs_full_scan"] == 1.0
    for key in ("full_system", "full_scan_gt", "full_scan", "planner_gt"):    # the oracle sees something here
        r = ablation["rows"][key]
        assert r["episodes"] == 1 and 0.0 <= r["spl"] <= r["accuracy"] / 100
    assert list(report["agents"]["settings"]) == ["1", "2", "3", "4", "5"]
    md = (out / "tables.md").read_text()
    assert "| full system (MCTS, learned perception) | 1 |" in md and "| 41.3 |" in md and "| 2.32 |" in md
    assert (out / "tables.csv").read_text().splitlines()[0].startswith("table,method,questions,existence")
    for png in ("ablation.png", "agents_turns.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = subprocess.run([*base, "--parts", "gt,nothing"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--parts" in bad.stderr and "Traceback" not in bad.stderr


def test_spl_oracle_sees_what_makes_the_answer_and_walks_a_greedy_tour(url):
    """The SPL's oracle (keqa.eval.spl): a leaf must see its objects; objects_related its own objects
    and its anchors, not every object objects_all() names; objects_or both sides. Its tour walks to
    within VIEW_M of each footprint on the reachable grid."""
    from keqa.agent import GRID, Grid
    from keqa.eval.spl import VIEW_M, must_see, oracle_path, spl
    from keqa.synth import executor

    with psycopg.connect(url) as conn:
        def value(expr):
            return set(executor.run_answer(conn, f"SELECT {expr}", TEST_ROOM))

        cloths = value("keqa.objects_named('cloths')")
        assert len(cloths) == 2 and must_see(conn, "SELECT cardinality(keqa.objects_named('cloths'))", TEST_ROOM) == cloths
        near = "keqa.objects_related(keqa.objects_all(), 'near', keqa.objects_named('toilet'))"
        toilets = value("keqa.objects_named('toilet')")
        seen = must_see(conn, f"SELECT cardinality({near}) > 0", TEST_ROOM)
        assert toilets and seen == value(near) | toilets and seen < value("keqa.objects_all()")
        either = f"SELECT cardinality(keqa.objects_or({near}, keqa.objects_named('cloths')))"
        assert must_see(conn, either, TEST_ROOM) == seen | cloths
    corridor = Grid([{"x": GRID * i, "y": 0.9, "z": 0.0} for i in range(20)])
    box = np.array([[4.0, -0.1, 4.2, 0.1]])            # a footprint 4 m along the corridor
    assert oracle_path(corridor, 0, box) == 4.0 - VIEW_M
    assert oracle_path(corridor, 0, np.vstack([box, [[0.0, -0.1, 0.1, 0.1]]])) == 4.0 - VIEW_M
    assert spl([True, False, True], [2.0, 1.0, 1.0], [1.0, 1.0, 2.0])["spl"] == (0.5 + 0 + 1) / 3


def test_eval_agents_workers_take_a_room_each_and_run_none_twice(url):
    """Two worker processes on two rooms' agent counts: each (room, agents) episode recorded once, and
    a second run records nothing."""
    from keqa.dataset import generate as gen

    load_rooms(url, [429], 1)
    gen.generate("keqa", [TEST_ROOM, SECOND_TEST_ROOM], workers=1, seed=7, progress=False)
    base = [*KEQA, "eval", "agents", "--name", "side", "--rooms", "2", "--agents", "1,2", "--max-steps", "13",
            "--workers", "2", "--json"]

    def recorded():
        with psycopg.connect(url) as conn:
            return conn.execute("SELECT room_id, agents FROM keqa.episodes WHERE evaluation = 'side' "
                                "ORDER BY room_id, agents").fetchall()

    try:
        for _ in range(2):
            done = subprocess.run(base, capture_output=True, text=True)
            assert done.returncode == 0, done.stderr[-3000:]
            assert recorded() == [(TEST_ROOM, 1), (TEST_ROOM, 2), (SECOND_TEST_ROOM, 1), (SECOND_TEST_ROOM, 2)]
        assert json.loads(done.stdout)["rooms"] == 2
    finally:
        with psycopg.connect(url) as conn:     # the dataset tests count the questions of their own rooms
            conn.execute("DELETE FROM keqa.dataset_questions WHERE room_id = %s", (SECOND_TEST_ROOM,))


def test_eval_paper_killed_mid_episode_resumes_and_runs_no_episode_twice(url):
    """Issue 12: an evaluation killed (SIGKILL) while an episode runs goes on where it stopped: the
    episodes recorded before the kill stay, the one it was running is run again from its start, and
    every episode is recorded once."""
    import signal
    import time

    from keqa.dataset import generate as gen

    gen.generate("keqa", [TEST_ROOM], workers=1, seed=7, progress=False)
    base = [*KEQA, "eval", "paper", "--name", "killed", "--rooms", "1", "--parts", "gt", "--max-steps", "13", "--json"]

    def recorded():
        with psycopg.connect(url) as conn:
            return conn.execute("SELECT policy FROM keqa.episodes WHERE evaluation = 'killed/gt' "
                                "ORDER BY episode_id").fetchall()

    proc = subprocess.Popen(base, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while not recorded() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        assert recorded() == [("full",)], "the first episode was not recorded before the deadline"
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert recorded() == [("full",)]           # killed while it ran the second
    done = subprocess.run(base, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-3000:]
    assert recorded() == [("full",), ("mcts",)]
    assert json.loads(done.stdout)["ablation"]["rooms"] == [TEST_ROOM]
