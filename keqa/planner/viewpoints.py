"""Candidate viewpoints and what each would see, by casting against memory.

Candidates: of the reachable positions, the one nearest the centre of each ``SPACING`` cell
(finer than the full scan's 1 m), each with the look-around's 4 yaws x horizons 0/30/60. For each
view, ``RAYS`` x ``RAYS`` rays through its field of view are marched through memory's voxels (a
step ``STEP`` voxels long, up to ``RANGE`` metres): an occupied voxel blocks
(its cell is seen, what lies behind it is not), unknown space lets the ray on. A view's gain is the
set of cells its rays reach that the planner still wants to see (relevant and not observed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keqa.env import camera
from keqa.planner.regions import CELL, Bounds

SPACING = 0.5
YAWS = (0.0, 90.0, 180.0, 270.0)
HORIZONS = (0.0, 30.0, 60.0)
RAYS = 10
RANGE = 4.0
STEP = 2             # voxels a ray marches per sample; occupancy is grown by a voxel so no surface is skipped
FOV = 90.0
BATCH = 64           # views cast together (their samples stay in the cache)


@dataclass
class Views:
    node: np.ndarray        # (V,) grid node of each view's position
    yaw: np.ndarray         # (V,)
    horizon: np.ndarray     # (V,)


def candidates(xz: np.ndarray, spacing: float = SPACING) -> np.ndarray:
    """Grid nodes: per ``spacing`` cell, the reachable position nearest its centre."""
    cell = np.floor(xz / spacing).astype(np.int64)
    centre = (cell + 0.5) * spacing
    d = np.hypot(*(xz - centre).T)
    order = np.lexsort((xz[:, 1], xz[:, 0], d, cell[:, 1], cell[:, 0]))
    _, first = np.unique(cell[order], axis=0, return_index=True)
    return np.sort(order[first])


def views_of(nodes: np.ndarray) -> Views:
    n = np.repeat(nodes, len(YAWS) * len(HORIZONS))
    yaw = np.tile(np.repeat(YAWS, len(HORIZONS)), len(nodes))
    horizon = np.tile(HORIZONS, len(nodes) * len(YAWS))
    return Views(n, np.asarray(yaw, dtype=float), np.asarray(horizon, dtype=float))


class Caster:
    """Rays of views marched through memory's voxels, over the bounds.

    Where a view's samples fall (the voxel and the cell of each) depends on its pose alone, so each
    view is marched once and its samples kept; a decision only looks them up in the occupancy it has
    now (``occupancy``)."""

    def __init__(self, bounds: Bounds, voxel: float):
        self.bounds, self.voxel = bounds, voxel
        self.lo_voxel = np.floor(bounds.lo / voxel + 1e-9).astype(np.int64)
        self.shape = tuple(int(v) for v in np.ceil(np.array(bounds.shape) * CELL / voxel + 1e-9))
        pixel = camera.Intrinsics(RAYS, RAYS, FOV).pixel_rays.reshape(-1, 3)
        self.pixel_rays = pixel / np.linalg.norm(pixel, axis=1, keepdims=True)
        self.steps = np.arange(1, int(RANGE / (STEP * voxel)) + 1) * STEP * voxel
        self._samples: dict[tuple[float, ...], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}   # by _key

    def occupancy(self, occupied_ijk: np.ndarray) -> np.ndarray:
        """Memory's occupied voxels ((N, 3) indices) as a flat bool grid over the bounds, grown by a
        voxel, with one more entry (False) that samples outside the bounds look up."""
        occupied = np.zeros(self.shape, dtype=bool)
        ijk = np.asarray(occupied_ijk, dtype=np.int64).reshape(-1, 3) - self.lo_voxel
        occupied[tuple(ijk[((ijk >= 0) & (ijk < np.array(self.shape))).all(axis=1)].T)] = True
        grown = occupied.copy()
        for axis in range(3):        # each voxel's six face neighbours
            ahead, behind = [slice(None)] * 3, [slice(None)] * 3
            ahead[axis], behind[axis] = slice(1, None), slice(None, -1)
            grown[tuple(ahead)] |= occupied[tuple(behind)]
            grown[tuple(behind)] |= occupied[tuple(ahead)]
        return np.append(grown.ravel(), False)

    def _march(self, origins: np.ndarray, yaws: np.ndarray, horizons: np.ndarray) -> None:
        """Keep, per view not marched yet, where its samples fall: per ray and sample, the flat index of
        its voxel (the outside entry where it lies outside the bounds) and of its cell; per ray, how
        many samples it has before it first leaves the bounds."""
        fresh = {}
        for o, y, h in zip(origins, yaws, horizons):
            fresh.setdefault(_key(o, y, h), (o, y, h))
        fresh = {k: v for k, v in fresh.items() if k not in self._samples}
        if not fresh:
            return
        o, y, h = (np.array(v) for v in zip(*fresh.values()))
        dirs = np.stack([self.pixel_rays @ camera.camera_to_world(*v)[:3, :3].T for v in zip(o, y, h)])  # (B, R, 3)
        points = o[:, None, None, :] + dirs[:, :, None, :] * self.steps[None, None, :, None]           # (B, R, S, 3)
        v = np.floor(points / self.voxel).astype(np.int64) - self.lo_voxel
        inside = ((v >= 0) & (v < np.array(self.shape))).all(axis=-1)
        voxel = np.where(inside, _flat(v, self.shape), int(np.prod(self.shape))).astype(np.int32)
        cells = np.floor((points - self.bounds.lo) / CELL).astype(np.int64)
        cells = np.clip(cells, 0, np.array(self.bounds.shape) - 1)      # kept samples lie inside
        cell = _flat(cells, self.bounds.shape).astype(np.int32)
        before = np.where(inside.all(axis=-1), inside.shape[-1], (~inside).argmax(axis=-1))
        for n, key in enumerate(fresh):
            self._samples[key] = (voxel[n], cell[n], before[n])

    def seen_cells(self, occupancy: np.ndarray, origins: np.ndarray, yaws: np.ndarray,
                   horizons: np.ndarray, reach: float | None = None) -> list[np.ndarray]:
        """Per view (origin, yaw, horizon), the flat indices (into the bounds' cells) of the cells its rays
        reach in ``occupancy`` (``Caster.occupancy``) within ``reach`` metres (default RANGE), each once, in
        order."""
        within = len(self.steps) if reach is None else int(np.searchsorted(self.steps, reach, side="right"))
        out = []
        cells = int(np.prod(self.bounds.shape))
        for b in range(0, len(origins), BATCH):
            o, y, h = origins[b:b + BATCH], yaws[b:b + BATCH], horizons[b:b + BATCH]
            self._march(o, y, h)
            samples = [self._samples[_key(*v)] for v in zip(o, y, h)]
            voxel, cell, before = (np.stack(a) for a in zip(*samples))          # (B, R, S), (B, R, S), (B, R)
            hit = occupancy[voxel]
            # a ray goes on until it leaves the bounds or hits: samples up to its first hit (included)
            first_hit = np.where(hit.any(axis=-1), hit.argmax(axis=-1), hit.shape[-1] - 1)
            keep = np.arange(hit.shape[-1]) < np.minimum(np.minimum(first_hit + 1, before), within)[..., None]
            seen = np.zeros((len(samples), cells), dtype=bool)
            seen[np.nonzero(keep)[0], cell[keep]] = True
            out += [np.flatnonzero(v) for v in seen]
        return out


def _flat(ijk: np.ndarray, shape: tuple[int, int, int]) -> np.ndarray:
    """Flat (C order) indices of (..., 3) indices inside ``shape``; indices outside give numbers that mean nothing."""
    return (ijk[..., 0] * shape[1] + ijk[..., 1]) * shape[2] + ijk[..., 2]


def _key(origin: np.ndarray, yaw, horizon) -> tuple[float, ...]:
    return (*origin.tolist(), float(yaw), float(horizon))


def gains(caster: Caster, occupancy: np.ndarray, views: Views, xz: np.ndarray, floor_y: float,
          camera_height: float, wanted: np.ndarray, reach: float | None = None) -> list[np.ndarray]:
    """Per view, the flat indices of ``wanted`` cells (a bool array over the bounds' cells) it would see
    within ``reach`` metres (default RANGE)."""
    flat = wanted.ravel()
    origins = np.column_stack([xz[views.node, 0], np.full(len(views.node), floor_y + camera_height),
                               xz[views.node, 1]])
    return [seen[flat[seen]] for seen in caster.seen_cells(occupancy, origins, views.yaw, views.horizon, reach)]
