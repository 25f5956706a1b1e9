"""Back-projection of one labelled frame into voxel observations, aggregated in numpy.

A frame's contribution to memory, per voxel it touches (each counted once per frame):
- ``seen`` +1 for every voxel a sampled ray passes through (free space) or ends in;
- ``occupied`` +1 for every voxel a depth pixel ends in (a surface point);
- per (voxel, category) of labelled pixels: ``observations`` +1, ``score`` + the mean pixel score,
  the extent (min/max x, y, z) of those pixels' points, which boxes are made from, and ``seams`` +1
  where one of them lies on a seam: next to a pixel of another instance of the same category (where
  the perception tells instances apart). Two drawers side by side are one block of Drawer voxels;
  the seam between them is what lets clustering cut it in two.

Free space is sampled, not traced exactly: every ``free_stride``-th pixel in both directions casts
a ray, sampled every voxel length from the camera up to one voxel short of the surface it hits
(so a surface's own voxel is never called free). At the 5 cm default and stride 12 that is 625
rays a 300x300 frame: near the camera they overlap and cover most voxels; 3 m away they are
~25 cm apart, which the many frames of a scan fill in, and enough for a planner's "has this region
been seen". Of the free voxels sampled, only those on a lattice of every ``free_lattice``-th voxel
along each axis are written (2: one voxel in 8): free space is most of a frame's rows, and rows
are what an upsert costs, so a planner reads free space at 10 cm while surfaces keep 5 cm.
(A surface voxel off the lattice still counts every frame that saw it, as ``seen``.)

Voxel keys are packed into one int64 (``pack``: 21 bits an axis, offset by 2^20), the key memory
stores them by (migration 0011): the frame's arrays go to PostgreSQL as they are.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from keqa.env.camera import DEFAULT_FOV, Intrinsics, back_project, camera_position, camera_to_world
from keqa.errors import BadInput
from keqa.perception.base import Percept

DEFAULT_VOXEL = 0.05
DEFAULT_FREE_STRIDE = 12
DEFAULT_FREE_LATTICE = 2
MAX_RANGE = 10.0           # metres: depth beyond this (or none) is no surface
# Voxel keys pack into one int64: 21 bits per axis, offset so negative indices stay positive.
_BITS, _OFFSET = 21, 1 << 20


def check_voxel(voxel: float) -> float:
    if not (0.005 <= voxel <= 0.5):
        raise BadInput(f"voxel size {voxel} m is out of range", hint="give a size between 0.005 and 0.5 m")
    return float(voxel)


@dataclass(frozen=True)
class Pose:
    """Where a frame was taken: the agent's position (x, y, z), yaw and horizon (degrees)."""

    x: float
    y: float
    z: float
    yaw: float
    horizon: float

    @classmethod
    def of(cls, event) -> Pose:
        agent = event.metadata["agent"]
        p = agent["position"]
        return cls(float(p["x"]), float(p["y"]), float(p["z"]), float(agent["rotation"]["y"]),
                   float(agent["cameraHorizon"]))

    def camera_to_world(self, event) -> np.ndarray:
        cam = event.metadata.get("cameraPosition")
        origin = ([cam["x"], cam["y"], cam["z"]] if cam else camera_position([self.x, self.y, self.z]))
        return camera_to_world(origin, self.yaw, self.horizon)


