"""The episode loop every agent runs: a policy proposes the next steps, the loop takes them in the
simulator (walking the reachable grid, turning, looking, opening by pointing), perceives each frame,
fuses it into the run's memory in PostgreSQL and rebuilds the run's objects when the policy needs
them. Full scan (``FullScanPolicy``) and the planners (keqa.planner) are policies of it.

What a policy knows is what an agent has (DESIGN.md): its frames and their percepts, its pose,
the reachable positions, the results of its actions and its memory. The loop enforces it: a
policy's decision runs in a transaction as the role ``keqa_agent`` (migration 0015), which may read
memory, categories, priors and knowledge but no ground-truth table, and the events it is shown are
``AgentEvent`` s, whose ``metadata["objects"]`` and instance masks raise ``GroundTruthRead``. A
read of either during a decision stops the episode with that error.

Several agents (``agents=N``, 1 to 5) explore one room into one memory run: they start at N
reachable positions spread apart (the simulator's start, then each next the reachable position
farthest in grid moves from those taken: farthest-point sampling, ties to the lowest index), share
one policy and so what it has claimed (the views taken and chosen, the cells those should show), and
decide in turn: the agent that has taken the fewest actions (grid moves and frames: they act at the
same time) goes next, deciding when its steps are done, on the memory all have filled and with the
views the others chose and have not reached yet claimed. An agent with nothing left to do waits
until another decides again. The episode's path is the longest agent's. Each agent's frames are its
own steps (migration 0022); the others' bodies, drawn in its frames by the simulator, stand where
their poses say, so their pixels are not fused (fusion's ``exclude``). They pass each other on the
grid (a Teleport with forceAction, as the path is the measure).

Transactions: the loop owns them. Every frame is one (store.write_frame), every decision one
(read-only as keqa_agent, rolled back), every rebuild of objects one; callers hand the loop a
connection with no transaction open.

Steps (JSON in keqa.memory_plans, so a stopped run resumes them):

- ``Look(x, z, yaw, horizon)``: walk to (x, z) along the shortest path on the reachable grid, one
  grid move at a time, turn and tilt, take a frame and fuse it.
- ``Open(x, z, yaw, horizon, point, box)``: walk there, point at screen ``point`` (0..1, ai2thor's
  ``OpenObject(x=, y=)``) to open what it shows; ``box`` is where memory has it. The simulator says how
  far the agent pulled it (a drawer slides out with what it holds), and fusion puts what frames show in the
  pulled-out box back by that shift while it is open (fusion.frame_voxels(moved=...)).
- ``Close()``: close what is open, by pointing at it again from where it was opened (where what it holds
  is in the way, at points over its box in turn).
"""

from __future__ import annotations

import contextlib
import json
import math
import time
from dataclasses import asdict, dataclass, field
from functools import lru_cache

import numpy as np
import psycopg

from keqa.errors import BadInput, KeqaError
from keqa.memory import objects, store
from keqa.perception import make_perception
from keqa.perception.fusion import (DEFAULT_FREE_LATTICE, DEFAULT_FREE_STRIDE, DEFAULT_VOXEL, Pose, check_voxel,
                                   frame_voxels)

WIDTH = HEIGHT = 300
FOV = 90.0
GRID = 0.25              # ai2thor's grid: one move is this many metres
REACH = 1.5              # metres from the agent, as ai2thor's default interaction distance
SAME_OPENABLE = 0.25     # metres between the centres of two perceived openables taken for one
MOVED_MARGIN = 0.01      # metres round a pulled-out drawer's box that move with it (its own faces lie on the box)
AGENT_ROLE = "keqa_agent"
MAX_AGENTS = 5
BODY_MARGIN = 0.05       # metres round another agent's body whose surface points are not fused


class GroundTruthRead(KeqaError):
    """A policy read what no agent has (the simulator's object metadata or ids, ground-truth tables)."""


# ---- steps -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Look:
    x: float
    z: float
    yaw: float
    horizon: float


@dataclass(frozen=True)
class Open:
    x: float
    z: float
    yaw: float
    horizon: float
    point: tuple[float, float]                 # screen (x, y), 0..1 from the top left, of the box's centre
    box: tuple[float, ...]                     # where memory has it: low x, y, z, high x, y, z
    category: str = ""                         # what memory has it as: the agent points at a pixel it sees so


@dataclass(frozen=True)
class Close:
    pass


Step = Look | Open | Close


def step_json(step: Step) -> dict:
    return {type(step).__name__.lower(): asdict(step)}


def step_of(row: dict) -> Step:
    (kind, args), = row.items()
    if kind == "open":
        args = args | {"point": tuple(args["point"]), "box": tuple(args["box"])}
    return {"look": Look, "open": Open, "close": Close}[kind](**args)


@dataclass(frozen=True)
class Stop:
    """A policy's last word: why the episode ends."""

    reason: str


