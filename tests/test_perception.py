"""Perception (gt mode) and back-projection into memory: real rooms, the real simulator, real
PostgreSQL."""

from __future__ import annotations

import importlib.util

import numpy as np
import psycopg
import pytest

from conftest import load_rooms
from keqa.errors import BadInput, KeqaError
from keqa.perception import categories, make_perception

ROOM = "FloorPlan28_v0"


@pytest.fixture(scope="module")
def url(db_url):
    load_rooms(db_url, [28], 1)
    return db_url


@pytest.fixture(scope="module")
def sim(url):
    from keqa.env import make_controller

    c = make_controller(scene=ROOM, width=300, height=300, fieldOfView=90, database_url=url)
    yield c
    c.stop()


def _look(c, yaw, horizon):
    p = c.last_event.metadata["agent"]["position"]
    return c.step(action="Teleport", position=p, rotation={"x": 0, "y": yaw, "z": 0}, horizon=horizon)


def test_gt_labels_every_object_pixel_with_its_category_and_nothing_else(sim):
    event = _look(sim, 90, 30)
    percept = make_perception("gt").perceive(event)
    kinds = {o["objectId"]: o["objectType"] for o in event.metadata["objects"]}
    names = np.array([*categories(), ""], dtype=object)[percept.labels]
    assert percept.labels.shape == event.depth_frame.shape and percept.labels.dtype == np.int16
    for object_id, mask in event.instance_masks.items():
        expected = kinds.get(object_id, "")   # walls and ceiling are no object category
        assert set(names[mask]) == {expected}, object_id
    assert ((percept.scores == 1) == (percept.labels >= 0)).all()


def test_modes_not_written_yet_and_unknown_ones_are_clear_errors():
    for mode in ("noisy", "learned"):
        if importlib.util.find_spec(f"keqa.perception.{mode}") is None:   # until its module lands
            with pytest.raises(KeqaError, match="not available yet"):
                make_perception(mode)
    with pytest.raises(BadInput, match="unknown perception mode 'mask-rcnn'"):
        make_perception("mask-rcnn")


def _look_around(sim, conn, well: int):
    """Twelve frames from where the agent stands (4 yaws x 3 horizons), gt-perceived and fused into
    a new memory run: (the run, the objects with at least ``well`` pixels in some frame)."""
    from keqa.memory import store
    from keqa.perception.fusion import Pose, frame_voxels

    sense = make_perception("gt")
    seen_well: set[str] = set()
    conn.commit()
    run = store.create_run(conn, ROOM, {"voxel": 0.05})
    for step, (yaw, horizon) in enumerate((y, h) for y in (0, 90, 180, 270) for h in (0, 30, 60)):
        event = _look(sim, yaw, horizon)
        seen_well |= {o for o, m in event.instance_masks.items() if m.sum() >= well}
        store.write_frame(conn, run, step, Pose.of(event), frame_voxels(event, sense.perceive(event)))
    return run, seen_well


def test_fusing_a_look_around_and_clustering_recovers_the_objects_in_view(sim, url):
    """Twelve frames from the start (4 yaws x 3 horizons) into a memory run: every pickupable object
    seen well (at least 150 pixels in some frame) comes back as a perceived object of its category
    whose box is within 3 cm of its ground-truth box on every side."""
    from keqa.memory import objects

    with psycopg.connect(url) as conn:
        run, seen_well = _look_around(sim, conn, 150)
        built = objects.build(conn, run)
        assert built["objects"] > 10 and built["relations"] > 0
        truth = {oid: (cat, np.array(box).reshape(2, 3)) for oid, cat, box in conn.execute(
            """SELECT object_id, category, ARRAY[cube_ll_coord(box, 1), cube_ll_coord(box, 2), cube_ll_coord(box, 3),
                      cube_ur_coord(box, 1), cube_ur_coord(box, 2), cube_ur_coord(box, 3)]
                 FROM keqa.scene_objects WHERE room_id = %s AND pickupable""", (ROOM,))}
        perceived = [(cat, np.array(box).reshape(2, 3)) for cat, box in conn.execute(
            """SELECT category, ARRAY[cube_ll_coord(box, 1), cube_ll_coord(box, 2), cube_ll_coord(box, 3),
                      cube_ur_coord(box, 1), cube_ur_coord(box, 2), cube_ur_coord(box, 3)]
                 FROM keqa.perceived_objects WHERE run_id = %s""", (run.run_id,))]
        ids = conn.execute("SELECT object_id FROM keqa.perceived_objects WHERE run_id = %s", (run.run_id,)).fetchall()
    assert all("|p" in oid for (oid,) in ids)            # memory's own ids, no simulator ids
    wanted = [oid for oid in seen_well if oid in truth]
    assert len(wanted) >= 5
    recovered = [oid for oid in wanted
                 if any(cat == truth[oid][0] and np.abs(box - truth[oid][1]).max() <= 0.03 for cat, box in perceived)]
    assert len(recovered) >= 0.8 * len(wanted), sorted(set(wanted) - set(recovered))


