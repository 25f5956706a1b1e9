"""Memory in PostgreSQL: resumable scans, the migration that made them so, exports and the CLI.
Real rooms, the real simulator, real PostgreSQL; scans kept to a few dozen frames (viewpoints
3 m apart in a bathroom)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import psycopg
import pytest

from conftest import KEQA, load_rooms
from keqa.db import fresh_database, migrate

ROOM = "FloorPlan401_v0"
SPACING = 3.0        # a few viewpoints: a few dozen frames
MEMORY_STEPS = [s for s in migrate.steps() if s > "0008_reader_role"]   # 0009, 0010, 0011 and any later step
TABLES = {     # the memory as readers see it: folded voxels and the frames not folded yet (migration 0011)
    "voxels": "SELECT i, j, k, seen, occupied FROM keqa.memory_voxels_fused WHERE run_id = %s ORDER BY 1, 2, 3",
    "labels": "SELECT i, j, k, category, score, observations, x0, y0, z0, x1, y1, z1, seams "
              "FROM keqa.memory_voxel_labels_fused WHERE run_id = %s ORDER BY 1, 2, 3, 4",
    "steps": "SELECT step, x, y, z, yaw, horizon, voxels FROM keqa.memory_steps WHERE run_id = %s ORDER BY 1",
    "segments": "SELECT step, voxel_key, segment, category, categories FROM keqa.memory_segments "
                "WHERE run_id = %s ORDER BY 1",
    "objects": "SELECT object_id, category, box::text, score, voxel_count FROM keqa.perceived_objects "
               "WHERE run_id = %s ORDER BY 1",
    "relations": "SELECT subject_id, relation, object_id FROM keqa.perceived_relations WHERE run_id = %s ORDER BY 1, 2, 3",
}


def memory_of(conn, run_id: int) -> dict[str, list]:
    return {name: conn.execute(sql, (run_id,)).fetchall() for name, sql in TABLES.items()}


@pytest.fixture(scope="module")
def url(db_url):
    load_rooms(db_url, [401], 1)
    return db_url


@pytest.fixture(scope="module")
def full(url):
    """One uninterrupted scan: (run id, its memory)."""
    from keqa.memory.scan import scan

    with psycopg.connect(url) as conn:
        run, built = scan(conn, ROOM, spacing=SPACING)
        assert run.status == "done" and built["objects"] > 5 and built["relations"] > 0
        assert 20 <= built["steps"] <= 80
        # A finished run is folded: its voxel tables hold all of it, no frame is pending.
        assert conn.execute("SELECT count(*) FROM keqa.memory_frames WHERE run_id = %s", (run.run_id,)).fetchone()[0] == 0
        memory = memory_of(conn, run.run_id)
        assert memory["voxels"] == conn.execute(TABLES["voxels"].replace("_fused", ""), (run.run_id,)).fetchall()
        assert memory["labels"] == conn.execute(TABLES["labels"].replace("_fused", ""), (run.run_id,)).fetchall()
        return run.run_id, memory


def test_folding_every_frame_gives_the_same_memory_as_folding_every_few(url, full, monkeypatch):
    """When pending frames are folded into the voxel tables changes nothing a reader sees: every
    frame folded at once (the per-frame upserts of before migration 0011) gives the same memory."""
    from keqa.memory import store
    from keqa.memory.scan import scan

    assert store.FOLD_EVERY > 1
    monkeypatch.setattr(store, "FOLD_EVERY", 1)
    with psycopg.connect(url) as conn:
        run, _ = scan(conn, ROOM, spacing=SPACING)
        assert memory_of(conn, run.run_id) == full[1]


def test_a_stopped_run_resumed_gives_the_same_memory(url, full):
    from keqa.memory import store
    from keqa.memory.scan import scan

    with psycopg.connect(url) as conn:
        run, progress = scan(conn, ROOM, spacing=SPACING, max_steps=7)
        assert run.status == "interrupted" and progress["steps"] == 7
        assert store.get_run(conn, run.run_id).steps == 7 and not memory_of(conn, run.run_id)["objects"]
        pending = conn.execute("SELECT count(*) FROM keqa.memory_frames WHERE run_id = %s", (run.run_id,)).fetchone()[0]
        assert pending == 7 % store.FOLD_EVERY and memory_of(conn, run.run_id)["voxels"]   # read through the views
        resumed, _ = scan(conn, resume=run.run_id)
        assert resumed.status == "done"
        assert memory_of(conn, run.run_id) == full[1]


def test_a_run_killed_mid_frame_keeps_the_frames_before_and_resumes_to_the_same_memory(url, full):
    """Ctrl-C inside the transaction of frame 11, after its voxels were written: nothing of that
    frame stays, the run is marked interrupted, and --resume continues from frame 11."""
    from keqa.memory import store
    from keqa.memory.scan import scan

    def kill(step):
        if step == 11:
            raise KeyboardInterrupt

    with psycopg.connect(url) as conn:
        with pytest.raises(KeyboardInterrupt):
            scan(conn, ROOM, spacing=SPACING, before_commit=kill)
        run_id = conn.execute("SELECT max(run_id) FROM keqa.memory_runs").fetchone()[0]
        run = store.get_run(conn, run_id)
        assert run.status == "interrupted" and run.steps == 11
        assert max(s[0] for s in memory_of(conn, run_id)["steps"]) == 10
        scan(conn, resume=run_id)
        assert memory_of(conn, run_id) == full[1]


def test_a_fold_that_fails_stops_the_scan_and_the_resume_folds_its_batch_in_order(url, full):
    """A scan's folds run on a connection of their own while the next frames are fused. One that
    fails (its server process terminated while it waited for a lock) stops the scan as interrupted
    at the next read of memory, with its batch and those after it pending; the resume folds them a
    batch at a time, in order, and gives the memory of a scan that never stopped."""
    from keqa.errors import KeqaError
    from keqa.memory import store
    from keqa.memory.scan import scan

    blocker = psycopg.connect(url)
    blocker.execute("SET lock_timeout = '20s'")     # where a fold holds the table, fail rather than wait for it
    blocker.commit()

    def fail_the_first_fold(step):
        if step == 11:      # the frame that ends batch 0: its fold waits for this lock
            blocker.execute("LOCK TABLE keqa.memory_voxels IN SHARE ROW EXCLUSIVE MODE")
        elif step == 12:
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                pids = [p for (p,) in blocker.execute(
                    "SELECT pid FROM pg_stat_activity WHERE datname = current_database() AND wait_event_type = 'Lock' "
                    "AND query LIKE '%frame_voxels_through%'")]
                if pids:
                    break
                time.sleep(0.05)
            if len(pids) != 1:
                blocker.rollback()      # let the fold go on, or the scan waits for it for ever
            assert len(pids) == 1
            blocker.execute("SELECT pg_terminate_backend(%s)", (pids[0],))
            blocker.rollback()

    with psycopg.connect(url) as conn:
        try:
            with pytest.raises(KeqaError, match="folding a batch of frames failed"):
                scan(conn, ROOM, spacing=SPACING, before_commit=fail_the_first_fold)
        finally:
            blocker.close()     # (its lock would hold up every later fold)
        run_id = conn.execute("SELECT max(run_id) FROM keqa.memory_runs").fetchone()[0]
        run = store.get_run(conn, run_id)
        assert run.status == "interrupted" and run.steps > store.FOLD_EVERY
        assert conn.execute("SELECT min(step), count(*) FROM keqa.memory_frames WHERE run_id = %s",
                            (run_id,)).fetchone() == (0, run.steps)
        conn.commit()
        scan(conn, resume=run_id)
        assert memory_of(conn, run_id) == full[1]


def test_a_noisy_scan_keeps_its_flags_and_resumes_with_them(url):
    """Noisy perception with flags of its own: the run records them, and a resumed run perceives
    with them (the same memory as one scan that never stopped)."""
    from keqa.memory import store
    from keqa.memory.scan import scan

    flags = {"miss": 0.3, "false_label": 0.1, "seed": 7}
    with psycopg.connect(url) as conn:
        whole, _ = scan(conn, ROOM, perception="noisy", spacing=SPACING, perception_flags=flags)
        settings = store.get_run(conn, whole.run_id).settings["perception"]
        assert settings["mode"] == "noisy" and settings["flags"] == flags and settings["miss"] == 0.3
        part, _ = scan(conn, ROOM, perception="noisy", spacing=SPACING, perception_flags=flags, max_steps=9)
        scan(conn, resume=part.run_id)
        resumed, uninterrupted = memory_of(conn, part.run_id), memory_of(conn, whole.run_id)
        # what a false label painted over another object's voxels is no object of its own
        from keqa.memory.objects import MIN_SCORE
        assert uninterrupted["objects"] and all(row[3] >= MIN_SCORE for row in uninterrupted["objects"])
        # Noisy scores are not all 1: their sums (a voxel's score, an object's mean share) may differ
        # in the last bits with the order PostgreSQL adds them in; everything else is equal row for row.
        for table, column in (("labels", 4), ("objects", 3)):
            a, b = resumed.pop(table), uninterrupted.pop(table)
            assert [r[:column] + r[column + 1:] for r in a] == [r[:column] + r[column + 1:] for r in b]
            assert np.allclose([r[column] for r in a], [r[column] for r in b], rtol=1e-5, atol=0)
        assert resumed == uninterrupted
        default, _ = scan(conn, ROOM, perception="noisy", spacing=SPACING)     # the default rates
        assert store.get_run(conn, default.run_id).settings["perception"]["flags"] == {}
        assert memory_of(conn, default.run_id)["labels"] != memory_of(conn, whole.run_id)["labels"]


def test_export_writes_a_ply_open3d_reads_back_and_a_topdown_png(url, full, tmp_path):
    from PIL import Image

    from keqa.env.o3d import open3d
    from keqa.memory import export, store

    with psycopg.connect(url) as conn:
        run = store.get_run(conn, full[0])
        n = export.export_ply(conn, run, tmp_path / "m.ply")
        occupied = store.counts(conn, run)["voxels_occupied"]
        size = export.export_topdown(conn, run, tmp_path / "m.png")
    cloud = open3d().io.read_point_cloud(str(tmp_path / "m.ply"))
    assert n == occupied == len(cloud.points) and cloud.has_colors()
    assert Image.open(tmp_path / "m.png").size == size


def _a_room_and_its_run(conn, *categories: str) -> int:
    """The least a migration test's memory run needs: its categories, a layout, a room; the run's id."""
    with conn.cursor() as cur:
        cur.executemany("INSERT INTO keqa.object_categories (category, label) VALUES (%s, %s) ON CONFLICT DO NOTHING",
                        [(c, c.lower()) for c in categories])
    conn.execute("INSERT INTO keqa.scene_layouts VALUES ('FloorPlan1', 1, 'kitchen', 'train')")
    conn.execute("INSERT INTO keqa.scene_rooms (room_id, layout_id, variant) VALUES ('FloorPlan1_v0', 'FloorPlan1', 0)")
    return conn.execute("INSERT INTO keqa.memory_runs (room_id, settings) VALUES ('FloorPlan1_v0', "
                        "'{\"voxel\": 0.05}') RETURNING run_id").fetchone()[0]


def test_migrations_0009_0010_upgrade_a_memory_with_data_and_roll_back(db_url):
    """A run with voxels written at step 0008 survives 0009 and 0010 (its labels' extents NULL:
    objects fall back to the voxel bounds; no seams) and the way back."""
    from keqa.memory import objects, store

    url = fresh_database(db_url, "keqa_memory_upgrade")
    migrate.migrate(url, target="0008_reader_role")
    with psycopg.connect(url) as conn:
        run_id = _a_room_and_its_run(conn, "Apple")
        conn.execute("""INSERT INTO keqa.memory_voxels SELECT 'FloorPlan1_v0', %s, i, 18, 4, 3, 3 FROM generate_series(10, 11) i""",
                     (run_id,))
        conn.execute("""INSERT INTO keqa.memory_voxel_labels (room_id, run_id, i, j, k, category, score, observations)
                        SELECT 'FloorPlan1_v0', %s, i, 18, 4, 'Apple', 3, 3 FROM generate_series(10, 11) i""", (run_id,))
        conn.commit()
    assert migrate.migrate(url) == MEMORY_STEPS
    with psycopg.connect(url) as conn:
        run = store.get_run(conn, run_id)
        assert run.steps == 0
        assert objects.build(conn, run)["objects"] == 1
        box = conn.execute("SELECT box::text FROM keqa.perceived_objects WHERE run_id = %s", (run_id,)).fetchone()[0]
        assert np.allclose([float(v) for v in box.replace("(", "").replace(")", "").split(",")],
                           [0.5, 0.9, 0.2, 0.6, 0.95, 0.25])
        conn.commit()
    assert migrate.rollback(url, to="0008_reader_role") == MEMORY_STEPS[::-1]
    with psycopg.connect(url) as conn:
        assert conn.execute("SELECT count(*) FROM keqa.memory_voxel_labels").fetchone()[0] == 2
        assert conn.execute("SELECT to_regclass('keqa.memory_steps')").fetchone()[0] is None
    assert migrate.migrate(url) == MEMORY_STEPS


def test_migration_0011_keeps_a_memory_and_its_rollback_folds_pending_frames(db_url, monkeypatch):
    """A run written at step 0010 reads the same through 0011's views (its voxel keys packed as
    fusion packs them); frames fused at 0011 and not folded yet are folded by the rollback, so the
    tables at 0010 hold the memory the views showed."""
    from keqa.memory import store
    from keqa.perception import categories
    from keqa.perception.fusion import FrameVoxels, Pose, pack

    url = fresh_database(db_url, "keqa_memory_frames_upgrade")
    migrate.migrate(url, target="0010_memory_seams")
    voxels = "SELECT room_id, run_id, i, j, k, seen, occupied FROM keqa.{} ORDER BY 1, 2, 3, 4, 5"
    labels = ("SELECT room_id, run_id, i, j, k, category, score, observations, x0, y0, z0, x1, y1, z1, seams "
              "FROM keqa.{} ORDER BY 1, 2, 3, 4, 5, 6")
    with psycopg.connect(url) as conn:
        run_id = _a_room_and_its_run(conn, "Apple", "Bowl")
        conn.execute("""INSERT INTO keqa.memory_voxels SELECT 'FloorPlan1_v0', %s, i, -3, 4, 3, 2 FROM generate_series(-1, 1) i""",
                     (run_id,))
        conn.execute("""INSERT INTO keqa.memory_voxel_labels (room_id, run_id, i, j, k, category, score, observations,
                                                              x0, y0, z0, x1, y1, z1, seams)
                        VALUES ('FloorPlan1_v0', %s, -1, -3, 4, 'Apple', 2.5, 2, NULL, NULL, NULL, NULL, NULL, NULL, 0),
                               ('FloorPlan1_v0', %s, 0, -3, 4, 'Apple', 2, 2, 0.01, -0.14, 0.2, 0.04, -0.11, 0.24, 1)""",
                     (run_id, run_id))
        conn.commit()
        before = {"voxels": conn.execute(voxels.format("memory_voxels")).fetchall(),
                  "labels": conn.execute(labels.format("memory_voxel_labels")).fetchall()}
    assert migrate.migrate(url, target="0011_memory_frames") == ["0011_memory_frames"]
    with psycopg.connect(url) as conn:
        assert conn.execute(voxels.format("memory_voxels_fused")).fetchall() == before["voxels"]
        assert conn.execute(labels.format("memory_voxel_labels_fused")).fetchall() == before["labels"]
        keys = conn.execute("SELECT i, j, k, key FROM keqa.memory_voxels ORDER BY key").fetchall()
        assert [k[3] for k in keys] == pack(np.array([k[:3] for k in keys])).tolist()

        # Three frames fused at 0011, none folded: one sees voxel (0, -3, 4) again and a new one.
        monkeypatch.setattr(store, "FOLD_EVERY", 100)
        # memory_frames as step 0011 made it: no agent column yet (step 0022)
        monkeypatch.setattr(store, "_FRAME", store._FRAME.replace("agent, ", "").replace("%(agent)s, ", ""))
        run = store.Run(run_id, "FloorPlan1_v0", {"voxel": 0.05}, "running", 0)    # (get_run reads step 0018's view)
        conn.commit()      # the writers own their transactions
        apple = categories().index("Apple")
        for step in range(3):
            key = pack(np.array([[0, -3, 4], [5, 6, -7]]))
            fv = FrameVoxels(key, np.array([1, step % 2], np.int16), key[:1], np.array([apple], np.int16),
                             np.array([0.5], np.float32), np.array([[0.0, -0.15, 0.21]], np.float32),
                             np.array([[0.03, -0.12, 0.23]], np.float32), np.array([0], np.int16))
            store.write_frame(conn, run, step, Pose(0, 0.9, 0, 90, 30), fv)
        fused = {"voxels": conn.execute(voxels.format("memory_voxels_fused")).fetchall(),
                 "labels": conn.execute(labels.format("memory_voxel_labels_fused")).fetchall()}
        assert conn.execute("SELECT count(*) FROM keqa.memory_frames").fetchone()[0] == 3
        assert ("FloorPlan1_v0", run_id, 0, -3, 4, 6, 5) in fused["voxels"]
        assert ("FloorPlan1_v0", run_id, 5, 6, -7, 3, 1) in fused["voxels"]
        assert pytest.approx(fused["labels"][1][6:]) == (3.5, 5, 0.0, -0.15, 0.2, 0.04, -0.11, 0.24, 1)
        assert conn.execute("SELECT count(*) FROM keqa.memory_voxels_fused WHERE run_id = %s",
                            (run_id,)).fetchone()[0] == 4      # (store.counts needs the latest step)
        conn.commit()
    assert migrate.rollback(url, to="0010_memory_seams") == ["0011_memory_frames"]
    with psycopg.connect(url) as conn:
        assert conn.execute(voxels.format("memory_voxels")).fetchall() == fused["voxels"]
        assert conn.execute(labels.format("memory_voxel_labels")).fetchall() == fused["labels"]
        assert conn.execute("SELECT to_regclass('keqa.memory_frames')").fetchone()[0] is None
    assert migrate.migrate(url, target="0011_memory_frames") == ["0011_memory_frames"]
    with psycopg.connect(url) as conn:
        assert conn.execute(voxels.format("memory_voxels_fused")).fetchall() == fused["voxels"]


def _keqa(*args, url: str | None = None):
    env = None if url is None else os.environ | {"KEQA_DATABASE_URL": url}
    return subprocess.run([*KEQA, *args], capture_output=True, text=True, timeout=300, env=env)


def _listed(run_id: int, url: str | None = None) -> dict:
    """The run as ``keqa memory list --json`` shows it."""
    out = _keqa("memory", "list", "--json", url=url)
    assert out.returncode == 0, out.stderr
    return next(r for r in json.loads(out.stdout) if r["run"] == run_id)


def test_a_rollback_that_drops_a_runs_progress_leaves_it_lost_and_a_resume_refuses_it(db_url):
    """Issue 14.6: rolled back to 0008 and migrated again, a run's steps are gone and its voxels are
    not: a resume would fuse its first frames again (seen counts doubled). It is refused, the run
    shows as lost, and its memory is what it was. Rolled back past 0015, its plan is gone: refused too."""
    from keqa.errors import KeqaError
    from keqa.memory.scan import scan

    url = fresh_database(db_url, "keqa_memory_lost")
    migrate.migrate(url)
    load_rooms(url, [401], 1)
    with psycopg.connect(url) as conn:
        run, _ = scan(conn, ROOM, spacing=SPACING, max_steps=14)     # one batch folded, two frames pending
        before = memory_of(conn, run.run_id)["voxels"]
    migrate.rollback(url, to="0008_reader_role")
    migrate.migrate(url)
    out = _keqa("scan", "--resume", str(run.run_id), "-q", url=url)
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert out.stderr.startswith(f"error: run {run.run_id} cannot be resumed: its memory holds frames its "
                                 "recorded steps do not account for"), out.stderr
    listed = _listed(run.run_id, url)
    assert listed["status"] == "lost" and listed["steps"] == 0
    with psycopg.connect(url) as conn:
        assert memory_of(conn, run.run_id)["voxels"] == before
        run, _ = scan(conn, ROOM, spacing=SPACING, max_steps=5)
    migrate.rollback(url, to="0014_sandbox_login")
    migrate.migrate(url)
    with psycopg.connect(url) as conn, pytest.raises(KeqaError, match="the plan its frames were taken by is gone"):
        scan(conn, resume=run.run_id)
    assert _listed(run.run_id, url)["status"] == "lost"


def _steps(conn, run_id: int) -> int:
    n = conn.execute("SELECT count(*) FROM keqa.memory_steps WHERE run_id = %s", (run_id,)).fetchone()[0]
    conn.commit()
    return n


def test_a_killed_scan_shows_interrupted_and_a_run_held_by_another_process_is_refused(url, full):
    """Issue 14.8: a scan killed with SIGKILL leaves its run marked running; nobody holds its lock, so
    it shows as interrupted. While a connection of this process holds the run (its advisory lock),
    keqa scan --resume in another process is refused with one line and writes nothing; let go, the
    resume finishes the run to the memory of a scan that never stopped."""
    from keqa.memory import store

    with psycopg.connect(url) as conn:
        last = conn.execute("SELECT coalesce(max(run_id), 0) FROM keqa.memory_runs").fetchone()[0]
        conn.commit()
        scanner = subprocess.Popen([sys.executable, "-c", (
            "import psycopg; from keqa.memory.scan import scan; "
            f"scan(psycopg.connect({url!r}), {ROOM!r}, spacing={SPACING})")])
        deadline = time.monotonic() + 240
        run_id = None
        while time.monotonic() < deadline and (run_id is None or _steps(conn, run_id) < 15):
            run_id = conn.execute("SELECT max(run_id) FROM keqa.memory_runs WHERE run_id > %s", (last,)).fetchone()[0]
            conn.commit()
            time.sleep(0.2)
        assert run_id is not None and scanner.poll() is None
        assert _listed(run_id)["status"] == "running"
        os.kill(scanner.pid, signal.SIGKILL)
        scanner.wait()
        assert conn.execute("SELECT status FROM keqa.memory_runs WHERE run_id = %s", (run_id,)).fetchone()[0] == "running"
        conn.commit()
        deadline = time.monotonic() + 30     # until its server process notices the client is gone
        while _listed(run_id)["status"] != "interrupted" and time.monotonic() < deadline:
            time.sleep(0.5)
        assert _listed(run_id)["status"] == "interrupted"

        held = store.claim(conn, run_id)
        steps = _steps(conn, run_id)
        out = _keqa("scan", "--resume", str(run_id), "-q")
        assert out.returncode == 1 and "Traceback" not in out.stderr
        assert out.stderr.startswith(f"error: run {run_id} is being resumed by another process"), out.stderr
        assert _steps(conn, run_id) == steps and _listed(run_id)["status"] == "running"
        store.set_status(conn, held, "interrupted")      # lets go

        out = _keqa("scan", "--resume", str(run_id), "-q")
        assert out.returncode == 0, out.stderr
        assert _listed(run_id)["status"] == "done"
        assert memory_of(conn, run_id) == full[1]


@pytest.mark.parametrize("args, code, message", [
    (["memory", "show", "999999"], 2, "error: no memory run 999999"),
    (["memory", "export", "abc", "--ply", "x.ply"], 2, "error: a run id is a number, not 'abc'"),
    (["scan", "--scene", ROOM, "--voxel", "0"], 2, "error: voxel size 0.0 m is out of range"),
    (["scan", "--scene", "FloorPlan9999_v0"], 2, "error: "),
    (["scan", "--scene", ROOM, "--perception", "sonar"], 2, "error: unknown perception mode 'sonar'"),
    (["scan", "--resume", "999999"], 2, "error: no memory run 999999"),
    (["scan", "--scene", ROOM, "--perception-flag", "miss"], 2, "error: a perception flag is KEY=VALUE, not 'miss'"),
    (["scan", "--scene", ROOM, "--perception", "noisy", "--perception-flag", "miss=2"], 2,
     "error: noisy perception: miss=2 must be a rate in [0, 1]"),
    (["eval", "memory", "--perception", "noisy", "--perception-flag", "fog=1"], 2, "error: perception 'noisy': "),
])
def test_cli_errors_are_one_clear_line(url, args, code, message):
    out = _keqa(*args)
    assert out.returncode == code, out.stderr
    assert out.stderr.startswith(message) and "Traceback" not in out.stderr


def test_cli_show_and_list_a_finished_run(url, full):
    out = _keqa("memory", "show", str(full[0]), "--json")
    assert out.returncode == 0, out.stderr
    assert f'"run": {full[0]}' in out.stdout and '"status": "done"' in out.stdout
    out = _keqa("memory", "list", "--json")
    assert out.returncode == 0 and f'"run": {full[0]}' in out.stdout


def test_eval_matches_the_scan_to_the_ground_truth(url, full):
    """The reconstruction figures of the bathroom's scan: most of what it could see is matched."""
    from keqa.eval import memory as ev
    from keqa.memory import store

    with psycopg.connect(url) as conn:
        report = ev.summary([ev.room_report(conn, store.get_run(conn, full[0]))])
    assert report["object_precision"] >= 0.8 and report["object_recall_visible"] >= 0.8, report
    assert 0 < report["relation_f1"] <= 1
    assert report["objects"]["truth_visible"] <= report["objects"]["truth"]