# ---- what an agent may know ------------------------------------------------------------------

@lru_cache(maxsize=1)
def openable_categories() -> frozenset[str]:
    """Categories that are openable receptacles (Fridge, Cabinet, Drawer ...): a fact about a type, from the
    data's per-type summary, not about any room."""
    from keqa.scenes import thor

    return frozenset(t for t, s in thor.type_summary().items()
                     if s["properties"].get("openable") and s["properties"].get("receptacle"))


def facing(agent: np.ndarray, camera_y: float, target: np.ndarray) -> tuple[float, float]:
    """(yaw, horizon) that look from ``agent`` (x, _, z; camera at height camera_y) at ``target``."""
    dx, dz = target[0] - agent[0], target[2] - agent[2]
    yaw = math.degrees(math.atan2(dx, dz)) % 360.0
    horizon = math.degrees(math.atan2(camera_y - target[1], math.hypot(dx, dz)))
    return round(yaw, 1), float(np.clip(round(horizon), -30.0, 60.0))


_ALLOWED_METADATA = ("agent", "agentId", "cameraPosition", "fov", "screenWidth", "screenHeight", "sceneName",
                     "lastAction", "lastActionSuccess", "errorMessage", "actionReturn")


class _Metadata(dict):
    def __missing__(self, key):
        raise GroundTruthRead(f"a policy read metadata[{key!r}]: the simulator's object metadata is ground truth")

    def get(self, key, default=None):
        if key not in self:
            self.__missing__(key)
        return super().get(key, default)


class AgentEvent:
    """An event as a policy may see it: frames, pose and action results; no object metadata or ids."""

    def __init__(self, event, percept=None):
        self._event = event
        self.metadata = _Metadata({k: event.metadata[k] for k in _ALLOWED_METADATA if k in event.metadata})
        self.percept = percept        # the perception mode's output for this frame (labels, scores, instances)

    frame = property(lambda self: self._event.frame)
    depth_frame = property(lambda self: self._event.depth_frame)
    camera_intrinsics = property(lambda self: self._event.camera_intrinsics)
    camera_to_world = property(lambda self: self._event.camera_to_world)

    def __getattr__(self, name):
        raise GroundTruthRead(f"a policy read event.{name}: only frames, pose and action results are an agent's")


class Grid:
    """The reachable positions as a graph of grid moves (4-neighbours, GRID apart)."""

    def __init__(self, positions: list[dict]):
        from scipy.sparse import coo_matrix

        self.y = float(positions[0]["y"]) if positions else 0.0
        self.xz = np.array([[p["x"], p["z"]] for p in positions], dtype=float).reshape(-1, 2)
        cells = np.round(self.xz / GRID).astype(np.int64)
        self.index = {tuple(c): n for n, c in enumerate(cells.tolist())}
        a, b = [], []
        for n, (i, k) in enumerate(cells.tolist()):
            for d in ((1, 0), (0, 1)):
                m = self.index.get((i + d[0], k + d[1]))
                if m is not None:
                    a += [n, m]
                    b += [m, n]
        self.graph = coo_matrix((np.ones(len(a)), (a, b)), shape=(len(cells),) * 2).tocsr()
        self._trees: dict[int, tuple] = {}

    def __len__(self):
        return len(self.xz)

    def node(self, x: float, z: float) -> int:
        n = self.index.get((round(x / GRID), round(z / GRID)))
        if n is None:
            raise KeqaError(f"({x:g}, {z:g}) is no reachable grid position")
        return n

    def nearest(self, x: float, z: float) -> int:
        return int(np.argmin(np.hypot(self.xz[:, 0] - x, self.xz[:, 1] - z)))

    def _tree(self, source: int):
        if source not in self._trees:
            from scipy.sparse.csgraph import shortest_path

            d, pred = shortest_path(self.graph, unweighted=True, indices=source, return_predecessors=True)
            self._trees[source] = (d, pred)
        return self._trees[source]

    def moves(self, source: int) -> np.ndarray:
        """Grid moves from ``source`` to every node (inf where unreachable)."""
        return self._tree(source)[0]

    def path(self, a: int, b: int) -> list[int]:
        """The nodes after ``a`` up to ``b`` along a shortest path."""
        if a == b:
            return []
        d, pred = self._tree(b)       # predecessors towards b: walk from a to b
        if not np.isfinite(d[a]):
            raise KeqaError("the grid has no path between those positions")
        out, n = [], a
        while n != b:
            n = int(pred[n])
            out.append(n)
        return out


