"""Regions: where the question's relevant objects can be, in the run's memory.

The question's plan program (model-written, run by the safe executor) returns (object, relation,
object) triplets from the scene priors and the knowledge graph. The extension's
``keqa.plan_region_cells`` (sql/regions.sql) turns them into planning cells (``CELL`` metres a side)
related to the run's perceived anchors by the voxel predicates: "pillows on a bed" is the layer on
each perceived bed, a knife "near a salt shaker" the space near each perceived shaker. A triplet
whose anchor memory has not perceived yet (``keqa.plan_unanchored``) leaves all unseen space
relevant until it is. What memory has of each cell comes from ``keqa.memory_cells``.

A cell is *observed* when at least ``OBSERVED`` of its voxels were seen (free space is fused on a
lattice of every second voxel, so a cell seen through and through holds about 1/8 of its voxels as
seen ones; a surface seen in it about a fifth of a face's); the room's unseen space is the cells of
its bounds not observed. The bounds: the reachable positions' extent and ``MARGIN`` metres round it,
from the floor up to ``CEILING``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from keqa.errors import KeqaError

CELL = 0.25          # metres: the relations' threshold, so a cell is the smallest region that matters
OBSERVED = 6         # seen voxels (of 125 at 5 cm) that make a cell observed
MARGIN = 0.75        # metres round the reachable positions that furniture and walls stand in
CEILING = 2.5        # metres: the height up to which objects of questions stand (shelves, paintings)
FLOOR = -0.05


@dataclass
class Bounds:
    lo: np.ndarray        # (3,) metres
    shape: tuple[int, int, int]

    @classmethod
    def of(cls, xz: np.ndarray, floor_y: float) -> "Bounds":
        lo = np.array([xz[:, 0].min() - MARGIN, floor_y + FLOOR, xz[:, 1].min() - MARGIN])
        hi = np.array([xz[:, 0].max() + MARGIN, floor_y + CEILING, xz[:, 1].max() + MARGIN])
        lo = np.floor(lo / CELL) * CELL      # on the cells memory_cells counts in (from the origin)
        return cls(lo, tuple(int(v) for v in np.ceil((hi - lo) / CELL - 1e-9)))

    @property
    def hi(self) -> np.ndarray:
        return self.lo + np.array(self.shape) * CELL

    def cell_of(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) int cell indices of points (may lie outside the bounds)."""
        return np.floor((points - self.lo) / CELL).astype(np.int64)


@dataclass
class Regions:
    relevant: np.ndarray      # (X, Y, Z) bool: cells where a relevant object can be
    observed: np.ndarray      # (X, Y, Z) bool
    occupied: np.ndarray      # (X, Y, Z) int: occupied voxels per cell
    unanchored: list[str]     # anchor categories not perceived yet (all unseen space relevant then)
    anchored: np.ndarray      # (X, Y, Z) bool: cells related to a perceived anchor (a subset of relevant)

    @property
    def todo(self) -> np.ndarray:
        """Relevant cells not observed yet."""
        return self.relevant & ~self.observed


def triplets_json(rows: list[dict]) -> str:
    return json.dumps([{"object1_category": r["object1_category"], "relation": r["relation"],
                        "object2_category": r["object2_category"]} for r in rows])


def compute(conn, room: str, run_id: int, voxel: float, triplets: str, bounds: Bounds) -> Regions:
    """The regions of the run's memory now (three SQL calls, read-only)."""
    shape = bounds.shape
    relevant = np.zeros(shape, dtype=bool)
    observed = np.zeros(shape, dtype=bool)
    occupied = np.zeros(shape, dtype=np.int32)
    lo, hi = bounds.lo.tolist(), bounds.hi.tolist()
    try:
        rows = conn.execute("SELECT i, j, k FROM keqa.plan_region_cells(%s, %s, %s::jsonb, %s, %s, %s)",
                            (room, run_id, triplets, lo, hi, CELL)).fetchall()
        unanchored = conn.execute("SELECT keqa.plan_unanchored(%s, %s, %s::jsonb)",
                                  (room, run_id, triplets)).fetchone()[0]
        offset = np.round(bounds.lo / CELL).astype(np.int64)     # memory_cells' cells are from the origin
        cells = conn.execute("SELECT i, j, k, seen, occupied FROM keqa.memory_cells(%s, %s, %s, %s)",
                             (room, run_id, voxel, CELL)).fetchall()
    except Exception as err:        # noqa: BLE001 - a missing function means an old extension
        if "does not exist" in str(err):
            raise KeqaError("the planner needs the keqa extension 1.4 (plan_region_cells)",
                            hint="keqa db migrate") from None
        raise
    if rows:
        r = np.array(rows, dtype=np.int64)
        relevant[r[:, 0], r[:, 1], r[:, 2]] = True
    anchored = relevant.copy()
    if cells:
        c = np.array(cells, dtype=np.int64)
        ijk = c[:, :3] - offset
        inside = ((ijk >= 0) & (ijk < np.array(shape))).all(axis=1)
        ijk, c = ijk[inside], c[inside]
        np.logical_or.at(observed, tuple(ijk.T), c[:, 3] >= OBSERVED)
        np.add.at(occupied, tuple(ijk.T), c[:, 4])
    if unanchored:
        relevant |= ~observed
    return Regions(relevant, observed, occupied, list(unanchored), anchored)
