"""Where an agent can stand: the floor less furniture footprints and walls, on a grid.

The agent is a vertical capsule of radius AGENT_RADIUS. An object blocks it when it is not
pickupable (ai2thor's agent shoves small objects aside; here it passes them, since objects stay
where the room has them), it rises above a step's height and it comes down to below knee height:
furniture standing on the floor. What blocks is the object's axis-aligned footprint. Things
wholly above the knee (a counter's top on its cabinets, wall cabinets, windows, a TV on the wall)
leave the blocking to what stands under them or to the wall: an L-shaped counter's bounding box
would otherwise fence off the floor inside the L. Checked against the data: the agent's start of
96.2% of the rearrangement episodes (1,200 rooms, every fifth variant) is free in this model; the
rest stand where a bounding box is larger than the object (a desk's knee space, a bathtub). Open doors and drawers do not block (their
swing is not modelled). GetReachablePositions is the flood fill of the grid points of the floor
that are free, from the agent's start, stepping only along free segments.
"""

from __future__ import annotations

from collections import deque
from functools import cached_property

import numpy as np

from keqa.env.room import Room

AGENT_RADIUS = 0.2
STEP_HEIGHT = 0.1         # objects lower than this (a doormat) are stepped over
KNEE_HEIGHT = 0.5         # objects whose bottom is above this do not stand on the floor
SEGMENT_SAMPLES = 5       # points checked along a move, so a thin obstacle cannot be jumped


class Navigation:
    def __init__(self, room: Room, grid_size: float = 0.25, radius: float = AGENT_RADIUS):
        self.room, self.grid_size, self.radius = room, grid_size, radius
        step, knee = room.floor_y + STEP_HEIGHT, room.floor_y + KNEE_HEIGHT
        blocking = [o for o in room.objects
                    if not o.structural and not o.pickupable and o.box[1, 1] > step and o.box[0, 1] < knee]
        self.obstacles = [o.object_id for o in blocking]
        # (n, 2, 2) footprints: low (x, z) and high (x, z)
        self.footprints = np.array([o.box[:, [0, 2]] for o in blocking]).reshape(-1, 2, 2)

    def clearance(self, xz: np.ndarray) -> np.ndarray:
        """For (m, 2) points: the distance to the nearest obstacle footprint or wall (negative inside)."""
        xz = np.atleast_2d(xz)
        (x0, z0), (x1, z1) = self.room.extent
        walls = np.min(np.stack([xz[:, 0] - x0, x1 - xz[:, 0], xz[:, 1] - z0, z1 - xz[:, 1]]), axis=0)
        if not len(self.footprints):
            return walls
        lo, hi = self.footprints[None, :, 0], self.footprints[None, :, 1]
        outside = np.maximum(np.maximum(lo - xz[:, None], xz[:, None] - hi), 0.0)
        inside = np.min(np.minimum(xz[:, None] - lo, hi - xz[:, None]), axis=-1)   # depth into a box
        dist = np.where((outside > 0).any(axis=-1), np.linalg.norm(outside, axis=-1), -inside)
        return np.minimum(walls, dist.min(axis=1))

    def free(self, xz) -> bool:
        return bool(self.clearance(np.asarray(xz, dtype=float))[0] >= self.radius - 1e-9)

    def blocker(self, xz) -> str:
        """What keeps the agent from a point, for error messages: the largest obstacle within its
        radius (the table, not the cup on it), else the nearest, or 'a wall'."""
        xz = np.asarray(xz, dtype=float)
        (x0, z0), (x1, z1) = self.room.extent
        wall = min(xz[0] - x0, x1 - xz[0], xz[1] - z0, z1 - xz[1])
        if not len(self.footprints):
            return "a wall"
        outside = np.maximum(np.maximum(self.footprints[:, 0] - xz, xz - self.footprints[:, 1]), 0.0)
        dist = np.linalg.norm(outside, axis=-1)
        close = np.flatnonzero(dist < self.radius)
        if len(close):
            area = np.prod(self.footprints[close, 1] - self.footprints[close, 0], axis=1)
            return self.obstacles[close[int(np.argmax(area))]]
        k = int(np.argmin(dist))
        return "a wall" if wall < dist[k] else self.obstacles[k]

    def segment_free(self, a, b) -> bool:
        t = np.linspace(0.0, 1.0, SEGMENT_SAMPLES)[:, None]
        points = np.asarray(a, dtype=float) * (1 - t) + np.asarray(b, dtype=float) * t
        return bool((self.clearance(points) >= self.radius - 1e-9).all())

    def inside(self, xz) -> bool:
        (x0, z0), (x1, z1) = self.room.extent
        return bool(x0 <= xz[0] <= x1 and z0 <= xz[1] <= z1)

    def snap(self, xz) -> np.ndarray:
        g = self.grid_size
        return np.round(np.asarray(xz, dtype=float) / g) * g

    @cached_property
    def grid(self) -> np.ndarray:
        """(m, 2) the free grid points of the floor."""
        g = self.grid_size
        (x0, z0), (x1, z1) = self.room.extent
        xs = np.arange(np.ceil(x0 / g), np.floor(x1 / g) + 1) * g
        zs = np.arange(np.ceil(z0 / g), np.floor(z1 / g) + 1) * g
        points = np.stack(np.meshgrid(xs, zs, indexing="ij"), axis=-1).reshape(-1, 2)
        return points[self.clearance(points) >= self.radius - 1e-9]

    def start(self, xz) -> np.ndarray:
        """The free grid point nearest to ``xz`` (the data's start, snapped to the grid)."""
        if not len(self.grid):
            raise ValueError(f"room {self.room.room_id} has no free floor for an agent")
        snapped = self.snap(xz)
        if self.free(snapped):
            return snapped
        return self.grid[int(np.argmin(np.linalg.norm(self.grid - np.asarray(xz), axis=1)))]

    def reachable(self, start_xz) -> np.ndarray:
        """(m, 2) grid points reachable from the grid point ``start_xz``, in flood-fill order."""
        g = self.grid_size
        cells = {(round(p[0] / g), round(p[1] / g)) for p in self.grid}
        start = (round(start_xz[0] / g), round(start_xz[1] / g))
        if start not in cells:
            return np.zeros((0, 2))
        seen, order, queue = {start}, [start], deque([start])
        while queue:
            i, j = queue.popleft()
            for n in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)):
                if n in cells and n not in seen and self.segment_free((i * g, j * g), (n[0] * g, n[1] * g)):
                    seen.add(n)
                    order.append(n)
                    queue.append(n)
        return np.array(order, dtype=float) * g