def test_what_a_frame_told_apart_keeps_a_row_of_cabinets_apart(sim, url):
    """The same look-around: with each frame's segments (what gt perception told apart, stored with
    the frame) the cabinets seen well become one perceived cabinet each; from voxels alone (the
    segments deleted) touching ones join."""
    from keqa.eval.memory import match
    from keqa.memory import objects

    with psycopg.connect(url) as conn:
        run, seen_well = _look_around(sim, conn, 400)
        objects.build(conn, run)

        def cabinets(table, *key):
            return {oid: ("Cabinet", np.array(box).reshape(2, 3)) for oid, box in conn.execute(
                f"""SELECT object_id, ARRAY[cube_ll_coord(box, 1), cube_ll_coord(box, 2), cube_ll_coord(box, 3),
                           cube_ur_coord(box, 1), cube_ur_coord(box, 2), cube_ur_coord(box, 3)]
                      FROM {table} WHERE category = 'Cabinet' AND room_id = %s""" + (" AND run_id = %s" if key else ""),
                (ROOM, *key))}
        truth = {oid: v for oid, v in cabinets("keqa.scene_objects").items() if oid in seen_well}
        assert len(truth) >= 3
        with_segments = match(cabinets("keqa.perceived_objects", run.run_id), truth)
        conn.execute("DELETE FROM keqa.memory_segments WHERE run_id = %s", (run.run_id,))
        objects.build(conn, run)
        voxels_alone = match(cabinets("keqa.perceived_objects", run.run_id), truth)
        conn.rollback()
    assert len(with_segments) >= len(truth) - 1 and len(with_segments) > len(voxels_alone)


def test_what_an_open_drawer_shows_is_fused_where_it_rests_once_closed(sim):
    """A drawer slides out when opened; the agent knows by how much (it pulled it: OpenObject's
    actionReturn) and fusion moves what it sees in the pulled-out box back by that: the drawer's
    voxels land in its closed box, where the scene graph has it."""
    from keqa.agent import pulled_box, facing
    from keqa.perception.fusion import frame_voxels, unpack

    drawer = "Drawer|-00.50|+00.78|-01.45"
    e = sim.reset(ROOM)
    box = sim.room.object(drawer).box            # the test's own set-up: the agent would have it from memory
    target = box.mean(axis=0)
    points = sim.step(action="GetReachablePositions").metadata["actionReturn"]
    stand = min(points, key=lambda p: np.hypot(p["x"] - target[0] + 1.0, p["z"] - target[2]))
    camera_y = stand["y"] + (e.metadata["cameraPosition"]["y"] - e.metadata["agent"]["position"]["y"])
    yaw, horizon = facing(np.array([stand["x"], stand["y"], stand["z"]]), camera_y, target)
    e = _look_from(sim, stand, yaw, horizon)
    opened = sim.step(action="OpenObject", x=0.5, y=0.5, forceAction=True)     # pointing at it
    assert opened.metadata["lastActionSuccess"], opened.metadata["errorMessage"]
    moved = pulled_box(tuple(box.ravel()), opened.metadata["actionReturn"]["moved"])
    assert moved is not None and abs(moved[1][0]) > 0.1           # it slides out along x
    e = _look_from(sim, stand, yaw, horizon)
    assert drawer in e.instance_masks
    percept = make_perception("gt").perceive(e)
    percept.labels[~e.instance_masks[drawer]] = -1          # this drawer's pixels only (others are in view)
    index = categories().index("Drawer")
    within = {}
    for shift in (moved, None):
        fv = frame_voxels(e, percept, 0.05, moved=shift)
        keys = unpack(fv.label_key[fv.label_category == index]) * 0.05 + 0.025   # voxel centres
        within[shift is None] = ((keys > box[0] - 0.05) & (keys < box[1] + 0.05)).all(axis=1).mean()
    assert within[False] > 0.95 and within[True] < within[False] - 0.3, within   # unmoved: where it slid to
    assert sim.step(action="CloseObject", x=0.5, y=0.5, forceAction=True).metadata["lastActionSuccess"]
    assert not sim.open_ids


def _look_from(c, p, yaw, horizon):
    return c.step(action="Teleport", position=p, rotation={"x": 0, "y": yaw, "z": 0}, horizon=horizon)
