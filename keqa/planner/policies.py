"""The planners as policies of keqa.agent's loop: MCTS, greedy and frontier exploration.

At each decision (the loop has rebuilt the run's objects): the regions of the question's plan
triplets in memory now (keqa.planner.regions); then

0. at the first, a look around where the agent stands (4 yaws x horizons 0/30/60);
1. a perceived openable receptacle within reach whose inside is wanted (relevant and not observed)
   and not opened yet is opened from where the agent stands, looked into and closed;
2. else each candidate position's gain: the wanted cells its views would see, by casting against
   memory (keqa.planner.viewpoints); cells a view already taken should have shown are not wanted
   again (so the loop ends even where memory disagrees with the cast);
3. if no position gains ``MIN_GAIN`` cells, the wanted insides of the openables left are opened,
   nearest first (walking to the reachable position nearest each, within reach); when none is
   left the episode stops: "covered" (nothing relevant the agent could still see is left unobserved);
4. else the policy picks a position (MCTS: keqa.planner.mcts; greedy: best gain per metre;
   frontier: the nearest position that sees frontier cells, unobserved cells beside observed free
   ones, whatever the question) and the agent walks there and takes its views that gain a cell,
   best first.
"""

from __future__ import annotations

import time

import numpy as np

from keqa.agent import GRID, REACH, SAME_OPENABLE, Context, Look, Policy, Step, Stop, openable_in_memory, opening_steps
from keqa.perception import fusion
from keqa.planner import mcts, regions as regions_, viewpoints

MIN_GAIN = 3          # cells: a position seeing fewer wanted cells is not worth the walk
MIN_VIEW_GAIN = 1     # cells: a view at the chosen position is taken when it adds one
# A run taken further for another question: the cells its earlier views should have shown are not
# wanted again; of those related to a perceived anchor of this question, only the ones within this
# many metres of such a view (nearer is "look again from closer"). The rays' range, all of them:
# on training rooms no shorter reach bought accuracy beyond noise at a speed-up of 8 (tune_turns.py).
EARLIER_REACH = viewpoints.RANGE


def occupied_voxels(conn, room: str, run_id: int) -> np.ndarray:
    """(N, 3) voxel indices of the run's occupied voxels (read as one array of packed keys: a row each
    took longer to move than to compute)."""
    keys = conn.execute("SELECT coalesce(array_agg(keqa.voxel_key(i, j, k)), '{}') FROM keqa.memory_voxels_occupied "
                        "WHERE room_id = %s AND run_id = %s", (room, run_id), binary=True).fetchone()[0]
    return fusion.unpack(np.array(keys, dtype=np.int64)).astype(np.int64).reshape(-1, 3)


def frontier(observed: np.ndarray, occupied: np.ndarray) -> np.ndarray:
    """Unobserved cells face to face with an observed cell free of surfaces."""
    free = observed & (occupied == 0)
    near = np.zeros_like(free)
    for axis in range(3):
        for shift in (1, -1):
            near |= np.roll(free, shift, axis=axis) & ~_edge(free.shape, axis, shift)
    return near & ~observed


def _edge(shape, axis, shift) -> np.ndarray:
    e = np.zeros(shape, dtype=bool)
    index = [slice(None)] * 3
    index[axis] = 0 if shift == 1 else -1
    e[tuple(index)] = True
    return e


