"""The simulator (keqa/env): the camera contract, rendering real rooms, the Controller API, the CLI."""

from __future__ import annotations

import importlib.util
import os
import subprocess

import numpy as np
import pytest

from conftest import KEQA, load_rooms
from keqa.env import camera, make_controller
from keqa.env.controller import Controller
from keqa.env.o3d import open3d
from keqa.errors import BadInput, KeqaError

ROOM = "FloorPlan28_v3"        # a kitchen whose Fridge starts ajar with a Mug inside
TABLE = "DiningTable|-03.22|00.00|-00.45"
FRIDGE = "Fridge|-00.31|+00.00|-00.65"
MUG_IN_FRIDGE = "Mug|-00.43|+01.26|-00.95"
ROOMS = [ROOM, "FloorPlan301_v0", "FloorPlan201_v1"]   # and a bedroom and a living room


# --- the camera contract ----------------------------------------------------------------------

def _box_scene(low, high):
    o3d = open3d()
    mesh = o3d.geometry.TriangleMesh.create_box(*(np.subtract(high, low)))
    mesh.translate(low)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    return scene


def _depth(scene, intr, c2w):
    o3d = open3d()
    origins, directions = camera.rays(intr, c2w)
    r = np.concatenate([origins, directions], axis=-1).astype(np.float32)
    return scene.cast_rays(o3d.core.Tensor(r))["t_hit"].numpy()


@pytest.mark.parametrize("yaw,horizon", [(0, 0), (90, 30), (225, -20), (30, 60)])
def test_back_project_inverts_rendering(yaw, horizon):
    low, high = np.array([-0.4, 0.0, -0.3]), np.array([0.5, 0.8, 0.6])
    scene = _box_scene(low, high)
    intr = camera.Intrinsics(160, 120, 90)
    _, _, forward = camera.camera_axes(yaw, horizon)
    position = (low + high) / 2 - 2.5 * forward  # looking at the box from 2.5 m
    c2w = camera.camera_to_world(position, yaw, horizon)
    depth = _depth(scene, intr, c2w)
    assert np.isfinite(depth).sum() > 100
    points = camera.back_project(depth, intr, c2w)
    # every point on the surface: inside the box, and on one of its faces
    assert ((points >= low - 1e-4) & (points <= high + 1e-4)).all()
    on_face = np.minimum(np.abs(points - low), np.abs(points - high)).min(axis=1)
    assert on_face.max() < 1e-4
    # and projecting them back lands on their own pixel centres, at their depth
    uv, z = camera.project(points, intr, c2w)
    rows, cols = np.nonzero(np.isfinite(depth))
    assert np.allclose(uv, np.stack([cols + 0.5, rows + 0.5], axis=-1), atol=1e-3)
    assert np.allclose(z, depth[rows, cols], atol=1e-4)


def test_camera_conventions():
    # yaw 90 faces +x; positive horizon looks down; image row 0 is the top
    _, _, forward = camera.camera_axes(90, 0)
    assert np.allclose(forward, [1, 0, 0])
    _, _, forward = camera.camera_axes(0, 30)
    assert forward[1] < 0 and forward[2] > 0
    intr = camera.Intrinsics(300, 300, 90)
    assert intr.fx == pytest.approx(150.0) and intr.cx == 150.0
    c2w = camera.camera_to_world([0, 1.5, 0], 0, 0)
    uv, z = camera.project(np.array([[0.0, 2.5, 1.0], [1.0, 1.5, 1.0]]), intr, c2w)
    assert uv[0, 1] == pytest.approx(0.0) and z[0] == pytest.approx(1.0)  # 45° up: the top edge
    assert uv[1, 0] == pytest.approx(300.0)                               # 45° right: the right edge


# --- real rooms -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def url(db_url):
    load_rooms(db_url, [28, 201, 301], 4)
    return db_url


@pytest.fixture(scope="module")
def sim(url):
    c = Controller(scene=ROOM, width=300, height=300, database_url=url)
    yield c
    c.stop()


def _teleport(c, p, yaw, horizon, **kw):
    return c.step(action="Teleport", position=p, rotation={"x": 0, "y": yaw, "z": 0}, horizon=horizon, **kw)