@dataclass
class Context:
    """What a policy decides on."""

    conn: psycopg.Connection      # in a read-only transaction as keqa_agent while the policy decides
    run: store.Run
    grid: Grid
    here: int                     # the grid node the agent stands on
    pose: Pose
    last: AgentEvent | None
    decision: int                 # how many decisions the policy made before this one
    frames: int                   # frames fused so far
    max_steps: int | None
    rng: np.random.Generator
    opened: list[tuple[float, ...]] = field(default_factory=list)   # boxes opened so far
    camera_y: float = 0.675
    agent: int = 0                # which agent decides (several explore one run: keqa.agent.explore)
    others: list[int] = field(default_factory=list)     # the grid nodes the other agents stand on


class Policy:
    """A policy proposes steps; the loop takes them. ``wants_objects``: rebuild the run's objects from its
    voxels before each decision; ``wants_relations``: their relations too (without, a run stopped
    between decisions has objects and no relations; the episode's end builds both)."""

    name = "policy"
    wants_objects = False
    wants_relations = True

    def next(self, ctx: Context) -> list[Step] | Stop:
        raise NotImplementedError

    def settings(self) -> dict:
        return {}


# ---- opening what memory says is there ---------------------------------------------------------

def openable_in_memory(conn, run: store.Run) -> list[tuple[str, np.ndarray]]:
    """(category, box (2, 3)) of the run's perceived objects of openable categories, in id order."""
    rows = conn.execute(
        "SELECT object_id, category, ARRAY[cube_ll_coord(box, 1), cube_ll_coord(box, 2), cube_ll_coord(box, 3), "
        "cube_ur_coord(box, 1), cube_ur_coord(box, 2), cube_ur_coord(box, 3)] FROM keqa.perceived_objects "
        "WHERE room_id = %s AND run_id = %s AND category = ANY(%s) ORDER BY object_id",
        (run.room_id, run.run_id, sorted(openable_categories()))).fetchall()
    return [(c, np.array(b, dtype=float).reshape(2, 3)) for _, c, b in rows]


def opening_steps(grid: Grid, stand: int, box: np.ndarray, camera_height: float, near: float = 0.3,
                  category: str = "") -> list[Step]:
    """Open what memory has at ``box`` from ``stand``, look into it (facing it, and 60 degrees down) from
    there and from the reachable position nearest it (into a box on the floor one sees only from close by),
    close it."""
    from keqa.env import camera

    target = box.mean(axis=0)
    p = grid.xz[stand]
    agent = np.array([p[0], grid.y, p[1]])
    yaw, horizon = facing(agent, grid.y + camera_height, target)
    c2w = camera.camera_to_world(camera.camera_position(agent, camera_height), yaw, horizon)
    uv, depth = camera.project(target[None], camera.Intrinsics(WIDTH, HEIGHT, FOV), c2w)
    point = (float(np.clip(uv[0, 0] / WIDTH, 0, 1)), float(np.clip(uv[0, 1] / HEIGHT, 0, 1)))
    flat = tuple(round(float(v), 4) for v in box.ravel())
    steps: list[Step] = [Open(float(p[0]), float(p[1]), yaw, horizon, point, flat, category)]
    nearest = grid.nearest(target[0], target[2])
    stands = [stand] + ([nearest] if math.dist(p, grid.xz[nearest]) >= near else [])
    for s in stands:
        q = grid.xz[s]
        y, h = facing(np.array([q[0], grid.y, q[1]]), grid.y + camera_height, target)
        steps += [Look(float(q[0]), float(q[1]), y, hh) for hh in dict.fromkeys((h, 60.0))]
    return steps + [Close()]


def pulled_box(box: tuple[float, ...], shift) -> tuple[tuple[float, ...], tuple[float, float, float]] | None:
    """What a pull by ``shift`` moved: the box memory had, swept by the shift (a drawer's front seen closed,
    out to where it stands open), with a margin; None where nothing slid (a door turns)."""
    shift = np.asarray(shift, dtype=float)
    if np.abs(shift).max(initial=0) < 1e-3:
        return None
    b = np.asarray(box, dtype=float).reshape(2, 3)
    lo, hi = np.minimum(b[0], b[0] + shift) - MOVED_MARGIN, np.maximum(b[1], b[1] + shift) + MOVED_MARGIN
    return tuple(round(float(v), 4) for v in (*lo, *hi)), tuple(round(float(v), 4) for v in shift)


# ---- the loop ----------------------------------------------------------------------------------

@dataclass
class Episode:
    run: store.Run
    stop_reason: str
    frames: int
    moves: int
    path_m: float
    wall_s: float
    decisions: list[float]
    built: dict
    rebuilds: list[float] = field(default_factory=list)     # seconds each rebuild of objects took
    agent_moves: list[int] = field(default_factory=list)    # each agent's grid moves (moves: the longest)
    fold_waits: list[float] = field(default_factory=list)   # seconds each decision waited for folds

    @property
    def agent_paths_m(self) -> list[float]:
        return [m * GRID for m in (self.agent_moves or [self.moves])]

    def summary(self) -> dict:
        return {"run": self.run.run_id, "room": self.run.room_id, "stop_reason": self.stop_reason,
                "frames": self.frames, "moves": self.moves, "path_m": self.path_m, "wall_s": round(self.wall_s, 3),
                "decisions": len(self.decisions), "agents": len(self.agent_moves or [self.moves]),
                "agent_paths_m": self.agent_paths_m} | self.built