@dataclass
class FrameVoxels:
    """One frame's voxel observations, unique keys, ready to write as one row of arrays.

    Voxel keys are packed: (i, j, k) in one int64 (``pack``/``unpack``), as memory stores them."""

    voxel_key: np.ndarray     # (N,) int64, sorted: every voxel touched
    occupied: np.ndarray      # (N,) int16: 1 where a surface point fell in it
    label_key: np.ndarray     # (M,) int64, sorted (then by category)
    label_category: np.ndarray  # (M,) int16: index into perception.categories()
    label_score: np.ndarray   # (M,) float32: mean pixel score
    label_lo: np.ndarray      # (M, 3) float32: the points' extent in the voxel
    label_hi: np.ndarray
    label_seam: np.ndarray    # (M,) int16: 1 where a seam pixel of the category fell in the voxel
    # What the perception told apart (None where it does not number instances): per (voxel,
    # category) that one instance alone held in this frame, that instance's per-frame number.
    segment_key: np.ndarray | None = None       # (S,) int64
    segment: np.ndarray | None = None           # (S,) int16
    segment_category: np.ndarray | None = None  # (S,) int16: index into perception.categories()

    @property
    def keys(self) -> np.ndarray:
        """(N, 3) int32: the voxels' (i, j, k)."""
        return unpack(self.voxel_key)

    @property
    def label_keys(self) -> np.ndarray:
        return unpack(self.label_key)


def pack(keys: np.ndarray) -> np.ndarray:
    k = keys.astype(np.int64) + _OFFSET
    return (k[:, 0] << (2 * _BITS)) | (k[:, 1] << _BITS) | k[:, 2]


def unpack(packed: np.ndarray) -> np.ndarray:
    mask = (1 << _BITS) - 1
    return (np.stack([packed >> (2 * _BITS), (packed >> _BITS) & mask, packed & mask], axis=1)
            - _OFFSET).astype(np.int32)


@lru_cache(maxsize=8)
def _intrinsics(width: int, height: int, fov: float) -> Intrinsics:
    return Intrinsics(width, height, fov)    # cached: its pixel rays are computed once


def seams(labels: np.ndarray, instances: np.ndarray | None) -> np.ndarray:
    """(H, W) bool: labelled pixels with a 4-neighbour of the same category but another instance."""
    out = np.zeros(labels.shape, dtype=bool)
    if instances is None:
        return out
    for axis in (0, 1):
        a = [slice(None)] * 2
        b = [slice(None)] * 2
        a[axis], b[axis] = slice(0, -1), slice(1, None)
        a, b = tuple(a), tuple(b)
        meet = (labels[a] >= 0) & (labels[a] == labels[b]) & (instances[a] != instances[b])
        out[a] |= meet
        out[b] |= meet
    return out


