"""A full scan of a room: the simulator driven through a fixed, deterministic plan, every frame
fused into the run's memory, then objects and relations built.

The plan: of the reachable positions (GetReachablePositions), a coarser subset that covers the
room: on a grid of ``spacing`` metres, for each cell the reachable position nearest its centre
(ties by coordinates). At each such viewpoint the agent looks around: yaws 0, 90, 180, 270 at
horizons 0, 30 and 60 (12 frames). Then each openable receptacle within ``REACH`` of the
viewpoint and not looked into yet is opened, looked at (facing it, at the horizon of its centre
and at 60 degrees down, from the viewpoint and again from the reachable position nearest it:
into a box on the floor one sees only from close by), and closed again. A drawer slides out
with what it holds when it opens (in AI2-THOR as here); the agent knows how far, since it pulled
it (the simulator's metadata reports the drawer's box open and closed), and fusion puts what it
sees in the open drawer back where it rests once the drawer is closed (Shot.moved).

Resuming: the plan depends only on the room, so it is rebuilt identically; the run's stored steps
say how many of its frames are fused, and the scan goes on with the next one (opening first what
that frame needs open). The memory after a resume is the memory of an uninterrupted run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from keqa.errors import KeqaError
from keqa.memory import objects, store
from keqa.perception import make_perception
from keqa.perception.fusion import (DEFAULT_FREE_LATTICE, DEFAULT_FREE_STRIDE, DEFAULT_VOXEL, Pose, check_voxel,
                                   frame_voxels)

SPACING = 1.0
YAWS = (0.0, 90.0, 180.0, 270.0)
HORIZONS = (0.0, 30.0, 60.0)
REACH = 1.5            # metres from the agent, as ai2thor's default interaction distance
NEAR = 0.3             # an opened receptacle is looked into again from the position nearest it, if this much nearer
MOVED_MARGIN = 0.01    # metres round an opened drawer's box that move with it (its own faces lie on the box)
WIDTH = HEIGHT = 300
FOV = 90.0


@dataclass(frozen=True)
class Shot:
    """One frame of the plan: where to stand and look, and what must be open."""

    x: float
    y: float
    z: float
    yaw: float
    horizon: float
    open: str | None = None
    # Where what is open moved when it opened (a drawer slides out with what it holds): its open box
    # (low x, y, z, high x, y, z) and the shift; fusion moves the points seen in it back by it.
    moved: tuple[tuple[float, ...], tuple[float, float, float]] | None = None


def _xyz(d: dict) -> np.ndarray:
    return np.array([d["x"], d["y"], d["z"]], dtype=float)


def viewpoints(positions: list[dict], spacing: float = SPACING) -> list[dict]:
    """Of each ``spacing`` cell, the reachable position nearest its centre."""
    best: dict[tuple[int, int], tuple] = {}
    for p in positions:
        cell = (math.floor(p["x"] / spacing), math.floor(p["z"] / spacing))
        cx, cz = (cell[0] + 0.5) * spacing, (cell[1] + 0.5) * spacing
        key = ((p["x"] - cx) ** 2 + (p["z"] - cz) ** 2, p["x"], p["z"])
        if cell not in best or key < best[cell][0]:
            best[cell] = (key, p)
    return [best[c][1] for c in sorted(best)]


def _facing(agent: np.ndarray, camera_y: float, target: np.ndarray) -> tuple[float, float]:
    dx, dz = target[0] - agent[0], target[2] - agent[2]
    yaw = math.degrees(math.atan2(dx, dz)) % 360.0
    horizon = math.degrees(math.atan2(camera_y - target[1], math.hypot(dx, dz)))
    return round(yaw, 1), float(np.clip(round(horizon), -30.0, 60.0))


def _box(entry: dict) -> np.ndarray:
    c, size = entry["axisAlignedBoundingBox"]["center"], entry["axisAlignedBoundingBox"]["size"]
    return np.array([[c[a] - size[a] / 2 for a in "xyz"], [c[a] + size[a] / 2 for a in "xyz"]])


def _motion(controller, object_id: str, closed: dict):
    """How opening ``object_id`` moves it, as the simulator reports it: (open box, shift), or None
    where it does not move (a door turns on its hinge, a lid lifts: what is inside stays put)."""
    opened = controller.step(action="OpenObject", objectId=object_id, forceAction=True)
    entry = next(o for o in opened.metadata["objects"] if o["objectId"] == object_id)
    controller.step(action="CloseObject", objectId=object_id, forceAction=True)
    box = _box(entry)
    shift = box.mean(axis=0) - _box(closed).mean(axis=0)
    if np.abs(shift).max() < 1e-3:
        return None
    box += [[-MOVED_MARGIN], [MOVED_MARGIN]]
    return tuple(round(float(v), 4) for v in box.ravel()), tuple(round(float(v), 4) for v in shift)


def plan(controller, spacing: float = SPACING) -> list[Shot]:
    event = controller.step(action="GetReachablePositions")
    if not event.metadata.get("lastActionSuccess", True):
        raise KeqaError(f"the simulator found no reachable positions: {event.metadata.get('errorMessage')}")
    positions = event.metadata["actionReturn"]
    grid = np.array([[q["x"], q["z"]] for q in positions]).reshape(-1, 2)
    shots: list[Shot] = []
    looked_into: set[str] = set()
    for p in viewpoints(positions, spacing):
        for yaw in YAWS:
            for horizon in HORIZONS:
                shots.append(Shot(p["x"], p["y"], p["z"], yaw, horizon))
        here = controller.step(action="Teleport", position=p, rotation={"x": 0, "y": 0, "z": 0}, horizon=0)
        camera_y = here.metadata.get("cameraPosition", {}).get("y", p["y"])
        agent = _xyz(p)
        for o in sorted(here.metadata["objects"], key=lambda o: o["objectId"]):
            if (not o.get("openable") or not o.get("receptacle") or o.get("isOpen")
                    or o["objectId"] in looked_into):
                continue
            target = _xyz(o["position"])
            if math.hypot(target[0] - agent[0], target[2] - agent[2]) > REACH:
                continue
            looked_into.add(o["objectId"])
            moved = _motion(controller, o["objectId"], o)
            # From here, and from the reachable position nearest it: into a box on the floor or to
            # the back of a low cabinet one sees only from close by.
            nearest = positions[int(np.argmin(np.hypot(*(grid - target[[0, 2]]).T)))]
            stands = [p] + ([nearest] if math.dist((p["x"], p["z"]), (nearest["x"], nearest["z"])) >= NEAR else [])
            for q in stands:
                yaw, horizon = _facing(_xyz(q), camera_y - p["y"] + q["y"], target)
                for h in dict.fromkeys((horizon, 60.0)):
                    shots.append(Shot(q["x"], q["y"], q["z"], yaw, h, open=o["objectId"], moved=moved))
    return shots


def _shoot(controller, shot: Shot, is_open: str | None):
    """Bring the simulator to the shot (closing and opening what it needs) and take the frame."""
    if is_open != shot.open:
        if is_open is not None:
            controller.step(action="CloseObject", objectId=is_open, forceAction=True)
        if shot.open is not None:
            controller.step(action="OpenObject", objectId=shot.open, forceAction=True)
    event = controller.step(action="Teleport", position={"x": shot.x, "y": shot.y, "z": shot.z},
                            rotation={"x": 0, "y": shot.yaw, "z": 0}, horizon=shot.horizon)
    if not event.metadata.get("lastActionSuccess", True):
        raise KeqaError(f"the simulator refused to go to {shot}: {event.metadata.get('errorMessage')}")
    return event


def scan(conn, room: str | None = None, perception: str = "gt", voxel: float = DEFAULT_VOXEL,
         resume: int | None = None, max_steps: int | None = None, spacing: float = SPACING,
         progress=None, before_commit=None, perception_flags: dict | None = None) -> tuple[store.Run, dict]:
    """Scan ``room`` into a new run (or continue run ``resume``); the run and what was built.

    ``perception_flags``: keyword arguments of the perception mode (noisy's miss=0.2, learned's
    threshold=0.3); a resumed run perceives with the flags it was started with.

    ``max_steps`` stops once the run holds that many frames (status 'interrupted', resumable).
    ``progress(done, total)`` is called after each frame; ``before_commit`` see store.write_frame.
    """
    from threadpoolctl import threadpool_limits

    from keqa.env import make_controller

    # BLAS threads only contend on the small (N, 3) x (3, 3) products of back-projection (40 ms
    # with 2 threads on a busy 2-core machine, under 1 ms with one).
    threadpool_limits(1, user_api="blas")

    if resume is not None:
        run = store.get_run(conn, resume)
        if room is not None and room != run.room_id:
            raise KeqaError(f"run {run.run_id} is a scan of {run.room_id}, not of {room}")
        if run.status == "done":
            raise KeqaError(f"run {run.run_id} is finished already", hint="keqa memory show " + str(run.run_id))
        settings = run.settings
    else:
        if room is None:
            raise KeqaError("a scan needs --scene ROOM, or --resume RUN")
        flags = dict(perception_flags or {})
        # What the perception was made with (its settings()), and the flags that make it again on --resume.
        settings = {"kind": "full_scan", "perception": make_perception(perception, **flags).settings() | {"flags": flags},
                    "voxel": check_voxel(voxel), "free_stride": DEFAULT_FREE_STRIDE,
                    "free_lattice": DEFAULT_FREE_LATTICE, "spacing": spacing, "width": WIDTH, "height": HEIGHT, "fov": FOV}
    sense = make_perception(settings["perception"]["mode"], **settings["perception"].get("flags", {}))
    controller = make_controller(scene=room or run.room_id, width=settings["width"], height=settings["height"],
                                 fieldOfView=settings["fov"])
    try:
        shots = plan(controller, settings["spacing"])
        if resume is None:
            run = store.create_run(conn, room, settings)
        else:
            store.set_status(conn, run, "running")
        stop = len(shots) if max_steps is None else min(len(shots), max_steps)
        is_open = None
        try:
            for step in range(run.steps, stop):
                shot = shots[step]
                event = _shoot(controller, shot, is_open)
                is_open = shot.open
                fv = frame_voxels(event, sense.perceive(event), settings["voxel"], settings["free_stride"],
                                  settings.get("free_lattice", 1),   # runs made before lattices: every free voxel
                                  moved=shot.moved)
                store.write_frame(conn, run, step, Pose.of(event), fv, before_commit=before_commit)
                if progress is not None:
                    progress(step + 1, len(shots))
        except BaseException:
            conn.rollback()
            store.set_status(conn, run, "interrupted")
            raise
        if run.steps < len(shots):
            store.set_status(conn, run, "interrupted")
            return run, {"steps": run.steps, "total": len(shots)}
        built = objects.build(conn, run)
        store.set_status(conn, run, "done")
        return run, built | {"steps": run.steps, "total": len(shots)}
    finally:
        controller.stop()