def point_at(event, percept, category: str, box, centre_point=(0.5, 0.5)) -> tuple[float, float] | None:
    """Where to point to act on what memory has at ``box`` as ``category``: of the frame's pixels the
    percept labels so and whose depth puts them in the box (5 cm round it), the one nearest
    ``centre_point`` (screen 0..1); None where the frame shows none."""
    from keqa.env import camera
    from keqa.perception import categories

    if not category or category not in categories():
        return None
    depth = np.asarray(event.depth_frame, dtype=np.float64)
    h, w = depth.shape
    mine = (percept.labels == categories().index(category)) & np.isfinite(depth) & (depth > 0)
    if not mine.any():
        return None
    c2w = Pose.of(event).camera_to_world(event)
    points = camera.back_project(depth, camera.Intrinsics(w, h, float(event.metadata.get("fov", FOV))), c2w, mask=mine)
    b = np.asarray(box, dtype=float).reshape(2, 3)
    inside = ((points >= b[0] - 0.05) & (points <= b[1] + 0.05)).all(axis=1)
    rows, cols = np.nonzero(mine)
    rows, cols = rows[inside], cols[inside]
    if not len(rows):
        return None
    u, v = (cols + 0.5) / w, (rows + 0.5) / h
    best = int(np.argmin((u - centre_point[0]) ** 2 + (v - centre_point[1]) ** 2))
    return float(u[best]), float(v[best])


class _Body:
    """The simulator as the loop drives it: where the agent stands, what is open. ``agent``: which of
    a controller's ``agents`` it is (several pass each other: their Teleports force it)."""

    def __init__(self, controller, grid: Grid, camera_height: float, sense=None, agent: int = 0, agents: int = 1):
        self.sim, self.grid, self.camera_height = controller, grid, camera_height
        self.sense = sense or make_perception("gt")
        self.agent = agent
        self._args = {} if agents == 1 else {"agentId": agent}
        self._moving = {} if agents == 1 else {"agentId": agent, "forceAction": True}
        start = self._own(controller.last_event).metadata["agent"]["position"]
        self.here = grid.nearest(start["x"], start["z"])
        self.moves = 0
        self.frames = 0
        self.event = None
        self.open: Open | None = None
        self.moved = None

    def _own(self, event):
        """This agent's event of a multi-agent controller's."""
        return event.events[self.agent] if hasattr(event, "events") else event

    def _teleport(self, node: int, yaw: float, horizon: float):
        x, z = self.grid.xz[node]
        event = self._own(self.sim.step(action="Teleport", position={"x": float(x), "y": self.grid.y, "z": float(z)},
                                        rotation={"x": 0, "y": yaw, "z": 0}, horizon=horizon, **self._moving))
        if not event.metadata.get("lastActionSuccess", True):
            raise KeqaError(f"the simulator refused to go to ({x:g}, {z:g}): {event.metadata.get('errorMessage')}")
        return event

    def go(self, x: float, z: float, yaw: float, horizon: float):
        """Walk to (x, z) a grid move at a time, then turn and tilt; the event there."""
        target = self.grid.node(x, z)
        yaw_now = float(self._own(self.sim.last_event).metadata["agent"]["rotation"]["y"])
        for n in self.grid.path(self.here, target):
            self._teleport(n, yaw_now, 0.0)
            self.here = n
            self.moves += 1
        self.event = self._teleport(target, yaw, horizon)
        return self.event

    def _pointing(self, step: Open, box) -> list[tuple[float, float]]:
        """Where to point from the step's pose: at a pixel perception sees it at, else its centre."""
        event = self.go(step.x, step.z, step.yaw, step.horizon)
        seen = point_at(event, self.sense.perceive(event), step.category, box, step.point)
        return ([seen] if seen else []) + [step.point]

    def open_(self, step: Open) -> bool:
        for point in self._pointing(step, step.box):
            event = self._own(self.sim.step(action="OpenObject", x=point[0], y=point[1], forceAction=True, **self._args))
            if event.metadata["lastActionSuccess"]:
                break
        else:
            return False
        self.open = step
        self.moved = pulled_box(step.box, (event.metadata.get("actionReturn") or {}).get("moved", (0, 0, 0)))
        return True

    def close(self) -> bool:
        if self.open is None:
            return True
        step, moved = self.open, self.moved
        self.open, self.moved = None, None
        box = step.box if moved is None else moved[0]
        for point in [*self._pointing(step, box), *self._points(step)]:
            if self._own(self.sim.step(action="CloseObject", x=point[0], y=point[1], forceAction=True,
                                       **self._args)).metadata["lastActionSuccess"]:
                return True
        return False

    def body(self) -> tuple[float, ...]:
        """Where its body is, as another agent knows it from its pose: the box the simulator draws
        (keqa.env.controller.agent_body), with a margin, down to below the floor."""
        from keqa.env.controller import agent_body

        x, z = self.grid.xz[self.here]
        box = agent_body((x, self.grid.y, z), self.grid.y - 2.0, self.camera_height)
        return tuple(float(v) for v in (box[0] - BODY_MARGIN).tolist() + (box[1] + BODY_MARGIN).tolist())

    def _points(self, step: Open):
        """Where to point to close it: where it was opened, then over its box (pulled out, where it slid)."""
        from keqa.env import camera

        yield step.point
        b = np.asarray(step.box, dtype=float).reshape(2, 3)
        c2w = camera.camera_to_world(camera.camera_position(np.array([step.x, self.grid.y, step.z]),
                                                            self.camera_height), step.yaw, step.horizon)
        grid = np.stack(np.meshgrid(*[np.linspace(0.15, 0.85, 3)] * 3, indexing="ij"), -1).reshape(-1, 3)
        uv, depth = camera.project(b[0] + grid * (b[1] - b[0]), camera.Intrinsics(WIDTH, HEIGHT, FOV), c2w)
        for (u, v), d in zip(uv, depth):
            if d > 0 and 0 <= u < WIDTH and 0 <= v < HEIGHT:
                yield (float(u / WIDTH), float(v / HEIGHT))