class PlannerPolicy(Policy):
    wants_objects = True
    wants_relations = False     # regions and openables are read from objects alone

    def __init__(self, triplets: list[dict]):
        self.triplets = regions_.triplets_json(triplets)
        self.taken: set[tuple[int, float, float]] = set()
        self.attempted: np.ndarray | None = None    # cells this episode's views should have shown
        self.earlier_far: np.ndarray | None = None  # cells an earlier question's views should have shown
        self.earlier: np.ndarray | None = None      # of those, within EARLIER_REACH metres of the view
        self.bounds: regions_.Bounds | None = None
        self.last_regions: regions_.Regions | None = None
        self.timings: dict[str, list[float]] = {"regions": [], "gains": [], "choose": []}   # seconds, per decision

    def settings(self) -> dict:
        return {"min_gain": MIN_GAIN, "cell": regions_.CELL, "spacing": viewpoints.SPACING, "rays": viewpoints.RAYS}

    # what the policy wants seen: relevant cells not observed
    def wanted(self, r: regions_.Regions) -> np.ndarray:
        return r.todo

    def choose(self, ctx: Context, nodes: np.ndarray, sets: list[np.ndarray], metres: np.ndarray) -> int | None:
        raise NotImplementedError

    def next(self, ctx: Context) -> list[Step] | Stop:
        grid = ctx.grid
        if self.bounds is None:
            self.bounds = regions_.Bounds.of(grid.xz, grid.y)
            self.attempted = np.zeros(self.bounds.shape, dtype=bool)
            self.earlier_far = np.zeros(self.bounds.shape, dtype=bool)
            self.earlier = np.zeros(self.bounds.shape, dtype=bool)
            self.candidates = viewpoints.candidates(grid.xz)
            self.caster = viewpoints.Caster(self.bounds, ctx.run.voxel)
            # a run taken further for another question: the views its frames were taken from are taken,
            # and the cells they should have shown are not wanted again (EARLIER_REACH says which)
            before = ctx.conn.execute("SELECT x, z, yaw, horizon FROM keqa.memory_steps WHERE room_id = %s "
                                      "AND run_id = %s", (ctx.run.room_id, ctx.run.run_id)).fetchall()
            for x, z, yaw, h in before:
                self.taken.add((grid.nearest(x, z), float(round(yaw) % 360), float(round(h))))
            if before:
                occupancy = self.caster.occupancy(occupied_voxels(ctx.conn, ctx.run.room_id, ctx.run.run_id))
                nodes, yaws, horizons = (np.array(v) for v in zip(*sorted(self.taken)))
                views = viewpoints.Views(nodes, yaws.astype(float), horizons.astype(float))
                everything = np.ones(self.bounds.shape, dtype=bool)

                def shown(reach: float | None) -> np.ndarray:
                    cells = viewpoints.gains(self.caster, occupancy, views, grid.xz, grid.y, ctx.camera_y,
                                             everything, reach=reach)
                    mask = np.zeros(self.bounds.shape, dtype=bool)
                    mask.ravel()[np.unique(np.concatenate(cells))] = True
                    return mask

                self.earlier_far = shown(None)
                # at the rays' range the near cast is the whole one: cast once
                self.earlier = self.earlier_far if EARLIER_REACH >= viewpoints.RANGE else shown(EARLIER_REACH)
        if ctx.frames == 0:       # first, a look around where it stands
            x, z = map(float, grid.xz[ctx.here])
            for yaw in viewpoints.YAWS:
                for h in viewpoints.HORIZONS:
                    self.taken.add((ctx.here, yaw, h))
            return [Look(x, z, yaw, h) for yaw in viewpoints.YAWS for h in viewpoints.HORIZONS]
        voxel = ctx.run.voxel
        t = time.perf_counter()
        r = regions_.compute(ctx.conn, ctx.run.room_id, ctx.run.run_id, voxel, self.triplets, self.bounds)
        self.timings["regions"].append(time.perf_counter() - t)
        self.last_regions = r
        earlier = np.where(r.anchored, self.earlier, self.earlier_far)
        wanted = self.wanted(r) & ~self.attempted & ~earlier

        opening = self._opening(ctx, wanted, within_reach=True)     # what is at hand first
        if opening:
            return opening

        t = time.perf_counter()
        occupancy = self.caster.occupancy(occupied_voxels(ctx.conn, ctx.run.room_id, ctx.run.run_id))
        views = viewpoints.views_of(self.candidates)
        fresh = np.array([(int(n), float(y), float(h)) not in self.taken
                          for n, y, h in zip(views.node, views.yaw, views.horizon)], dtype=bool)
        views = viewpoints.Views(views.node[fresh], views.yaw[fresh], views.horizon[fresh])
        view_sets = viewpoints.gains(self.caster, occupancy, views, grid.xz, grid.y, ctx.camera_y, wanted)
        nodes = np.unique(views.node)
        sets = [np.unique(np.concatenate([view_sets[v] for v in np.flatnonzero(views.node == n)] or [np.zeros(0, int)]))
                for n in nodes]
        sizes = np.array([len(s) for s in sets])
        metres = grid.moves(ctx.here)[nodes] * GRID
        self.timings["gains"].append(time.perf_counter() - t)
        t = time.perf_counter()
        pick = None if not len(sizes) or sizes.max() < MIN_GAIN else self.choose(ctx, nodes, sets, metres)
        self.timings["choose"].append(time.perf_counter() - t)
        if pick is None:
            # nothing left to see from anywhere: what is wanted inside closed receptacles, nearest first
            return self._opening(ctx, wanted) or Stop("covered")
        node = int(nodes[pick])
        # the views there that add a wanted cell, best first
        mine = np.flatnonzero(views.node == node)
        seen = np.zeros(0, dtype=np.int64)
        steps: list[Step] = []
        left = list(mine)
        while left:
            add = [len(np.setdiff1d(view_sets[v], seen, assume_unique=True)) for v in left]
            best = int(np.argmax(add))
            if add[best] < MIN_VIEW_GAIN:
                break
            v = left.pop(best)
            seen = np.union1d(seen, view_sets[v])
            steps.append(Look(float(grid.xz[node, 0]), float(grid.xz[node, 1]), float(views.yaw[v]),
                              float(views.horizon[v])))
            self.taken.add((node, float(views.yaw[v]), float(views.horizon[v])))
        self.attempted.ravel()[seen] = True
        return steps

    def _opening(self, ctx: Context, wanted: np.ndarray, within_reach: bool = False) -> list[Step]:
        """Steps to open the nearest perceived openable whose inside is wanted, if any (``within_reach``:
        only one the agent can open from where it stands)."""
        grid, best = ctx.grid, None
        moves = grid.moves(ctx.here)
        for category, box in openable_in_memory(ctx.conn, ctx.run):
            centre = box.mean(axis=0)
            if any(np.linalg.norm(centre - np.asarray(o).reshape(2, 3).mean(axis=0)) < SAME_OPENABLE
                   for o in ctx.opened):
                continue
            lo = np.clip(self.bounds.cell_of(box[0][None])[0], 0, np.array(self.bounds.shape) - 1)
            hi = np.clip(self.bounds.cell_of(box[1][None])[0], 0, np.array(self.bounds.shape) - 1)
            if not wanted[lo[0]:hi[0] + 1, lo[1]:hi[1] + 1, lo[2]:hi[2] + 1].any():
                continue
            near = np.flatnonzero(np.hypot(grid.xz[:, 0] - centre[0], grid.xz[:, 1] - centre[2]) <= REACH)
            if not len(near):
                continue
            stand = int(near[np.argmin(moves[near])])
            if within_reach and stand != ctx.here and ctx.here not in near:
                continue
            if within_reach:
                stand = ctx.here
            if best is None or moves[stand] < best[0]:
                best = (moves[stand], stand, box, category)
        if best is None:
            return []
        return opening_steps(grid, best[1], best[2], ctx.camera_y, category=best[3])