def _poses(c: Controller, n: int):
    """n standing poses spread over the room's reachable positions, turning and tilting."""
    points = c.step(action="GetReachablePositions").metadata["actionReturn"]
    for k, i in enumerate(np.linspace(0, len(points) - 1, n).round().astype(int)):
        yield points[i], (90.0 * k + 45.0 * (k // 4)) % 360.0, (0.0, 30.0, 60.0, -30.0)[k % 4]


def test_the_start_pose_shows_the_table_where_its_box_projects(sim):
    e = sim.reset(ROOM)
    assert e.metadata["agent"]["position"] == {"x": -2.5, "y": 0.901, "z": -1.5}   # the room's agent start
    assert e.metadata["cameraPosition"]["y"] == pytest.approx(0.901 + camera.CAMERA_HEIGHT)
    e = sim.step(action="LookDown")
    table = sim.room.object(TABLE)
    # a point on the middle of the table's near face, nothing between it and the camera
    point = np.array([[-2.9, table.box[1, 1] / 2, table.box[0, 2]]])
    (u, v), = camera.project(point, e.camera_intrinsics, e.camera_to_world)[0]
    assert e.instance_masks[TABLE][int(v), int(u)]
    assert e.metadata["objects"][[o["objectId"] for o in e.metadata["objects"]].index(TABLE)]["visible"]
    # every object in view lies inside the projection of its box
    for object_id, mask in e.instance_masks.items():
        obj = sim.room.object(object_id)
        uv, z = camera.project(obj.box_corners(), e.camera_intrinsics, e.camera_to_world)
        if (z <= 0).any():
            continue   # a box round the camera's side (walls) projects unbounded
        rows, cols = np.nonzero(mask)
        assert cols.min() + 0.5 >= uv[:, 0].min() - 1 and cols.max() + 0.5 <= uv[:, 0].max() + 1, object_id
        assert rows.min() + 0.5 >= uv[:, 1].min() - 1 and rows.max() + 0.5 <= uv[:, 1].max() + 1, object_id
    # ai2thor's colour tables agree with the masks
    frame = e.instance_segmentation_frame
    colour = e.object_id_to_color[TABLE]
    assert (np.all(frame == colour, axis=-1) == e.instance_masks[TABLE]).all()
    assert e.color_to_object_id[colour] == TABLE
    assert e.frame.shape == (300, 300, 3) and e.frame.dtype == np.uint8 and e.frame.std() > 10


def test_depth_is_the_distance_along_the_optical_axis_to_floor_and_walls(sim):
    sim.reset(ROOM)
    (x0, z0), (x1, z1) = sim.room.extent
    for yaw, wall, distance in ((0, "Wall|+z", lambda p: z1 - p[2]), (90, "Wall|+x", lambda p: x1 - p[0]),
                                (180, "Wall|-z", lambda p: p[2] - z0), (270, "Wall|-x", lambda p: p[0] - x0)):
        e = _teleport(sim, sim.last_event.metadata["agent"]["position"], yaw, 0)
        cam = e.camera_to_world[:3, 3]
        mask = e.instance_masks.get(wall)
        if mask is None:
            continue
        # facing a wall square on, every pixel of it is at the same depth
        assert np.allclose(e.depth_frame[mask], distance(cam), atol=1e-3), wall
    e = _teleport(sim, sim.last_event.metadata["agent"]["position"], 0, 60)
    floor = e.instance_masks["Floor|+00.00|+00.00|+00.00"]
    _, directions = camera.rays(e.camera_intrinsics, e.camera_to_world)
    expected = (sim.room.floor_y - e.camera_to_world[1, 3]) / directions[..., 1]   # t where the ray meets y = floor
    assert floor.sum() > 1000
    assert np.allclose(e.depth_frame[floor], expected[floor], atol=1e-3)


@pytest.mark.parametrize("size", [(300, 300), (161, 119)])
def test_adaptive_rendering_agrees_with_a_ray_through_every_pixel(sim, size):
    sim.reset(ROOM)
    intr = camera.Intrinsics(*size)
    for p, yaw, horizon in _poses(sim, 6):
        c2w = camera.camera_to_world(camera.camera_position([p["x"], p["y"], p["z"]]), yaw, horizon)
        exact = sim.renderer.render(intr, c2w, sim.open_ids, exact=True)
        fast = sim.renderer.render(intr, c2w, sim.open_ids)
        same = exact.object_index == fast.object_index
        assert same.mean() > 0.999
        assert np.allclose(exact.depth[same], fast.depth[same], atol=1e-4)


def _walk_views(c: Controller, n: int):
    """n camera poses of a seeded random walk (moves, turns, looks), as an agent sees the room."""
    import random

    rng = random.Random(0)
    actions = ["MoveAhead", "MoveAhead", "MoveBack", "MoveLeft", "RotateLeft", "RotateRight", "LookUp", "LookDown"]
    return [c.step(action=rng.choice(actions)).camera_to_world for _ in range(n)]


def test_hierarchical_casting_is_as_exact_as_2x2_blocks_and_casts_far_fewer_rays(sim, monkeypatch):
    from keqa.env import render

    sim.reset(ROOM)
    intr, views = sim.intrinsics, _walk_views(sim, 24)
    rays = []
    cast = render.RoomRenderer._cast
    monkeypatch.setattr(render.RoomRenderer, "_cast", staticmethod(lambda s, c, d: rays.append(len(d)) or cast(s, c, d)))
    exact = [sim.renderer.render(intr, c2w, sim.open_ids, exact=True).object_index for c2w in views]

    def misses(levels, guard=True):
        renderer = render.RoomRenderer(sim.room)
        renderer._grids[intr] = render._Grid(intr, levels)
        if not guard:
            monkeypatch.setattr(render, "_guard", lambda scene, cam, rot, intrinsics, level:
                                np.zeros((level.sh - 1, level.sw - 1), dtype=bool))
        rays.clear()
        wrong = sum(int((renderer.render(intr, c2w, sim.open_ids).object_index != e).sum())
                    for c2w, e in zip(views, exact))
        monkeypatch.setattr(render, "_guard", _guard)
        return wrong, sum(rays) / len(views)

    _guard = render._guard
    pixels = len(views) * intr.width * intr.height
    two_by_two, two_by_two_rays = misses(1)
    hierarchical, hierarchical_rays = misses(2)
    unguarded, _ = misses(2, guard=False)
    assert render.ADAPTIVE_LEVELS == 2
    # 99.99% of pixels as exact rendering, as 2x2 blocks alone give (the 4x4 blocks unguarded: 99.986%)
    assert hierarchical <= 1e-4 * pixels
    assert hierarchical <= two_by_two + 5e-6 * pixels
    assert unguarded > hierarchical                          # what the guard is for: thin faces, corners
    assert hierarchical_rays < 0.2 * intr.width * intr.height < two_by_two_rays


def test_adaptive_rgb_is_exact_rgb_up_to_float_rounding(sim):
    sim.reset(ROOM)
    for c2w in _walk_views(sim, 6):
        exact = sim.renderer.render(sim.intrinsics, c2w, sim.open_ids, exact=True)
        fast = sim.renderer.render(sim.intrinsics, c2w, sim.open_ids)
        same = exact.object_index == fast.object_index
        diff = np.abs(exact.rgb.astype(int) - fast.rgb).max(axis=-1)[same]
        # the grain's cells flip where a float rounding puts a point on the other side of a cell's
        # edge (everywhere on a plane that lies on one, as the floor at y = 0 does)
        assert np.median(diff) == 0 and (diff <= 1).mean() > 0.9


def test_shading_is_its_formula(sim):
    """RGB as render.py's docstring has it, worked out plainly per pixel from the exact hit."""
    from keqa.env.render import GRAIN_CELL

    sim.reset(ROOM)
    r = sim.renderer
    intr = camera.Intrinsics(96, 72)
    for c2w in _walk_views(sim, 3):
        frame = r.render(intr, c2w, sim.open_ids, exact=True)
        scene = r.scene(sim.open_ids)
        cam = c2w[:3, 3]
        _, directions = camera.rays(intr, c2w)
        ids, depth = frame.object_index, frame.depth.astype(float)
        points = cam + directions * depth[..., None]
        hit = r.scene(sim.open_ids).raycasting.cast_rays(open3d().core.Tensor(
            np.concatenate([np.broadcast_to(cam, directions.shape), directions], axis=-1).astype(np.float32)))
        tri = scene.offsets[ids] + hit["primitive_ids"].numpy().astype(np.int64)
        n, c = scene.normals[tri], scene.planes[tri]
        towards = -np.sign(c - n @ cam)
        to_light = r.light_pos - points
        dist2 = (to_light ** 2).sum(axis=-1)
        lambert = np.maximum(towards * (n * to_light).sum(axis=-1), 0) / np.sqrt(dist2)
        light = r.ambient + lambert * 1.6 / (1 + 0.15 * dist2)
        stripes = np.sin((points * r.stripe_dir[ids]).sum(axis=-1)) * r.stripe_amp[ids]
        cell = np.floor(points / GRAIN_CELL).astype(np.int64)
        grain = ((cell[..., 0] * 73856093) ^ (cell[..., 1] * 19349663) ^ (cell[..., 2] * 83492791)) & 255
        expected = np.minimum(r.base[ids] * ((stripes + grain * 0.08 / 255 + 0.92) * light)[..., None], 255)
        diff = np.abs(frame.rgb - expected)
        assert frame.rgb.dtype == np.uint8 and frame.rgb.flags.c_contiguous
        assert np.median(diff) < 1 and (diff.max(axis=-1) <= 2).mean() > 0.9


def test_visibility_is_a_near_pixel_of_the_object(sim):
    """metadata's visible: some pixel of the object with depth x ray length within 1.5 m."""
    sim.reset(ROOM)
    limit = sim._depth_limit()
    lengths = sim.intrinsics.ray_lengths
    assert (limit.astype(np.float64) * lengths <= sim.visibility_distance).all()
    assert (np.nextafter(limit, np.float32(np.inf)).astype(np.float64) * lengths > sim.visibility_distance).all()
    seen = 0
    for c2w in _walk_views(sim, 12):
        e = sim.last_event
        index = e.instance_ids
        near = e.depth_frame * lengths <= sim.visibility_distance
        expected = np.bincount(index[near & (index >= 0)], minlength=len(sim.room.objects)) > 0
        visible = {o["objectId"] for o in e.metadata["objects"] if o["visible"]}
        assert visible == {sim.room.objects[i].object_id for i in np.flatnonzero(expected)
                           if sim.room.objects[i].category not in ("Wall", "Ceiling")}
        seen += len(visible)
    assert seen > 0


@pytest.mark.parametrize("room", ROOMS)
def test_back_projected_pixels_land_on_the_boxes_of_their_objects(url, room):
    c = Controller(scene=room, width=160, height=120, database_url=url)
    inside, total = 0, 0
    for p, yaw, horizon in _poses(c, 8):
        e = _teleport(c, p, yaw, horizon)
        points = camera.back_project(e.depth_frame, e.camera_intrinsics, e.camera_to_world)
        ids = e.instance_ids[e.depth_frame > 0]
        # boxes as metadata reports them now (an open drawer has slid out), the shell's as built
        now = {o["objectId"]: np.array(o["axisAlignedBoundingBox"]["cornerPoints"]) for o in e.metadata["objects"]}
        boxes = np.array([[now[o.object_id].min(axis=0), now[o.object_id].max(axis=0)] if o.object_id in now
                          else o.box for o in c.room.objects])[ids]
        ok = ((points >= boxes[:, 0] - 0.02) & (points <= boxes[:, 1] + 0.02)).all(axis=1)
        inside, total = inside + ok.sum(), total + len(ok)
    assert total > 0 and inside / total > 0.95, inside / total
    c.stop()


def test_moves_are_on_the_grid_and_furniture_blocks_them(sim):
    e = sim.reset(ROOM)
    start = e.metadata["agent"]["position"]
    e = sim.step(action="MoveAhead")
    assert e.metadata["lastActionSuccess"]
    assert e.metadata["agent"]["position"]["z"] == pytest.approx(start["z"] + 0.25)
    e = sim.step(action="RotateRight")
    assert e.metadata["agent"]["rotation"]["y"] == 90.0
    e = sim.step(action="MoveAhead")
    assert e.metadata["agent"]["position"]["x"] == pytest.approx(start["x"] + 0.25)
    e = sim.step(action="MoveLeft")          # facing +x, left is +z
    assert e.metadata["agent"]["position"]["z"] == pytest.approx(start["z"] + 0.5)
    for action in ("LookDown", "LookDown"):
        assert sim.step(action=action).metadata["lastActionSuccess"]
    e = sim.step(action="LookDown")          # past 60° down: refused, as in ai2thor
    assert not e.metadata["lastActionSuccess"] and e.metadata["agent"]["cameraHorizon"] == 60.0
    # walk ahead until something stops the agent; the refused move leaves it where it was
    for _ in range(40):
        before = e.metadata["agent"]["position"]
        e = sim.step(action="MoveAhead")
        if not e.metadata["lastActionSuccess"]:
            break
    assert not e.metadata["lastActionSuccess"] and "blocked" in e.metadata["errorMessage"]
    assert e.metadata["agent"]["position"] == before
    for q in (e.metadata["agent"]["position"][k] for k in "xz"):
        assert q / 0.25 == pytest.approx(round(q / 0.25))


def test_reachable_positions_are_free_grid_points_connected_to_the_start(sim):
    e = sim.reset(ROOM)
    points = sim.step(action="GetReachablePositions").metadata["actionReturn"]
    assert len(points) > 50
    xz = np.array([[p["x"], p["z"]] for p in points])
    assert (np.abs(xz / 0.25 - np.round(xz / 0.25)) < 1e-6).all()
    assert (sim.nav.clearance(xz) >= 0.2 - 1e-9).all()       # the capsule fits at every one
    assert [e.metadata["agent"]["position"][k] for k in "xz"] in xz.tolist()
    # nowhere inside furniture: the table's footprint holds none of them
    table = sim.room.object(TABLE).box
    assert not ((xz > table[0, [0, 2]]) & (xz < table[1, [0, 2]])).all(axis=1).any()
    for p in points[::10]:
        assert _teleport(sim, p, 0, 0).metadata["lastActionSuccess"]


def test_the_agent_starts_where_its_episode_does_in_every_loaded_room(url):
    # ai2thor put each episode's agent on a reachable position; the collision model agrees
    for room in [f"FloorPlan{fp}_v{v}" for fp in (28, 201, 301) for v in range(4)]:
        c = Controller(scene=room, width=16, height=16, database_url=url)
        start = c.room.agent_position
        assert c.nav.free(start[[0, 2]]), (room, c.nav.blocker(start[[0, 2]]))
        assert c.last_event.metadata["agent"]["position"]["x"] == pytest.approx(round(start[0] / 0.25) * 0.25)
        assert len(c.reachable_positions()) > 50, room


def test_two_agents_have_their_own_poses_and_collide(url):
    c = make_controller(scene=ROOM, agentCount=2, width=64, height=64, database_url=url)
    e = c.last_event
    a0, a1 = (ev.metadata["agent"]["position"] for ev in e.events)
    assert a0 != a1
    e = c.step(action="RotateLeft", agentId=1)
    assert e.events[1].metadata["agent"]["rotation"]["y"] != e.events[0].metadata["agent"]["rotation"]["y"]
    assert e.metadata["agentId"] == 1 and e.events[0].metadata["agent"]["position"] == a0
    with pytest.raises(BadInput, match="taken by agent 0"):
        _teleport(c, a0, 0, 0, agentId=1)
    # agent 1 two steps ahead of agent 0 (capsules 0.2 m in radius): agent 0 cannot step up to it
    ahead = dict(a0, z=a0["z"] + 0.5)
    assert c.nav.segment_free([a0["x"], a0["z"]], [ahead["x"], ahead["z"]])
    _teleport(c, ahead, 0, 0, agentId=1)
    e = c.step(action="MoveAhead", agentId=0)
    assert not e.metadata["lastActionSuccess"] and "agent 1" in e.metadata["errorMessage"]
    assert e.events[0].metadata["agent"]["position"] == a0
    c.stop()


def test_a_closed_fridge_hides_what_is_in_it_and_opening_shows_it(sim):
    e = sim.reset(ROOM)
    fridge = [o for o in e.metadata["objects"] if o["objectId"] == FRIDGE][0]
    assert fridge["openable"] and fridge["isOpen"]            # the episode starts it ajar
    assert sim.room.object(MUG_IN_FRIDGE).parent_id == FRIDGE
    # a pose that sees the mug with the fridge open
    near = [p for p in sim.step(action="GetReachablePositions").metadata["actionReturn"]
            if np.hypot(p["x"] + 0.43, p["z"] + 0.95) < 1.5]
    seen = next(((p, yaw, horizon) for p in near for yaw in (0, 90, 180, 270) for horizon in (0, 30)
                 if MUG_IN_FRIDGE in _teleport(sim, p, yaw, horizon).instance_masks), None)
    assert seen is not None
    e = sim.step(action="CloseObject", objectId=FRIDGE)
    assert e.metadata["lastActionSuccess"], e.metadata["errorMessage"]
    assert MUG_IN_FRIDGE not in e.instance_masks and FRIDGE in e.instance_masks
    assert not [o for o in e.metadata["objects"] if o["objectId"] == MUG_IN_FRIDGE][0]["visible"]
    e = sim.step(action="OpenObject", objectId=FRIDGE)
    assert e.metadata["lastActionSuccess"] and MUG_IN_FRIDGE in e.instance_masks
    e = sim.step(action="OpenObject", objectId=TABLE)
    assert not e.metadata["lastActionSuccess"] and "not openable" in e.metadata["errorMessage"]


def _looking_down_at(room, object_id, size=64):
    """The object index under the centre pixel of a camera 1 m straight above the object's box."""
    from keqa.env.render import RoomRenderer

    centre = room.object(object_id).box.mean(axis=0)
    c2w = camera.camera_to_world(centre + [0.0, 1.0, 0.0], 0.0, 90.0)
    frame = RoomRenderer(room).render(camera.Intrinsics(size, size, 30.0), c2w)
    return room.objects[frame.object_index[size // 2, size // 2]].object_id


@pytest.mark.parametrize("held,holder", [
    ("Tomato|-00.41|+00.86|-03.22", "CounterTop|-01.94|+00.98|-03.67"),      # in the sink, under the counter's slab
    ("CreditCard|-03.67|+00.82|-03.17", "DiningTable|-03.59|+00.00|-03.26"),  # lying 4 mm into the table top
])
def test_what_lies_sunk_in_furniture_shows_through_a_hole_in_its_top(sim, held, holder):
    import copy

    room = sim.room
    assert room.object(holder).holes
    assert _looking_down_at(room, held) == held
    whole = copy.deepcopy(room)                  # the same room drawn without holes hides it
    for o in whole.objects:
        o.holes = []
    assert _looking_down_at(whole, held) == holder


def test_an_open_drawer_slides_out_with_what_it_holds(sim):
    e = sim.reset(ROOM)
    drawer = next(o for o in sim.room.objects if o.category == "Drawer")
    before = next(o for o in e.metadata["objects"] if o["objectId"] == drawer.object_id)
    e = sim.step(action="OpenObject", objectId=drawer.object_id, forceAction=True)
    after = next(o for o in e.metadata["objects"] if o["objectId"] == drawer.object_id)
    assert after["isOpen"] and after["axisAlignedBoundingBox"]["center"] != before["axisAlignedBoundingBox"]["center"]
    sim.step(action="CloseObject", objectId=drawer.object_id, forceAction=True)


@pytest.mark.parametrize("kwargs,message", [
    ({"action": "Fly"}, "unknown action 'Fly'"),
    ({"action": "MoveAhead", "speed": 2}, "unknown arguments: speed"),
    ({"action": "Teleport", "position": {"x": 40.0, "y": 0.9, "z": 0.0}}, "outside room"),
    ({"action": "Teleport", "position": {"x": -3.2, "y": 0.9, "z": -0.45}}, "DiningTable"),
    ({"action": "Teleport", "horizon": 80}, "outside -30..60"),
    ({"action": "OpenObject", "objectId": "Fridge|nowhere"}, "no object"),
    ({"action": "MoveAhead", "agentId": 1}, "agentId 1"),
])
def test_bad_calls_are_clear_errors(sim, kwargs, message):
    sim.reset(ROOM)
    with pytest.raises(BadInput, match=message.replace("|", r"\|").replace("(", r"\(")):
        sim.step(**kwargs)


def test_unknown_rooms_and_simulators_are_clear_errors(url):
    with pytest.raises(BadInput, match="unknown room"):
        Controller(scene="FloorPlan28_v99", database_url=url)
    with pytest.raises(BadInput, match="not in the database"):
        Controller(scene="FloorPlan29_v0", database_url=url)
    with pytest.raises(BadInput, match="unknown arguments"):
        Controller(scene=ROOM, database_url=url, widht=300)
    with pytest.raises(BadInput, match="unknown environment"):
        make_controller("habitat", scene=ROOM)
    if importlib.util.find_spec("ai2thor") is None:
        with pytest.raises(KeqaError, match="needs the ai2thor package") as err:
            make_controller("ai2thor", scene=ROOM)
        assert "pip install ai2thor" in str(err.value)


def _keqa(*args):
    return subprocess.run([*KEQA, *args], capture_output=True, text=True, env=dict(os.environ), timeout=300)


def test_cli_render_writes_the_images(url, tmp_path):
    from PIL import Image

    done = _keqa("env", "render", "--scene", ROOM, "--pose", "-2.5,-1.25,90,30", "--width", "120",
                 "--height", "90", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    for name in ("rgb.png", "depth.png", "instances.png", "semantic.png"):
        assert Image.open(tmp_path / name).size == (120, 90)
        assert f"wrote {tmp_path / name}" in done.stdout
    depth = np.load(tmp_path / "depth.npy")
    assert depth.shape == (90, 120) and 0.1 < depth.min() and depth.max() < 10
    done = _keqa("env", "reachable", "--scene", ROOM)
    assert done.returncode == 0 and "reachable positions" in done.stdout


@pytest.mark.parametrize("args,message", [
    (["--scene", "FloorPlan28_v99"], "unknown room"),
    (["--scene", ROOM, "--pose", "1,2"], "is not x,z,yaw,horizon"),
    (["--scene", ROOM, "--pose", "-3.2,-0.45,0,0"], "is not free"),
    (["--scene", ROOM, "--env", "ai2thor"], "ai2thor"),
])
def test_cli_bad_input_is_one_clear_line(url, tmp_path, args, message):
    done = _keqa("env", "render", *args, "--out", str(tmp_path))
    assert done.returncode != 0
    assert message in done.stderr and "Traceback" not in done.stderr


def test_a_drawer_stops_short_of_what_stands_in_its_way():
    """A drawer slides toward the room's centre by 0.8 of its depth, unless a box stands in its way
    (a table in front of the counter): then it stops 1 cm short of it. Its cabinet does not stop it."""
    from keqa.env.render import DRAWER_CLEARANCE, drawer_shift
    from keqa.env.room import Room, RoomObject

    def obj(object_id, low, high, **kw):
        box = np.array([low, high], dtype=float)
        return RoomObject(object_id, object_id.split("|")[0], box, box.mean(axis=0), np.zeros(3), None, False, **kw)

    drawer = obj("Drawer|a", [0.0, 0.7, 0.0], [0.5, 0.85, 0.5], openable=True)
    cabinet = obj("Cabinet|a", [0.0, 0.0, 0.0], [0.5, 0.9, 0.5])
    floor = obj("Floor|a", [-1.0, -0.1, -1.0], [5.0, 0.0, 5.0], structural=True)
    room = Room("R", 1, [drawer, cabinet, floor], None, None, 0.0, np.array([[-1.0, -1.0], [5.0, 5.0]]), 2.5)
    assert drawer_shift(drawer, room) == pytest.approx([0.0, 0.0, 0.4])      # free: 0.8 of its 0.5 m depth
    table = obj("DiningTable|a", [-0.2, 0.0, 0.75], [1.0, 0.8, 1.5])
    room = Room("R", 1, [drawer, cabinet, table, floor], None, None, 0.0, np.array([[-1.0, -1.0], [5.0, 5.0]]), 2.5)
    assert drawer_shift(drawer, room) == pytest.approx([0.0, 0.0, 0.25 - DRAWER_CLEARANCE])


def test_a_drawer_takes_along_what_lies_in_it_not_what_stands_on_it():
    """The scene graph's parents come from resting contact: a cabinet standing on a drawer's top is
    its child there, but only what lies inside the drawer's box slides out with it."""
    from keqa.env.render import drawer_contents, object_shifts
    from keqa.env.room import Room, RoomObject

    def obj(object_id, low, high, parent=None):
        box = np.array([low, high], dtype=float)
        return RoomObject(object_id, object_id.split("|")[0], box, box.mean(axis=0), np.zeros(3), parent, False)

    drawer = obj("Drawer|a", [0.0, 0.7, 0.0], [0.5, 0.85, 0.5])
    drawer.openable = True
    pen = obj("Pen|a", [0.1, 0.71, 0.1], [0.3, 0.72, 0.12], parent="Drawer|a")
    cabinet = obj("Cabinet|a", [0.0, 0.85, 0.0], [0.5, 1.5, 0.5], parent="Drawer|a")
    room = Room("R", 1, [drawer, pen, cabinet], None, None, 0.0, np.array([[-1.0, -1.0], [5.0, 5.0]]), 2.5)
    assert [o.object_id for o in drawer_contents(drawer, room)] == ["Pen|a"]
    assert set(object_shifts(room, frozenset({"Drawer|a"}))) == {"Drawer|a", "Pen|a"}