def _decide(conn, policy: Policy, ctx: Context) -> list[Step] | Stop:
    """The policy's decision, in a read-only transaction as keqa_agent, always rolled back."""
    conn.commit()
    try:
        with conn.transaction(force_rollback=True):
            conn.execute("SET TRANSACTION READ ONLY")
            conn.execute("SET LOCAL work_mem = '64MB'")     # memory's sums and sorts stay off the disk
            conn.execute(f"SET LOCAL ROLE {AGENT_ROLE}")
            try:
                return policy.next(ctx)
            except psycopg.errors.InsufficientPrivilege as err:
                raise GroundTruthRead(f"policy {policy.name} read what an agent has not: "
                                      f"{str(err).strip().splitlines()[0]}") from None
    except psycopg.errors.UndefinedObject as err:
        raise KeqaError(f"cannot decide as {AGENT_ROLE}: {str(err).strip().splitlines()[0]}",
                        hint="apply keqa's migrations (keqa db migrate)") from None


def _last_pose(conn, run: store.Run) -> tuple[float, float, float, float] | None:
    """(x, z, yaw, horizon) of the run's last frame."""
    row = conn.execute("SELECT x, z, yaw, horizon FROM keqa.memory_steps WHERE room_id = %s AND run_id = %s "
                       "ORDER BY step DESC LIMIT 1", (run.room_id, run.run_id)).fetchone()
    conn.commit()
    return None if row is None else tuple(float(v) for v in row)


def _planned(conn, run: store.Run) -> list[tuple[int, Step]]:
    return [(d, step_of(s)) for d, s in conn.execute(
        "SELECT decision, step FROM keqa.memory_plans WHERE room_id = %s AND run_id = %s ORDER BY seq",
        (run.room_id, run.run_id)).fetchall()]


def _record_plan(conn, run: store.Run, first_seq: int, decision: int, steps: list[Step], agent: int = 0) -> None:
    conn.commit()
    with conn.transaction(), conn.cursor() as cur:
        cur.executemany("INSERT INTO keqa.memory_plans (room_id, run_id, agent, seq, decision, step) "
                        "VALUES (%s, %s, %s, %s, %s, %s)",
                        [(run.room_id, run.run_id, agent, first_seq + n, decision, json.dumps(step_json(s)))
                         for n, s in enumerate(steps)])


def spread_starts(grid: Grid, first: int, n: int) -> list[int]:
    """``n`` start nodes: ``first``, then each next the node farthest in grid moves from those taken
    (farthest-point sampling on the reachable grid; ties to the lowest index)."""
    starts = [first]
    nearest = grid.moves(first).copy()
    for _ in range(1, n):
        far = np.where(np.isfinite(nearest), nearest, -1.0)
        if far.max() <= 0:
            raise BadInput(f"the room's reachable grid has no room for {n} agents")
        starts.append(int(np.argmax(far)))
        nearest = np.minimum(nearest, grid.moves(starts[-1]))
    return starts


