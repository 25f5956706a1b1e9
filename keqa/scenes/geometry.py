"""Pose and box geometry in AI2-THOR's frame: x and z on the floor, y up, metres, Unity Euler
angles in degrees.

Unity applies Euler angles about the world axes z first, then x, then y (R = Ry·Rx·Rz, with the
usual right-hand matrices: Unity's left-handed frame and its clockwise-positive angles cancel).
Checked on the data: with this order the object-oriented box of every default object with
turns about two or more axes is axis-aligned in the object's frame; with any other order most
are not (tests/test_scenes.py).

A box is a (2, 3) array: its low and high corners.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

# Positions and angles within these of the default pose are the default pose (physics jitter).
SAME_POSITION = 0.01
SAME_ANGLE = 1.0
# Boxes that interpenetrate by less than this on some axis only touch.
TOUCH = 0.005


def rotation_matrix(rotation) -> np.ndarray:
    x, y, z = np.radians(np.asarray(rotation, dtype=float))
    cx, sx, cy, sy, cz, sz = np.cos(x), np.sin(x), np.cos(y), np.sin(y), np.cos(z), np.sin(z)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return ry @ rx @ rz


def local_corners(corners: np.ndarray, position, rotation) -> np.ndarray:
    """World points of an object at a pose -> the same points in the object's frame."""
    return (corners - position) @ rotation_matrix(rotation)


def world_corners(local: np.ndarray, position, rotation) -> np.ndarray:
    return local @ rotation_matrix(rotation).T + position


def corners(box: np.ndarray) -> np.ndarray:
    return np.array(list(itertools.product(*box.T)))


def bounds(points: np.ndarray) -> np.ndarray:
    return np.array([points.min(axis=0), points.max(axis=0)])


def object_frame_box(oobb: np.ndarray, box: np.ndarray, position, rotation) -> np.ndarray:
    """The corners, in the object's frame, of a box round the object at its default pose.

    The object lies inside its object-oriented box and inside its axis-aligned box alike, so the
    object-oriented box is cut down to the axis-aligned one's extent in the object's frame (the
    object-oriented boxes of irregular objects, a teddy bear, are loose by up to 14 cm).
    """
    own = bounds(local_corners(oobb, position, rotation))
    other = bounds(local_corners(corners(box), position, rotation))
    return corners(np.array([np.maximum(own[0], other[0]), np.minimum(own[1], other[1])]))


def same_pose(obj, position, rotation) -> bool:
    return bool(np.linalg.norm(np.asarray(position) - obj.position) < SAME_POSITION and same_turn(obj, rotation))


def same_turn(obj, rotation) -> bool:
    turn = (np.asarray(rotation) - obj.rotation + 180.0) % 360.0 - 180.0
    return bool(np.all(np.abs(turn) < SAME_ANGLE))


def posed(obj, position, rotation, placement: str = "moved"):
    """The object at another pose, its box moved with it: shifted for a pure shift; else its box
    in its own frame turned to the new pose, the new axis-aligned box taken from those corners."""
    position, rotation = np.asarray(position, dtype=float), np.asarray(rotation, dtype=float)
    if same_turn(obj, rotation):
        box = obj.box + (position - obj.position)
    else:
        box = bounds(world_corners(obj.local, position, rotation))
    return dataclasses.replace(obj, box=box, position=position, rotation=rotation, placement=placement)


def arranged(objects: list, poses: list[dict]) -> list:
    """The objects with an episode's poses (matched by object name); objects it does not name keep
    their default pose, and so do those it leaves where they were."""
    by_name = {p["name"]: p for p in poses}
    out = []
    for obj in objects:
        p = by_name.get(obj.name)
        if p is not None:
            position = [p["position"][k] for k in "xyz"]
            rotation = [p["rotation"][k] for k in "xyz"]
            if not same_pose(obj, position, rotation):
                obj = posed(obj, position, rotation)
        out.append(obj)
    return out


def quarter_turned(box: np.ndarray, quarter_turns: int) -> np.ndarray:
    """A box turned about the vertical through the origin by quarter turns (Unity's sense: a
    quarter turn takes +z to +x); such a turn keeps an axis-aligned box exact."""
    (x0, y0, z0), (x1, y1, z1) = box.tolist()
    for _ in range(quarter_turns % 4):
        x0, z0, x1, z1 = z0, -x1, z1, -x0
    return np.array([[x0, y0, z0], [x1, y1, z1]])


def placed(obj, quarter_turns: int, centre_xz, bottom: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pivot, rotation and box of a copy of the object turned about the vertical by quarter turns,
    its box's footprint centred on ``centre_xz`` and its bottom at ``bottom``."""
    box = quarter_turned(obj.box - obj.position, quarter_turns)
    shift = np.array([centre_xz[0] - (box[0, 0] + box[1, 0]) / 2, bottom - box[0, 1],
                      centre_xz[1] - (box[0, 2] + box[1, 2]) / 2])
    rotation = obj.rotation + np.array([0.0, 90.0 * quarter_turns, 0.0])
    rotation[1] %= 360.0
    return shift, rotation, box + shift


def volume(box: np.ndarray) -> float:
    return float(np.prod(box[1] - box[0]))


def volumes(boxes: np.ndarray) -> np.ndarray:
    return np.prod(boxes[:, 1] - boxes[:, 0], axis=1)


def footprint_centre(box: np.ndarray) -> np.ndarray:
    """(x, z) of the middle of the box's top-down rectangle."""
    return (box[0, [0, 2]] + box[1, [0, 2]]) / 2


def supported_by(box: np.ndarray, receptacles: np.ndarray, tolerance: float = 0.02) -> np.ndarray:
    """Which of ``receptacles`` (n, 2, 3) the box rests in or on, by the rule of keqa.box_supported_by.

    The builder places added objects where the database's predicate will find them; the relations
    themselves are the database's to compute.
    """
    x, z = footprint_centre(box)
    r = receptacles
    return ((r[:, 0, 0] <= x) & (x <= r[:, 1, 0]) & (r[:, 0, 2] <= z) & (z <= r[:, 1, 2])
            & (r[:, 0, 1] - tolerance <= box[0, 1]) & (box[0, 1] <= r[:, 1, 1] + tolerance)
            & (volume(box) < volumes(r)))


def blocking(box: np.ndarray, boxes: np.ndarray, within: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """Indices of ``boxes`` (n, 2, 3) that interpenetrate ``box`` by more than a touch, leaving out
    the fixed ones (furniture, by the mask ``fixed``) that hold it, or the box ``within`` (its
    receptacle), wholly inside them: the dresser round a drawer's contents, the sink round its basin."""
    depth = np.minimum(box[1], boxes[:, 1]) - np.maximum(box[0], boxes[:, 0])
    hits = np.flatnonzero((depth > TOUCH).all(axis=1))
    return np.array([k for k in hits if not (fixed[k] and (encloses(boxes[k], box) or encloses(boxes[k], within)))],
                    dtype=int)


def encloses(outer: np.ndarray, inner: np.ndarray) -> bool:
    return bool((outer[0] <= inner[0] + TOUCH).all() and (outer[1] >= inner[1] - TOUCH).all())
