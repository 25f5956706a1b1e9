"""Memory in PostgreSQL: resumable scans, the migration that made them so, exports and the CLI.
Real rooms, the real simulator, real PostgreSQL; scans kept to a few dozen frames (viewpoints
3 m apart in a bathroom)."""

from __future__ import annotations

import subprocess

import numpy as np
import psycopg
import pytest

from conftest import KEQA, load_rooms
from keqa.db import fresh_database, migrate

ROOM = "FloorPlan401_v0"
SPACING = 3.0        # a few viewpoints: a few dozen frames
MEMORY_STEPS = ["0009_memory_progress", "0010_memory_seams"]
TABLES = {
    "voxels": "SELECT i, j, k, seen, occupied FROM keqa.memory_voxels WHERE run_id = %s ORDER BY 1, 2, 3",
    "labels": "SELECT i, j, k, category, score, observations, x0, y0, z0, x1, y1, z1 FROM keqa.memory_voxel_labels "
              "WHERE run_id = %s ORDER BY 1, 2, 3, 4",
    "steps": "SELECT step, x, y, z, yaw, horizon, voxels FROM keqa.memory_steps WHERE run_id = %s ORDER BY 1",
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
        return run.run_id, memory_of(conn, run.run_id)


def test_a_stopped_run_resumed_gives_the_same_memory(url, full):
    from keqa.memory import store
    from keqa.memory.scan import scan

    with psycopg.connect(url) as conn:
        run, progress = scan(conn, ROOM, spacing=SPACING, max_steps=7)
        assert run.status == "interrupted" and progress["steps"] == 7
        assert store.get_run(conn, run.run_id).steps == 7 and not memory_of(conn, run.run_id)["objects"]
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


def test_migrations_0009_0010_upgrade_a_memory_with_data_and_roll_back(db_url):
    """A run with voxels written at step 0008 survives 0009 and 0010 (its labels' extents NULL:
    objects fall back to the voxel bounds; no seams) and the way back."""
    from keqa.memory import objects, store

    url = fresh_database(db_url, "keqa_memory_upgrade")
    migrate.migrate(url, target="0008_reader_role")
    with psycopg.connect(url) as conn:
        conn.execute("INSERT INTO keqa.object_categories (category, label) VALUES ('Apple', 'apple') ON CONFLICT DO NOTHING")
        conn.execute("INSERT INTO keqa.scene_layouts VALUES ('FloorPlan1', 1, 'kitchen', 'train')")
        conn.execute("INSERT INTO keqa.scene_rooms (room_id, layout_id, variant) VALUES ('FloorPlan1_v0', 'FloorPlan1', 0)")
        run_id = conn.execute("INSERT INTO keqa.memory_runs (room_id, settings) VALUES ('FloorPlan1_v0', "
                              "'{\"voxel\": 0.05}') RETURNING run_id").fetchone()[0]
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


def _keqa(*args):
    return subprocess.run([*KEQA, *args], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("args, code, message", [
    (["memory", "show", "999999"], 2, "error: no memory run 999999"),
    (["memory", "export", "abc", "--ply", "x.ply"], 2, "error: a run id is a number, not 'abc'"),
    (["scan", "--scene", ROOM, "--voxel", "0"], 2, "error: voxel size 0.0 m is out of range"),
    (["scan", "--scene", "FloorPlan9999_v0"], 2, "error: "),
    (["scan", "--scene", ROOM, "--perception", "sonar"], 2, "error: unknown perception mode 'sonar'"),
    (["scan", "--resume", "999999"], 2, "error: no memory run 999999"),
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