def explore(conn, room: str | None, policy: Policy, perception: str = "gt", voxel: float = DEFAULT_VOXEL,
            max_steps: int | None = None, seed: int = 0, resume: int | None = None, perception_flags: dict | None = None,
            progress=None, before_commit=None, kind: str | None = None, extend: int | None = None,
            agents: int = 1) -> Episode:
    """Run ``policy`` in ``room`` into a new memory run (or continue run ``resume``) until it stops or
    the run holds ``max_steps`` frames; then the run's objects and relations are built.

    ``extend``: a finished run taken further for another question (several questions in turn): the
    agent starts where it stopped, with the memory it has; the episode counts only its own frames and
    moves, and ``max_steps`` is its own budget.

    ``agents``: how many agents explore the new run together (the module's docstring says how); the
    episode's moves and path are the longest agent's, ``agent_moves`` each one's, ``max_steps`` the
    frames of all."""
    from threadpoolctl import threadpool_limits

    from keqa.env import make_controller

    # BLAS threads only contend on back-projection's small products (40 ms with 2 threads on a busy
    # 2-core machine, under 1 ms with one).
    threadpool_limits(1, user_api="blas")
    started = time.perf_counter()
    conn.commit()
    run = None
    if resume is not None and extend is not None:
        raise BadInput("an episode either resumes a stopped run or extends a finished one, not both")
    if not isinstance(agents, int) or not 1 <= agents <= MAX_AGENTS:
        raise BadInput(f"--agents is 1 to {MAX_AGENTS}, not {agents!r}")
    if agents > 1 and (resume is not None or extend is not None):
        raise BadInput("several agents explore a new run: they neither resume nor extend one")
    taken_on = resume if resume is not None else extend
    if taken_on is not None:
        given = store.get_run(conn, taken_on)
        if int(given.settings.get("agents", 1)) > 1:
            raise BadInput(f"run {given.run_id} is a run of {given.settings['agents']} agents: it is neither resumed "
                           "nor explored further")
    if resume is not None:
        # claimed (its lock) until it is set done or interrupted, or this connection closes
        run = store.claim(conn, resume, room)
        settings = run.settings
        seed = int(settings.get("seed", seed))
    elif extend is not None:
        run = store.claim(conn, extend, room, finished=True)
        settings = run.settings
    else:
        if room is None:
            raise BadInput("an episode needs a room (--scene ROOM), or a run to resume")
        flags = dict(perception_flags or {})
        settings = {"kind": kind or policy.name, "policy": policy.name, "policy_settings": policy.settings(),
                    "seed": seed,
                    "perception": make_perception(perception, **flags).settings() | {"flags": flags},
                    "voxel": check_voxel(voxel), "free_stride": DEFAULT_FREE_STRIDE,
                    "free_lattice": DEFAULT_FREE_LATTICE, "width": WIDTH, "height": HEIGHT, "fov": FOV}
        if agents > 1:
            settings["agents"] = agents
    folder, controller = store.Folder(conn), None
    try:
        sense = make_perception(settings["perception"]["mode"], **settings["perception"].get("flags", {}))
        controller = make_controller(scene=room or run.room_id, width=settings["width"], height=settings["height"],
                                     fieldOfView=settings["fov"], **({"agentCount": agents} if agents > 1 else {}))
        reach = controller.step(action="GetReachablePositions")
        if not reach.metadata.get("lastActionSuccess", True) or not reach.metadata["actionReturn"]:
            raise KeqaError(f"the simulator found no reachable positions: {reach.metadata.get('errorMessage')}")
        grid = Grid(reach.metadata["actionReturn"])
        camera_height = float(reach.metadata["cameraPosition"]["y"]) - grid.y
        bodies = [_Body(controller, grid, camera_height, sense, k, agents) for k in range(agents)]
        body = bodies[0]
        if agents > 1:
            yaw = float(controller.last_event.events[0].metadata["agent"]["rotation"]["y"])
            for b, node in zip(bodies, spread_starts(grid, body.here, agents)):
                b.here, b.event = node, b._teleport(node, yaw, 0.0)
        if run is None:
            run = store.create_run(conn, room, settings, agents=agents)
        rng = np.random.default_rng(seed)
        plan = _planned(conn, run)
        conn.commit()
        first_step = run.steps if extend is not None else 0
        opened: list[tuple[float, ...]] = [s.box for _, s in plan if isinstance(s, Open)]
        decision = 1 + max((d for d, _ in plan), default=-1)
        # Resuming: skip the steps whose frames are fused, opening again what was open at that point.
        done_looks, queue = 0, []
        for n, (_, s) in enumerate(plan):
            if done_looks >= run.steps:
                queue = [s for _, s in plan[n:]]
                break
            if isinstance(s, Open):
                body.open, body.moved = s, None
            elif isinstance(s, Close):
                body.open = None
            else:
                done_looks += 1
        if extend is not None:
            # a finished run closed what it opened, and the agent stands where its last frame was taken
            body.open = None
            last = _last_pose(conn, run)
            if last is not None:
                body.here = grid.nearest(last[0], last[1])
                body.event = body._teleport(body.here, last[2], last[3])
        if body.open is not None:
            reopen, body.open = body.open, None
            body.open_(reopen)
        seqs = [len(plan)] + [0] * (agents - 1)
        queues: list[list[Step]] = [queue] + [[] for _ in range(1, agents)]
        body.frames = run.steps - first_step
        waiting: dict[int, int] = {}     # agents with nothing to do: the decision count when they stopped
        decisions: list[float] = []
        rebuilds: list[float] = []
        fold_waits: list[float] = []
        stop_reason, built_at = None, None
        builder = objects.Builder(run)
        stop_at = None if max_steps is None else first_step + max_steps
        try:
            while True:
                if stop_at is not None and run.steps >= stop_at:
                    stop_reason = "budget"
                    break
                ready = [k for k in range(agents) if k not in waiting or waiting[k] < decision]
                if not ready:
                    break
                k = min(ready, key=lambda k: (bodies[k].moves + bodies[k].frames, k))   # acting at the same time
                b = bodies[k]
                if not queues[k]:
                    t = time.perf_counter()
                    folder.wait()       # what the policy reads is the memory folds at fixed steps give
                    fold_waits.append(time.perf_counter() - t)
                    if policy.wants_objects and run.steps and built_at != run.steps:
                        t = time.perf_counter()
                        builder.build(conn, relations=policy.wants_relations)
                        conn.commit()
                        rebuilds.append(time.perf_counter() - t)
                        built_at = run.steps
                    ctx = Context(conn, run, grid, b.here, Pose.of(b.event or b._own(controller.last_event)),
                                  None if b.event is None else AgentEvent(b.event), decision, b.frames + first_step,
                                  max_steps, rng, opened, camera_height, k,
                                  [o.here for o in bodies if o is not b])
                    t = time.perf_counter()
                    out = _decide(conn, policy, ctx)
                    decisions.append(time.perf_counter() - t)
                    if isinstance(out, Stop):
                        stop_reason = out.reason
                        waiting[k] = decision
                        continue
                    if not out:
                        raise KeqaError(f"policy {policy.name} proposed no step and gave no reason to stop")
                    _record_plan(conn, run, seqs[k], decision, out, k)
                    seqs[k] += len(out)
                    decision += 1
                    waiting.pop(k, None)
                    queues[k] = list(out)
                    opened += [s.box for s in out if isinstance(s, Open)]
                s = queues[k].pop(0)
                if isinstance(s, Open):
                    b.close()
                    b.open_(s)
                    continue
                if isinstance(s, Close):
                    b.close()
                    continue
                event = b.go(s.x, s.z, s.yaw, s.horizon)
                fv = frame_voxels(event, sense.perceive(event), settings["voxel"], settings["free_stride"],
                                  settings.get("free_lattice", 1), moved=b.moved,
                                  exclude=[o.body() for o in bodies if o is not b])
                step = b.frames + (first_step if k == 0 else 0)
                store.write_frame(conn, run, step, Pose.of(event), fv, agent=k, before_commit=before_commit,
                                  folder=folder)
                b.frames += 1
                if progress is not None:
                    progress(run.steps, max_steps)
            folder.close()
        except BaseException:
            conn.rollback()
            with contextlib.suppress(KeqaError):
                folder.close()      # a batch left unfolded is folded when the run is claimed again
            store.set_status(conn, run, "interrupted")
            raise
        for b in bodies:
            b.close()
        moves = [b.moves for b in bodies]
        if stop_reason == "budget" and kind == "full_scan":
            # a full scan stopped by its budget is one to resume
            store.set_status(conn, run, "interrupted")
            return Episode(run, stop_reason, run.steps, max(moves), max(moves) * GRID,
                           time.perf_counter() - started, decisions, {}, agent_moves=moves)
        built = builder.build(conn)
        conn.commit()
        store.set_status(conn, run, "done")
        return Episode(run, stop_reason, run.steps - first_step, max(moves), max(moves) * GRID,
                       time.perf_counter() - started, decisions, built, rebuilds, moves, fold_waits)
    finally:
        if controller is not None:
            controller.stop()
        if run is not None:
            store.release(conn, run)     # where an error came before the run was set done or interrupted


