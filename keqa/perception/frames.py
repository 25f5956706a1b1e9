"""Frames rendered by the simulator for training and measuring segmentation, from one split's rooms.

Rooms are drawn seeded and spread over the split's layouts (round-robin over the FloorPlans in a
shuffled order, a random variant each), so a few hundred rooms cover every FloorPlan of the split
(training frames come from FloorPlans 1-25 of each room type only, test frames from 26-30). In each
room the agent is teleported to poses drawn from its reachable positions, any yaw, and horizons
weighted toward looking ahead and down (where the objects are), with the room's lighting seed
drawn too. Labels are the simulator's segmentation as the gt mode reads it: a ``categories()``
index per pixel, -1 where no object category is (walls, ceiling).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np
from tqdm import tqdm

from keqa.errors import BadInput
from keqa.paths import keqa_home

HORIZONS = (-30.0, 0.0, 30.0, 60.0)
HORIZON_WEIGHTS = (0.1, 0.35, 0.4, 0.15)
FRAMES_PER_ROOM = 8
CACHE_VERSION = 1      # bump when the renderer or the sampling changes: cached frames go stale


def split_rooms(conn, split: str) -> dict[str, list[str]]:
    """{layout: its room ids} of one split, as the database has them loaded."""
    rows = conn.execute(
        """SELECT r.layout_id, r.room_id FROM keqa.scene_rooms r JOIN keqa.scene_layouts l USING (layout_id)
            WHERE l.split = %s ORDER BY r.layout_id, r.variant""", (split,)).fetchall()
    out: dict[str, list[str]] = {}
    for layout, room in rows:
        out.setdefault(layout, []).append(room)
    return out


def choose_rooms(conn, split: str, n: int, seed: int) -> list[str]:
    """``n`` distinct rooms of the split, spread over its layouts, seeded."""
    layouts = split_rooms(conn, split)
    if not layouts:
        raise BadInput(f"the database has no {split} rooms", hint="load them: keqa scenes load")
    rng = np.random.default_rng([seed, 7])
    names = sorted(layouts)
    rng.shuffle(names)
    pools = {k: list(rng.permutation(layouts[k])) for k in names}
    chosen: list[str] = []
    while len(chosen) < n and any(pools.values()):
        for k in names:
            if pools[k] and len(chosen) < n:
                chosen.append(str(pools[k].pop()))
    return chosen


@dataclass
class View:
    room: str
    event: object            # the simulator's event (frame, depth_frame, segmentation ...)


def views(rooms: list[str], per_room: int, seed: int, width: int, height: int,
          progress: bool = False, desc: str = "rendering") -> Iterator[View]:
    """``per_room`` seeded views of each room, as simulator events."""
    from keqa.env import make_controller

    bar = tqdm(total=len(rooms) * per_room, desc=desc, unit=" frames", disable=not progress)
    try:
        for k, room in enumerate(rooms):
            rng = np.random.default_rng([seed, k])
            controller = make_controller("keqa", scene=room, width=width, height=height,
                                         lightingSeed=int(rng.integers(1 << 16)))
            try:
                points = controller.reachable_positions()
                y = controller.last_event.metadata["agent"]["position"]["y"]
                for _ in range(per_room):
                    x, z = points[rng.integers(len(points))]
                    event = controller.step(action="Teleport", position={"x": float(x), "y": y, "z": float(z)},
                                            rotation={"x": 0, "y": float(rng.uniform(0, 360)), "z": 0},
                                            horizon=float(rng.choice(HORIZONS, p=HORIZON_WEIGHTS)))
                    yield View(room, event)
                    bar.update()
            finally:
                controller.stop()
    finally:
        bar.close()


@dataclass
class FrameSet:
    rgb: np.ndarray          # (N, S, S, 3) uint8
    depth: np.ndarray        # (N, S, S) float16, metres
    labels: np.ndarray       # (N, S, S) int16: categories() index or -1
    rooms: list[str]         # the room each frame came from

    def __len__(self) -> int:
        return len(self.labels)


def _cache_path(split: str, frames: int, seed: int, size: int, rooms: list[str]) -> Path:
    key = hashlib.sha256(f"{CACHE_VERSION}/{split}/{frames}/{seed}/{size}/{','.join(rooms)}".encode()).hexdigest()[:16]
    return keqa_home() / "cache" / "segmentation" / f"{split}-{frames}-s{seed}-{size}px-{key}.npz"


def training_frames(conn, frames: int, seed: int, size: int, split: str = "train", cache: bool = True,
                    progress: bool = False) -> FrameSet:
    """``frames`` frames of the split's rooms at ``size`` x ``size``: rendered at twice that and
    area-averaged (antialiased, as the learned mode's resize of a full frame is), labels nearest.
    Cached under keqa's home, keyed by the arguments and the rooms drawn."""
    from keqa.perception.gt import GtPerception
    from keqa.perception.segnet import prepare, resize_labels

    if frames < 1:
        raise BadInput(f"--frames {frames}: give at least 1")
    per_room = min(FRAMES_PER_ROOM, frames)
    rooms = choose_rooms(conn, split, -(-frames // per_room), seed)
    path = _cache_path(split, frames, seed, size, rooms)
    if cache and path.is_file():
        with np.load(path) as data:
            return FrameSet(data["rgb"], data["depth"], data["labels"], list(data["rooms"]))
    gt = GtPerception()
    rgb = np.zeros((frames, size, size, 3), np.uint8)
    depth = np.zeros((frames, size, size), np.float16)
    labels = np.zeros((frames, size, size), np.int16)
    where: list[str] = []
    for i, view in enumerate(views(rooms, per_room, seed, 2 * size, 2 * size, progress)):
        if i == frames:
            break
        e = view.event
        x = prepare(e.frame[None], e.depth_frame[None], size)[0]
        rgb[i] = (x[:3].permute(1, 2, 0).numpy() * 255.0 + 0.5).astype(np.uint8)
        depth[i] = _area(e.depth_frame, size)
        labels[i] = resize_labels(gt.perceive(e).labels[None], size)[0]
        where.append(view.room)
    result = FrameSet(rgb, depth, labels, where)
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, rgb=rgb, depth=depth, labels=labels, rooms=np.array(where))
        tmp.replace(path)
    return result


def _area(depth: np.ndarray, size: int) -> np.ndarray:
    """A (k*size, k*size) depth image averaged over k x k blocks (as ``prepare`` averages it)."""
    h, w = depth.shape
    return np.asarray(depth, np.float32).reshape(size, h // size, size, w // size).mean(axis=(1, 3))