class MCTSPolicy(PlannerPolicy):
    name = "mcts"

    def settings(self) -> dict:
        return super().settings() | {"iterations": mcts.ITERATIONS, "width": mcts.WIDTH, "explore": mcts.EXPLORE}

    def choose(self, ctx, nodes, sets, metres):
        universe = np.unique(np.concatenate(sets))
        bits = mcts.packed(sets, universe)
        between = np.stack([ctx.grid.moves(int(n))[nodes] for n in nodes]) * GRID
        return mcts.Search(bits, metres, between, MIN_GAIN, ctx.rng).run()


class GreedyPolicy(PlannerPolicy):
    name = "greedy"

    def choose(self, ctx, nodes, sets, metres):
        gain = np.array([len(s) for s in sets], dtype=float)
        ok = gain >= MIN_GAIN
        score = np.where(ok, gain / (metres + GRID), -1)
        return int(np.argmax(score)) if ok.any() else None


class FrontierPolicy(PlannerPolicy):
    """Exploration without the question: the nearest frontier of unknown space."""

    name = "frontier"

    def wanted(self, r):
        return frontier(r.observed, r.occupied)

    def choose(self, ctx, nodes, sets, metres):
        gain = np.array([len(s) for s in sets])
        ok = np.flatnonzero(gain >= MIN_GAIN)
        if not len(ok):
            return None
        return int(ok[np.lexsort((-gain[ok], metres[ok]))[0]])


POLICIES = {"mcts": MCTSPolicy, "greedy": GreedyPolicy, "frontier": FrontierPolicy}