# ---- the full scan -----------------------------------------------------------------------------

SPACING = 1.0
YAWS = (0.0, 90.0, 180.0, 270.0)
HORIZONS = (0.0, 30.0, 60.0)


def viewpoints(xz: np.ndarray, spacing: float = SPACING) -> list[int]:
    """Of each ``spacing`` cell, the index of the reachable position nearest its centre (ties by coordinates)."""
    best: dict[tuple[int, int], tuple] = {}
    for n, (x, z) in enumerate(xz.tolist()):
        cell = (math.floor(x / spacing), math.floor(z / spacing))
        cx, cz = (cell[0] + 0.5) * spacing, (cell[1] + 0.5) * spacing
        key = ((x - cx) ** 2 + (z - cz) ** 2, x, z)
        if cell not in best or key < best[cell][0]:
            best[cell] = (key, n)
    return [best[c][1] for c in sorted(best)]


class FullScanPolicy(Policy):
    """Visit the reachable position nearest the centre of each 1 m cell and look around (4 yaws × horizons
    0/30/60); then, from the memory that gave, open each perceived openable receptacle within reach of a
    viewpoint (from the nearest one), look into it and close it."""

    name = "full"
    wants_objects = True

    def __init__(self, spacing: float = SPACING):
        self.spacing = spacing

    def settings(self) -> dict:
        return {"spacing": self.spacing}

    def look_around(self, grid: Grid) -> list[Step]:
        return [Look(*map(float, grid.xz[n]), yaw, h) for n in viewpoints(grid.xz, self.spacing)
                for yaw in YAWS for h in HORIZONS]

    def next(self, ctx: Context) -> list[Step] | Stop:
        stands = viewpoints(ctx.grid.xz, self.spacing)
        if ctx.decision == 0:
            return self.look_around(ctx.grid)
        if ctx.decision == 1:
            todo = []
            points = ctx.grid.xz[stands]
            centres: list[np.ndarray] = []
            for n, (category, box) in enumerate(openable_in_memory(ctx.conn, ctx.run)):
                centre = box.mean(axis=0)
                if any(np.linalg.norm(centre - c) < SAME_OPENABLE for c in centres):
                    continue        # pieces of one thing memory holds twice: opened once
                centres.append(centre)
                distance = np.hypot(points[:, 0] - centre[0], points[:, 1] - centre[2])
                if distance.min() <= REACH:
                    todo.append((int(np.argmin(distance)), n, box, category))
            steps: list[Step] = []
            for v, _, box, category in sorted(todo, key=lambda t: t[:2]):     # viewpoint by viewpoint
                steps += opening_steps(ctx.grid, stands[v], box, ctx.camera_y, category=category)
            if steps:
                return steps
        return Stop("scanned")


