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
    """Memory's occupied voxels as a dense grid over the bounds, for marching rays."""

    def __init__(self, bounds: Bounds, voxel: float, occupied_ijk: np.ndarray):
        self.bounds, self.voxel = bounds, voxel
        self.lo_voxel = np.floor(bounds.lo / voxel + 1e-9).astype(np.int64)
        self.shape = tuple(int(v) for v in np.ceil(np.array(bounds.shape) * CELL / voxel + 1e-9))
        self.occupied = np.zeros(self.shape, dtype=bool)
        if len(occupied_ijk):
            ijk = occupied_ijk - self.lo_voxel
            keep = ((ijk >= 0) & (ijk < np.array(self.shape))).all(axis=1)
            self.occupied[tuple(ijk[keep].T)] = True
            from scipy.ndimage import binary_dilation

            self.occupied = binary_dilation(self.occupied, iterations=1)
        pixel = camera.Intrinsics(RAYS, RAYS, FOV).pixel_rays.reshape(-1, 3)
        self.pixel_rays = pixel / np.linalg.norm(pixel, axis=1, keepdims=True)
        self.steps = np.arange(1, int(RANGE / (STEP * voxel)) + 1) * STEP * voxel

    def seen_cells(self, origins: np.ndarray, yaws: np.ndarray, horizons: np.ndarray) -> list[np.ndarray]:
        """Per view (origin, yaw, horizon), the flat indices (into the bounds' cells) of the cells its rays
        reach, each once."""
        dirs = np.stack([self.pixel_rays @ camera.camera_to_world(o, y, h)[:3, :3].T
                         for o, y, h in zip(origins, yaws, horizons)])                          # (B, R, 3)
        points = origins[:, None, None, :] + dirs[:, :, None, :] * self.steps[None, None, :, None]  # (B, R, S, 3)
        v = np.floor(points / self.voxel).astype(np.int64) - self.lo_voxel
        inside = ((v >= 0) & (v < np.array(self.shape))).all(axis=-1)
        vc = np.where(inside[..., None], v, 0)
        hit = self.occupied[vc[..., 0], vc[..., 1], vc[..., 2]] & inside
        # a ray goes on until it leaves the bounds or hits: samples up to its first hit (included)
        first_hit = np.where(hit.any(axis=-1), hit.argmax(axis=-1), hit.shape[-1] - 1)
        left = np.cumsum(~inside, axis=-1) > 0
        keep = (np.arange(hit.shape[-1]) <= first_hit[..., None]) & ~left
        cells = np.floor((points - self.bounds.lo) / CELL).astype(np.int64)
        cells = np.minimum(np.maximum(cells, 0), np.array(self.bounds.shape) - 1)   # kept samples lie inside
        flat = np.ravel_multi_index(tuple(np.moveaxis(cells, -1, 0)), self.bounds.shape)
        return [np.unique(flat[b][keep[b]]) for b in range(len(origins))]


BATCH = 16


def gains(caster: Caster, views: Views, xz: np.ndarray, floor_y: float, camera_height: float,
          wanted: np.ndarray) -> list[np.ndarray]:
    """Per view, the flat indices of ``wanted`` cells (a bool array over the bounds' cells) it would see."""
    flat = wanted.ravel()
    origins = np.column_stack([xz[views.node, 0], np.full(len(views.node), floor_y + camera_height),
                               xz[views.node, 1]])
    out = []
    for b in range(0, len(origins), BATCH):
        for seen in caster.seen_cells(origins[b:b + BATCH], views.yaw[b:b + BATCH], views.horizon[b:b + BATCH]):
            out.append(seen[flat[seen]])
    return out