# ---- migration 0024: voxels and labels without per-row foreign keys --------------------------------

def _rows(conn, table: str, run_id: int) -> int:
    return conn.execute(f"SELECT count(*) FROM keqa.{table} WHERE run_id = %s", (run_id,)).fetchone()[0]


def test_a_deleted_run_takes_its_voxels_and_labels_and_a_frame_of_an_unknown_category_is_refused(url):
    """Migration 0024 dropped the foreign keys a fold checked for every voxel and label row: a run's
    voxels and labels still go with it, and a frame naming a category keqa does not have is refused
    as it is written (the fold would have refused its labels)."""
    from keqa.memory import store
    from keqa.perception.fusion import Pose
    from test_multi_agent import synthetic_frame

    with psycopg.connect(url) as conn:
        run = store.create_run(conn, ROOM, {"voxel": 0.05})
        for step in range(store.FOLD_EVERY):      # one batch: folded by the step that ends it
            store.write_frame(conn, run, step, Pose(1, 0.9, 1, 0, 0), synthetic_frame(0, step))
        assert _rows(conn, "memory_frames", run.run_id) == 0
        assert _rows(conn, "memory_voxels", run.run_id) > 1000 and _rows(conn, "memory_voxel_labels", run.run_id) > 100
        conn.commit()
        conn.execute("INSERT INTO keqa.memory_steps (room_id, run_id, step, agent, x, y, z, yaw, horizon, voxels) "
                     "VALUES (%s, %s, %s, 0, 1, 0.9, 1, 0, 0, 0)", (ROOM, run.run_id, store.FOLD_EVERY))
        with pytest.raises(psycopg.errors.ForeignKeyViolation, match="names the category 'Zorblax'"):
            conn.execute("INSERT INTO keqa.memory_frames (room_id, run_id, agent, step, voxel_key, occupied, label_key, "
                         "category, categories, score, x0, y0, z0, x1, y1, z1, seam) VALUES (%s, %s, 0, %s, '{1}', '{1}', "
                         "'{1}', '{0}', '{Apple,Zorblax}', '{1}', '{0}', '{0}', '{0}', '{1}', '{1}', '{1}', '{0}')",
                         (ROOM, run.run_id, store.FOLD_EVERY))
        conn.rollback()
        conn.execute("DELETE FROM keqa.memory_runs WHERE run_id = %s", (run.run_id,))
        conn.commit()
        assert _rows(conn, "memory_voxels", run.run_id) == 0 and _rows(conn, "memory_voxel_labels", run.run_id) == 0


def test_migration_0024_rolls_back_to_the_foreign_keys_with_the_memory_kept(url, full):
    run_id, memory = full
    after = [s for s in migrate.steps() if s > "0023_keqa_extension_1_9"]
    keys = ("SELECT count(*) FROM pg_constraint WHERE contype = 'f' "
            "AND conrelid IN ('keqa.memory_voxels'::regclass, 'keqa.memory_voxel_labels'::regclass)")
    with psycopg.connect(url) as conn:
        assert conn.execute(keys).fetchone()[0] == 0
    assert migrate.rollback(url, to="0023_keqa_extension_1_9") == after[::-1]
    with psycopg.connect(url) as conn:
        assert conn.execute(keys).fetchone()[0] == 3     # every row checked as they were added again
        assert memory_of(conn, run_id) == memory
    assert migrate.migrate(url) == after
    with psycopg.connect(url) as conn:
        assert memory_of(conn, run_id) == memory