def take(controller, steps: list[Step], sense=None):
    """Take ``steps`` in ``controller`` as the loop does (walking, opening by pointing): for each Look,
    (the event, what was pulled out then: fusion's ``moved``). For benchmarks and scoring."""
    reach = controller.step(action="GetReachablePositions")
    grid = Grid(reach.metadata["actionReturn"])
    body = _Body(controller, grid, float(reach.metadata["cameraPosition"]["y"]) - grid.y, sense)
    for s in steps:
        if isinstance(s, Open):
            body.close()
            body.open_(s)
        elif isinstance(s, Close):
            body.close()
        else:
            yield body.go(s.x, s.z, s.yaw, s.horizon), body.moved


def reachable_grid(controller) -> Grid:
    return Grid(controller.step(action="GetReachablePositions").metadata["actionReturn"])


def replay(conn, run: store.Run):
    """The events of a run's frames again, in order, taking its stored steps in the simulator (for
    scoring what the run could see; never for an agent's decisions)."""
    from keqa.env import make_controller

    st = run.settings
    plan = [s for _, s in _planned(conn, run)]
    conn.commit()
    looks = [n for n, s in enumerate(plan) if isinstance(s, Look)]
    plan = plan[:looks[run.steps - 1] + 1] if run.steps else []
    controller = make_controller(scene=run.room_id, width=st["width"], height=st["height"], fieldOfView=st["fov"])
    try:
        sense = make_perception(st["perception"]["mode"], **st["perception"].get("flags", {}))
        for event, _ in take(controller, plan, sense):
            yield event
    finally:
        controller.stop()


def walked(conn, run: store.Run) -> int:
    """Grid moves the run's agent walked: its stored steps' positions joined by shortest grid paths (for a run
    whose episode was not recorded: a finished ``keqa scan``). It leaves out the walks back to close what
    was opened (the loop closes from where it opened; whether an opening held is not stored)."""
    from keqa.env import make_controller

    plan = [s for _, s in _planned(conn, run)]
    conn.commit()
    st = run.settings
    controller = make_controller(scene=run.room_id, width=st["width"], height=st["height"], fieldOfView=st["fov"])
    try:
        reach = controller.step(action="GetReachablePositions")
        grid = Grid(reach.metadata["actionReturn"])
        start = reach.metadata["agent"]["position"]
        here, moves, frames = grid.nearest(start["x"], start["z"]), 0, 0
        for s in plan:
            if frames >= run.steps:
                break
            if isinstance(s, Close):
                continue
            there = grid.node(s.x, s.z)
            moves += int(grid.moves(here)[there])
            here = there
            frames += isinstance(s, Look)
        return moves
    finally:
        controller.stop()