def segments_of(voxel: np.ndarray, voxels: np.ndarray, labels: np.ndarray, instances: np.ndarray):
    """(voxel keys, instance numbers, categories): the unique (voxel, category, instance) of labelled
    surface points, less the (voxel, category) pairs two instances share (a seam says nothing of
    which is which). ``voxel``: each point's index into ``voxels``, the frame's sorted voxel keys."""
    triple = np.unique((voxel * 4096 + labels.astype(np.int64)) * 65536 + instances)  # voxel, category, instance
    _, first, count = np.unique(triple // 65536, return_index=True, return_counts=True)
    alone = triple[first[count == 1]]
    return voxels[alone // 65536 // 4096], (alone % 65536).astype(np.int16), (alone // 65536 % 4096).astype(np.int16)


def frame_voxels(event, percept: Percept, voxel: float = DEFAULT_VOXEL,
                 free_stride: int = DEFAULT_FREE_STRIDE, free_lattice: int = DEFAULT_FREE_LATTICE,
                 moved=None, exclude=()) -> FrameVoxels:
    """The frame's voxel observations. ``moved`` ((x0, y0, z0, x1, y1, z1), (dx, dy, dz)): what the
    agent moved by opening it (a drawer it pulled out, with what it holds): surface points seen in
    that box are fused where they rest once it closes, shifted back (free space is where the rays
    went). ``exclude``: boxes (x0, y0, z0, x1, y1, z1) whose surface points are no part of the room
    (the other agents' bodies, where their poses say they stand): their pixels are not fused at all."""
    depth = np.asarray(event.depth_frame, dtype=np.float64)
    h, w = depth.shape
    intr = _intrinsics(w, h, float(event.metadata.get("fov", DEFAULT_FOV)))
    c2w = Pose.of(event).camera_to_world(event)
    surface = np.isfinite(depth) & (depth > 0) & (depth < MAX_RANGE)

    points = back_project(depth, intr, c2w, mask=surface)        # row-major over `surface`
    if len(exclude):
        boxes = np.asarray(exclude, dtype=float).reshape(-1, 2, 3)
        other = ((points[:, None] >= boxes[None, :, 0]) & (points[:, None] <= boxes[None, :, 1])).all(axis=2).any(axis=1)
        rows, cols = np.nonzero(surface)
        surface[rows[other], cols[other]] = False
        points = points[~other]
    seen_at = points
    if moved is not None:
        box = np.asarray(moved[0], dtype=float).reshape(2, 3)
        inside = ((points >= box[0]) & (points <= box[1])).all(axis=1)
        points = points.copy()
        points[inside] -= np.asarray(moved[1], dtype=float)
    hit = pack(np.floor(points / voxel).astype(np.int64))

    # Free space along sampled rays, stopping a voxel short of the surface.
    sub = np.zeros_like(surface)
    sub[free_stride // 2::free_stride, free_stride // 2::free_stride] = True
    ends = seen_at[sub[surface]]
    origin = c2w[:3, 3]
    span = ends - origin
    length = np.linalg.norm(span, axis=1)
    steps = np.arange(1, int(np.ceil(length.max(initial=0) / voxel)) + 1) * voxel
    along = steps[None, :] < (length - voxel)[:, None]
    ray, step = np.nonzero(along)
    free_points = origin + span[ray] * (steps[step] / length[ray])[:, None]
    free_keys = np.floor(free_points / voxel).astype(np.int64)
    if free_lattice > 1:
        free_keys = free_keys[(free_keys % free_lattice == 0).all(axis=1)]
    free = pack(free_keys)

    hit_u = np.unique(hit)
    all_u = np.union1d(hit_u, free)
    occupied = np.isin(all_u, hit_u, assume_unique=True).astype(np.int16)

    # Labelled points: one row per (voxel, category), with mean score and extent.
    labels = percept.labels[surface]
    scores = percept.scores[surface]
    keep = labels >= 0
    seam = seams(percept.labels, percept.instances)[surface][keep]
    lp, lc, ls = points[keep], labels[keep].astype(np.int64), scores[keep]
    voxel_index = np.searchsorted(hit_u, hit[keep])       # small ints, so (voxel, category) packs
    pair_u, inverse = np.unique(voxel_index * 4096 + lc, return_inverse=True)
    inverse = inverse.ravel()
    n = len(pair_u)
    count = np.bincount(inverse, minlength=n)
    score = np.bincount(inverse, weights=ls, minlength=n) / np.maximum(count, 1)
    on_seam = (np.bincount(inverse, weights=seam, minlength=n) > 0).astype(np.int16)
    order = np.argsort(inverse, kind="stable")
    starts = np.searchsorted(inverse[order], np.arange(n))
    sorted_points = lp[order]
    lo = np.minimum.reduceat(sorted_points, starts, axis=0) if n else np.zeros((0, 3))
    hi = np.maximum.reduceat(sorted_points, starts, axis=0) if n else np.zeros((0, 3))
    uk, uc = hit_u[pair_u // 4096], pair_u % 4096
    segment = (None,) * 3
    if percept.instances is not None:
        instances = percept.instances[surface][keep]
        own = instances >= 0
        segment = segments_of(voxel_index[own], hit_u, lc[own], instances[own])
    return FrameVoxels(voxel_key=all_u, occupied=occupied, label_key=uk,
                       label_category=uc.astype(np.int16), label_score=score.astype(np.float32),
                       label_lo=lo.astype(np.float32), label_hi=hi.astype(np.float32), label_seam=on_seam,
                       segment_key=segment[0], segment=segment[1], segment_category=segment[2])
