"""keqa's simulator behind the part of ai2thor 5's ``Controller`` API that keqa uses.

    c = Controller(scene="FloorPlan28_v3", width=300, height=300, fieldOfView=90, agentCount=2)
    e = c.step(action="MoveAhead", agentId=0)
    e.metadata["lastActionSuccess"], e.frame, e.depth_frame, e.instance_masks

As in ai2thor: an action that cannot be done (a move into furniture, looking past the horizon's
limits, opening what is not openable or not visible) returns an event with lastActionSuccess
False and an errorMessage. A call that cannot mean anything (an unknown action, room or
argument, a Teleport to a pose outside the room or inside furniture, an objectId the room does not
have) raises BadInput, so a wrong program fails loudly.

What ``visible`` means: the object has a pixel in the agent's current frame whose point lies
within ``visibilityDistance`` (1.5 m, ai2thor's default) of the camera: in view, not occluded,
near. Agents are drawn in each other's frames, each as a box of its body (``agent_body``: the
capsule's width, from the floor to just over its camera), with no object: depth, and no instance
or category (-1, none) in the segmentation. They collide with each other, unless a Teleport says
forceAction (the exploring loop's agents pass each other so).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from keqa.env import camera
from keqa.env.navigation import AGENT_RADIUS, Navigation
from keqa.env.render import Frame, RoomRenderer, category_colour, instance_colours, object_shifts
from keqa.env.room import Room, has_inside, load_room
from keqa.errors import BadInput

HORIZON_LIMITS = (-30.0, 60.0)   # ai2thor's standing agent: 30° up to 60° down
LOOK_STEP = 30.0
VISIBILITY_DISTANCE = 1.5
FRAME_CACHE = 32                 # rendered views kept per controller (about 1 MB each at 300x300):
                                 # on the grid an agent sees the same view again after four turns
MOVES = {"MoveAhead": (0, 1), "MoveBack": (0, -1), "MoveRight": (1, 0), "MoveLeft": (-1, 0)}
ACTIONS = (*MOVES, "RotateLeft", "RotateRight", "LookUp", "LookDown", "Teleport", "TeleportFull",
           "GetReachablePositions", "OpenObject", "CloseObject", "Done", "Pass")
# ai2thor Controller arguments that mean nothing here (its Unity build, its other agent modes).
IGNORED_INIT = {"agentMode", "snapToGrid", "quality", "platform", "headless", "server_class", "local_executable_path",
                "makeAgentsVisible", "renderNormalsImage", "continuousMode", "x_display", "commit_id",
                "branch", "start_unity", "host", "port", "gpu_device", "visibilityScheme"}


AGENT_TOP = 0.1          # metres: an agent's body reaches this far over its camera
AGENT_SHADE = (96, 96, 112)     # RGB of an agent's body in another's frame


def agent_body(position, floor_y: float, camera_height: float) -> np.ndarray:
    """(2, 3): the box an agent standing at ``position`` fills, as the others' frames show it."""
    p = np.asarray(position, dtype=float)
    return np.array([[p[0] - AGENT_RADIUS, floor_y, p[2] - AGENT_RADIUS],
                     [p[0] + AGENT_RADIUS, p[1] + camera_height + AGENT_TOP, p[2] + AGENT_RADIUS]])


def _ray_boxes(origin: np.ndarray, rays: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(n,) the least t > 0 at which ``origin`` + t * ray enters one of ``boxes`` (k, 2, 3); inf where
    none (a box the origin is inside is not seen). The slab test an axis at a time on contiguous
    columns: fmax / fmin skip the NaN of a ray parallel to a slab through its face, as nanmax would."""
    best = np.full(len(rays), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = np.ascontiguousarray((1.0 / rays).T)
        for lo, hi in boxes:
            if ((origin > lo) & (origin < hi)).all():
                continue
            near = far = None
            for axis in range(3):
                a = (lo[axis] - origin[axis]) * inverse[axis]
                b = (hi[axis] - origin[axis]) * inverse[axis]
                enter, leave = np.minimum(a, b), np.maximum(a, b)
                near = enter if near is None else np.fmax(near, enter)
                far = leave if far is None else np.fmin(far, leave)
            hit = (far >= near) & (near > 0)
            best = np.where(hit & (near < best), near, best)
    return best


def _xyz(v) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


@dataclass
class Agent:
    position: np.ndarray    # (x, y, z) as ai2thor reports the agent's position
    yaw: float
    horizon: float

    def camera_to_world(self, camera_height: float) -> np.ndarray:
        return camera.camera_to_world(camera.camera_position(self.position, camera_height), self.yaw, self.horizon)


class Event:
    """One agent's observation after an action, with ai2thor's field names.

    Images are made on first use from one raycast: frame (H, W, 3) uint8 RGB; depth_frame (H, W)
    float32 metres; instance_segmentation_frame and semantic_segmentation_frame (H, W, 3) uint8;
    instance_masks {objectId: (H, W) bool} of the objects in view; class_masks {category: mask}.
    Beyond ai2thor: instance_ids ((H, W) int32 index into object_ids, -1 for none), category_ids
    (index into categories), camera_intrinsics (camera.Intrinsics) and camera_to_world (4x4).
    """

    def __init__(self, sim: "Controller", agent_id: int, view: Frame, metadata: dict,
                 intrinsics: camera.Intrinsics, cam_to_world: np.ndarray):
        self._sim, self._view = sim, view
        self.agent_id = agent_id
        self.metadata = metadata
        self.camera_intrinsics = intrinsics
        self.camera_to_world = cam_to_world
        self.object_ids: tuple[str, ...] = sim._object_ids
        self.categories: tuple[str, ...] = sim._categories
        self.object_id_to_color = sim._id_to_colour if sim._instances else {}
        self.color_to_object_id = sim._colour_to_id if sim._instances else {}

    @property
    def frame(self) -> np.ndarray:
        return self._view.rgb

    @property
    def depth_frame(self) -> np.ndarray | None:
        return self._view.depth if self._sim._depth else None

    @property
    def instance_ids(self) -> np.ndarray:
        return self._view.object_index

    @cached_property
    def category_ids(self) -> np.ndarray:
        return np.take(self._sim._object_category, self._view.object_index)   # index -1: the last row, none

    @cached_property
    def instance_segmentation_frame(self) -> np.ndarray | None:
        return np.take(self._sim._instance_palette, self._view.object_index, axis=0) if self._sim._instances else None

    @cached_property
    def semantic_segmentation_frame(self) -> np.ndarray | None:
        return np.take(self._sim._semantic_palette, self.category_ids, axis=0) if self._sim._semantic else None

    @cached_property
    def instance_masks(self) -> dict[str, np.ndarray]:
        if not self._sim._instances:
            return {}
        index = self._view.object_index
        present = np.flatnonzero(np.bincount(index[index >= 0], minlength=len(self.object_ids)))
        return {self.object_ids[i]: index == i for i in present}

    @cached_property
    def class_masks(self) -> dict[str, np.ndarray]:
        if not self._sim._instances:
            return {}
        ids = self.category_ids
        present = np.flatnonzero(np.bincount(ids.ravel(), minlength=len(self.categories) + 1)[:-1])
        return {self.categories[c]: ids == c for c in present}

    def pixel_categories(self) -> np.ndarray:
        """(H, W) array of category names ('' where nothing was hit)."""
        return np.array([*self.categories, ""], dtype=object)[self.category_ids]


class MultiAgentEvent:
    """ai2thor's event of a multi-agent controller: ``events[i]`` is agent i's latest; other
    attributes are those of the agent that acted."""

    def __init__(self, active_agent_id: int, events: list[Event]):
        self.active_agent_id = active_agent_id
        self.events = events

    def __getattr__(self, name):
        if name in ("events", "active_agent_id"):   # not set yet (copying, unpickling)
            raise AttributeError(name)
        return getattr(self.events[self.active_agent_id], name)


class Controller:
    """ai2thor's ``Controller``, for the rooms in keqa's database (``keqa scenes load``).

    Arguments as ai2thor's (scene, width, height, fieldOfView, gridSize, agentCount,
    rotateStepDegrees, visibilityDistance, renderDepthImage, renderInstanceSegmentation,
    renderSemanticSegmentation; its Unity-only ones are accepted and ignored), and keqa's own:
    lightingSeed (the room's lighting varies with it), cameraHeight (above the agent's position),
    database_url (default: keqa's database), frame_cache (views kept; 0 renders every step) and
    exact_rays (a ray through every pixel, rather than RoomRenderer.render's adaptive sampling).
    Agents start at the room's agent_position (keqa.scene_rooms) snapped to the grid, yaw to a
    quarter turn; a second agent at the nearest reachable point clear of the first.
    """

    def __init__(self, scene: str | None = None, width: int = 300, height: int = 300, fieldOfView: float = 90.0,
                 gridSize: float = 0.25, agentCount: int = 1, rotateStepDegrees: float = 90.0,
                 visibilityDistance: float = VISIBILITY_DISTANCE, renderDepthImage: bool = True,
                 renderInstanceSegmentation: bool = True, renderSemanticSegmentation: bool = True,
                 lightingSeed: int = 0, cameraHeight: float = camera.CAMERA_HEIGHT,
                 database_url: str | None = None, frame_cache: int = FRAME_CACHE, exact_rays: bool = False,
                 **kwargs):
        unknown = sorted(set(kwargs) - IGNORED_INIT)
        if unknown:
            raise BadInput(f"Controller() got unknown arguments: {', '.join(unknown)}")
        if agentCount < 1:
            raise BadInput(f"agentCount must be at least 1, got {agentCount}")
        if gridSize <= 0:
            raise BadInput(f"gridSize must be positive, got {gridSize}")
        try:
            self.intrinsics = camera.Intrinsics(int(width), int(height), float(fieldOfView))
        except ValueError as err:
            raise BadInput(str(err)) from None
        self.grid_size, self.agent_count, self.rotate_step = float(gridSize), int(agentCount), float(rotateStepDegrees)
        self.visibility_distance, self.camera_height = float(visibilityDistance), float(cameraHeight)
        self.lighting_seed, self.database_url, self.frame_cache = lightingSeed, database_url, frame_cache
        self.exact_rays = exact_rays
        self._depth, self._instances = renderDepthImage, renderInstanceSegmentation
        self._semantic = renderSemanticSegmentation
        self.last_event: Event | MultiAgentEvent | None = None
        self.scene: str | None = None
        self.reset(scene or "FloorPlan28_v3")

    # ---- lifecycle --------------------------------------------------------------------------
    def reset(self, scene: str | None = None, **kwargs) -> Event | MultiAgentEvent:
        """Load a room (or restart this one): objects as the data has them, agents at the start."""
        unknown = sorted(set(kwargs) - IGNORED_INIT)
        if unknown:
            raise BadInput(f"reset() does not take {', '.join(unknown)}: make a new Controller for other settings")
        scene = scene or self.scene
        if scene != self.scene:
            self.room: Room = load_room(scene, self.database_url)
            self.renderer = RoomRenderer(self.room, self.lighting_seed)
            self.nav = Navigation(self.room, self.grid_size)
            self._static_tables()
            self.scene = scene
        self.open_ids = frozenset(o.object_id for o in self.room.objects if o.openable and o.default_open)
        self._frames: OrderedDict = OrderedDict()
        self._reachable = None
        self.agents = self._start_agents()
        self._events = [self._observe(i, "Initialize", True, "") for i in range(self.agent_count)]
        self.last_event = self._wrap(0)
        return self.last_event

    def stop(self) -> None:
        """Let go of the room (ai2thor's stop() ends its Unity process)."""
        self._frames.clear()
        self.last_event = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    # ---- actions ----------------------------------------------------------------------------
    def step(self, action: str | dict | None = None, **kwargs) -> Event | MultiAgentEvent:
        if isinstance(action, dict):
            kwargs = {**action, **kwargs}
            action = kwargs.pop("action", None)
        agent_id = int(kwargs.pop("agentId", 0))
        if not 0 <= agent_id < self.agent_count:
            raise BadInput(f"agentId {agent_id} is not an agent of this controller (agentCount={self.agent_count})")
        if action not in ACTIONS:
            raise BadInput(f"unknown action {action!r}", hint="actions: " + ", ".join(ACTIONS))
        handler = getattr(self, "_" + action)
        ok, message, value = (handler(self.agents[agent_id], agent_id, **kwargs) + (None,))[:3]
        reobserve = range(self.agent_count) if action in ("OpenObject", "CloseObject") and ok else [agent_id]
        for i in reobserve:
            self._events[i] = self._observe(i, action, ok if i == agent_id else True, message if i == agent_id else "",
                                            value if i == agent_id else None)
        self.last_event = self._wrap(agent_id)
        return self.last_event

    def _move(self, agent: Agent, agent_id: int, action: str, magnitude: float | None):
        side, ahead = MOVES[action]
        step = self.grid_size if magnitude is None else float(magnitude)
        t = np.radians(agent.yaw)
        forward, right = np.array([np.sin(t), np.cos(t)]), np.array([np.cos(t), -np.sin(t)])
        here = agent.position[[0, 2]]
        there = np.round(here + step * (ahead * forward + side * right), 6)  # no drift off the grid
        if not self.nav.segment_free(here, there):
            return False, f"{action} blocked: {self.nav.blocker(there)} is in the way"
        other = self._agent_in_the_way(there, agent_id)
        if other is not None:
            return False, f"{action} blocked: agent {other} is in the way"
        agent.position = np.array([there[0], agent.position[1], there[1]])
        return True, ""

    def _MoveAhead(self, agent, agent_id, moveMagnitude=None, **kw):
        self._no_args("MoveAhead", kw)
        return self._move(agent, agent_id, "MoveAhead", moveMagnitude)

    def _MoveBack(self, agent, agent_id, moveMagnitude=None, **kw):
        self._no_args("MoveBack", kw)
        return self._move(agent, agent_id, "MoveBack", moveMagnitude)

    def _MoveLeft(self, agent, agent_id, moveMagnitude=None, **kw):
        self._no_args("MoveLeft", kw)
        return self._move(agent, agent_id, "MoveLeft", moveMagnitude)

    def _MoveRight(self, agent, agent_id, moveMagnitude=None, **kw):
        self._no_args("MoveRight", kw)
        return self._move(agent, agent_id, "MoveRight", moveMagnitude)

    def _RotateRight(self, agent, agent_id, degrees=None, **kw):
        self._no_args("RotateRight", kw)
        agent.yaw = (agent.yaw + (self.rotate_step if degrees is None else float(degrees))) % 360.0
        return True, ""

    def _RotateLeft(self, agent, agent_id, degrees=None, **kw):
        self._no_args("RotateLeft", kw)
        agent.yaw = (agent.yaw - (self.rotate_step if degrees is None else float(degrees))) % 360.0
        return True, ""

    def _look(self, agent, action: str, delta: float):
        horizon = agent.horizon + delta
        low, high = HORIZON_LIMITS
        if not low - 1e-6 <= horizon <= high + 1e-6:
            return False, f"{action} failed: the horizon would be {horizon:g}°, outside {low:g}..{high:g}°"
        agent.horizon = horizon
        return True, ""

    def _LookUp(self, agent, agent_id, degrees=LOOK_STEP, **kw):
        self._no_args("LookUp", kw)
        return self._look(agent, "LookUp", -float(degrees))

    def _LookDown(self, agent, agent_id, degrees=LOOK_STEP, **kw):
        self._no_args("LookDown", kw)
        return self._look(agent, "LookDown", float(degrees))

    def _Teleport(self, agent, agent_id, position=None, rotation=None, horizon=None, x=None, y=None, z=None,
                  standing=True, forceAction=False, **kw):
        self._no_args("Teleport", kw)
        if not standing:
            raise BadInput("crouching (standing=False) is not simulated")
        p = dict(position or {})
        for key, value in (("x", x), ("y", y), ("z", z)):
            if value is not None:
                p[key] = value
        new = agent.position.copy()
        for k, key in enumerate("xyz"):
            if key in p:
                new[k] = float(p[key])
        yaw = agent.yaw if rotation is None else float(rotation["y"] if isinstance(rotation, dict) else rotation)
        horizon = agent.horizon if horizon is None else float(horizon)
        self._check_pose(new, horizon, agent_id, others=not forceAction)
        agent.position, agent.yaw, agent.horizon = new, yaw % 360.0, horizon
        return True, ""

    def _TeleportFull(self, agent, agent_id, x=None, y=None, z=None, rotation=None, horizon=None, **kw):
        missing = [k for k, v in (("x", x), ("y", y), ("z", z), ("rotation", rotation), ("horizon", horizon))
                   if v is None]
        if missing:
            raise BadInput(f"TeleportFull needs {', '.join(missing)}")
        return self._Teleport(agent, agent_id, x=x, y=y, z=z, rotation=rotation, horizon=horizon, **kw)

    def _GetReachablePositions(self, agent, agent_id, **kw):
        self._no_args("GetReachablePositions", kw)
        y = float(agent.position[1])
        return True, "", [{"x": float(p[0]), "y": y, "z": float(p[1])} for p in self.reachable_positions()]

    def _openable(self, agent_id: int, action: str, objectId, forceAction: bool, x=None, y=None):
        if (objectId is None) == (x is None or y is None):
            raise BadInput(f"{action} needs objectId=... or the screen point x=..., y=... (0..1 from the top left)")
        if objectId is None:
            return self._pointed(agent_id, action, x, y, forceAction)
        obj = self.room.object(objectId)
        if obj.object_id not in self._entry_index:
            raise BadInput(f"{objectId} is a wall or the ceiling keqa adds to the room")
        if not obj.openable:
            return None, f"{action} failed: {objectId} is not openable"
        if not forceAction and not self._events[agent_id].metadata["objects"][self._entry_index[objectId]]["visible"]:
            return None, f"{action} failed: {objectId} is not visible (within {self.visibility_distance:g} m " \
                         "and in view); pass forceAction=True to act anyway"
        return obj, ""

    def _pointed(self, agent_id: int, action: str, x, y, forceAction: bool):
        """The object at screen point (x, y) of the agent's current frame, as ai2thor's x/y form of
        OpenObject finds it: what the pixel shows, within reach unless forceAction."""
        try:
            x, y = float(x), float(y)
        except (TypeError, ValueError):
            raise BadInput(f"{action}: x and y are numbers in 0..1, not {x!r}, {y!r}") from None
        if not (0.0 <= x <= 1.0 and 0.0 <= y <= 1.0):
            raise BadInput(f"{action}: x and y are screen coordinates in 0..1, not {x:g}, {y:g}")
        event = self._events[agent_id]
        h, w = event._view.depth.shape
        row, col = min(int(y * h), h - 1), min(int(x * w), w - 1)
        index = int(event._view.object_index[row, col])
        if index < 0:
            return None, f"{action} failed: nothing at ({x:g}, {y:g})"
        obj = self.room.objects[index]
        if obj.object_id not in self._entry_index or not obj.openable:
            return None, f"{action} failed: what lies at ({x:g}, {y:g}) is not openable"
        if not forceAction and event._view.depth[row, col] > self._depth_limit()[row, col]:
            return None, f"{action} failed: what lies at ({x:g}, {y:g}) is beyond reach " \
                         f"({self.visibility_distance:g} m); pass forceAction=True to act anyway"
        return obj, ""

    def _OpenObject(self, agent, agent_id, objectId=None, forceAction=False, openness=1.0, x=None, y=None, **kw):
        """Open by id or by pointing (x, y). actionReturn (keqa's, beyond ai2thor): {"moved": [dx, dy, dz]},
        how far the agent pulled what it opened (a drawer slides out; a door turns: [0, 0, 0])."""
        self._no_args("OpenObject", kw)
        obj, message = self._openable(agent_id, "OpenObject", objectId, forceAction, x, y)
        if obj is None:
            return False, message
        self._set_open(obj.object_id, float(openness) > 0)
        shift = object_shifts(self.room, self.open_ids).get(obj.object_id, np.zeros(3))
        return True, "", {"moved": [round(float(v), 4) for v in shift]}

    def _CloseObject(self, agent, agent_id, objectId=None, forceAction=False, x=None, y=None, **kw):
        self._no_args("CloseObject", kw)
        obj, message = self._openable(agent_id, "CloseObject", objectId, forceAction, x, y)
        if obj is None:
            return False, message
        self._set_open(obj.object_id, False)
        return True, ""

    def _Done(self, agent, agent_id, **kw):
        return True, ""

    _Pass = _Done

    # ---- queries ----------------------------------------------------------------------------
    def reachable_positions(self) -> np.ndarray:
        """(m, 2) the (x, z) grid points reachable from the agents' start (ignoring other agents)."""
        if self._reachable is None:
            self._reachable = self.nav.reachable(self._start_xz)
        return self._reachable

    # ---- internals --------------------------------------------------------------------------
    @staticmethod
    def _no_args(action: str, kw: dict) -> None:
        if kw:
            raise BadInput(f"{action} got unknown arguments: {', '.join(sorted(kw))}")

    def _static_tables(self) -> None:
        """Per room: the index ↔ id tables, colour palettes, per-object metadata that does not change."""
        objects = self.room.objects
        self._object_ids = tuple(o.object_id for o in objects)
        self._categories = tuple(sorted({o.category for o in objects}))
        cat_index = {c: k for k, c in enumerate(self._categories)}
        # the extra last row of every table is "nothing hit" (index -1)
        self._object_category = np.array([cat_index[o.category] for o in objects] + [len(self._categories)])
        colours = instance_colours(list(self._object_ids))
        self._instance_palette = np.array(colours + [(0, 0, 0)], dtype=np.uint8)
        self._semantic_palette = np.array([category_colour(c) for c in self._categories] + [(0, 0, 0)], dtype=np.uint8)
        self._id_to_colour = dict(zip(self._object_ids, colours))
        self._colour_to_id = {c: i for i, c in self._id_to_colour.items()}
        # ai2thor's objects list: the room's objects, not the walls and ceiling keqa adds
        self._entries_objects = [i for i, o in enumerate(objects) if o.category not in ("Wall", "Ceiling")]
        self._entry_index = {objects[i].object_id: k for k, i in enumerate(self._entries_objects)}
        self._entry_cache: dict[frozenset, tuple] = {}

    def _entries(self) -> tuple[list[dict], np.ndarray, np.ndarray]:
        """The static part of metadata['objects'] in the current open/closed state, with the
        entries' box centres and object indices (for visibility and distance)."""
        if self.open_ids not in self._entry_cache:
            shifts = object_shifts(self.room, self.open_ids)
            children: dict[str, list[str]] = {}
            for o in self.room.objects:
                if o.parent_id:
                    children.setdefault(o.parent_id, []).append(o.object_id)
            out = []
            for i in self._entries_objects:
                o = self.room.objects[i]
                d = shifts.get(o.object_id, np.zeros(3))
                box = o.box + d
                out.append({
                    "objectId": o.object_id, "objectType": o.category, "name": o.object_id,
                    "position": _xyz(o.position + d), "rotation": _xyz(o.rotation),
                    "axisAlignedBoundingBox": {"cornerPoints": _aabb_corners(box).tolist(),
                                               "center": _xyz(box.mean(axis=0)), "size": _xyz(box[1] - box[0])},
                    "objectOrientedBoundingBox": None if o.corners is None else
                    {"cornerPoints": (o.corners + d).tolist()},
                    "openable": o.openable, "isOpen": o.object_id in self.open_ids,
                    "openness": 1.0 if o.object_id in self.open_ids else 0.0,
                    "pickupable": o.pickupable, "receptacle": o.object_id in children or has_inside(o),
                    "parentReceptacles": [o.parent_id] if o.parent_id else None,
                    "receptacleObjectIds": children.get(o.object_id),
                })
            centres = np.array([_centre(e) for e in out]).reshape(-1, 3)
            self._entry_cache[self.open_ids] = out, centres, np.array(self._entries_objects, dtype=int)
        return self._entry_cache[self.open_ids]

    def _set_open(self, object_id: str, is_open: bool) -> None:
        self.open_ids = self.open_ids | {object_id} if is_open else self.open_ids - {object_id}

    def _start_agents(self) -> list[Agent]:
        room = self.room
        y = float(room.agent_position[1]) if room.agent_position is not None else room.floor_y + 0.9
        wanted = room.agent_position[[0, 2]] if room.agent_position is not None else room.extent.mean(axis=0)
        self._start_xz = self.nav.start(wanted)
        yaw = round((room.agent_yaw or 0.0) / 90.0) * 90.0 % 360.0
        agents = [Agent(np.array([self._start_xz[0], y, self._start_xz[1]]), yaw, 0.0)]
        # Other agents: the reachable points nearest the start that keep clear of the agents placed.
        candidates = self.reachable_positions()
        order = np.argsort(np.linalg.norm(candidates - self._start_xz, axis=1), kind="stable")
        for _ in range(1, self.agent_count):
            for k in order:
                p = candidates[k]
                if all(np.linalg.norm(p - a.position[[0, 2]]) >= 2 * self.grid_size for a in agents):
                    agents.append(Agent(np.array([p[0], y, p[1]]), yaw, 0.0))
                    break
            else:
                raise BadInput(f"room {room.room_id} has no room for {self.agent_count} agents")
        return agents

    def _agent_in_the_way(self, xz, agent_id: int) -> int | None:
        for i, other in enumerate(self.agents):
            if i != agent_id and np.linalg.norm(other.position[[0, 2]] - xz) < 2 * AGENT_RADIUS:
                return i
        return None

    def _check_pose(self, position: np.ndarray, horizon: float, agent_id: int, others: bool = True) -> None:
        xz = position[[0, 2]]
        low, high = HORIZON_LIMITS
        if not low <= horizon <= high:
            raise BadInput(f"horizon {horizon:g}° is outside {low:g}..{high:g}° (negative looks up)")
        where = f"({xz[0]:.2f}, {xz[1]:.2f})"
        if not self.nav.inside(xz):
            (x0, z0), (x1, z1) = self.room.extent
            raise BadInput(f"position {where} is outside room {self.room.room_id} "
                           f"(x {x0:.2f}..{x1:.2f}, z {z0:.2f}..{z1:.2f})")
        if not self.nav.free(xz):
            raise BadInput(f"position {where} is not free: {self.nav.blocker(xz)} is within "
                           f"{self.nav.radius:g} m of it",
                           hint="GetReachablePositions lists where an agent can stand")
        other = self._agent_in_the_way(xz, agent_id) if others else None
        if other is not None:
            raise BadInput(f"position {where} is taken by agent {other}")

    def _render(self, agent: Agent) -> tuple[Frame, np.ndarray]:
        c2w = agent.camera_to_world(self.camera_height)
        key = (tuple(np.round(c2w[:3].ravel(), 6)), self.open_ids)
        view = self._frames.get(key)
        if view is None:
            view = self.renderer.render(self.intrinsics, c2w, self.open_ids, exact=self.exact_rays)
            self._frames[key] = view
            while len(self._frames) > self.frame_cache:
                self._frames.popitem(last=False)
        else:
            self._frames.move_to_end(key)
        return view, c2w

    def _observe(self, agent_id: int, action: str, ok: bool, message: str, value=None) -> Event:
        agent = self.agents[agent_id]
        view, c2w = self._render(agent)
        view = self._with_agents(view, c2w, agent_id)
        visible = self._visible(view)
        cam = c2w[:3, 3]
        entries, centres, indices = self._entries()
        distance = np.linalg.norm(centres - cam, axis=1).tolist()
        objects = [{**e, "visible": v, "distance": d} for e, v, d in zip(entries, visible[indices].tolist(), distance)]
        metadata = {
            "agent": {"position": _xyz(agent.position), "rotation": _xyz([0.0, agent.yaw, 0.0]),
                      "cameraHorizon": float(agent.horizon), "isStanding": True},
            "agentId": agent_id,
            "cameraPosition": _xyz(cam),
            "fov": self.intrinsics.fov_deg,
            "screenWidth": self.intrinsics.width, "screenHeight": self.intrinsics.height,
            "sceneName": self.scene,
            "objects": objects,
            "lastAction": action, "lastActionSuccess": bool(ok), "errorMessage": message,
            "actionReturn": value,
        }
        return Event(self, agent_id, view, metadata, self.intrinsics, c2w)

    def _with_agents(self, view: Frame, c2w: np.ndarray, agent_id: int) -> Frame:
        """The view with the other agents' bodies in it (nearer than what the room shows there)."""
        if self.agent_count == 1:
            return view
        boxes = np.array([agent_body(a.position, self.room.floor_y, self.camera_height)
                          for i, a in enumerate(self.agents) if i != agent_id])
        rays = self.intrinsics.pixel_rays_as(np.float64).reshape(-1, 3) @ c2w[:3, :3].T
        t = _ray_boxes(c2w[:3, 3], rays, boxes).reshape(view.depth.shape)
        body = np.isfinite(t) & ((t < view.depth) | (view.depth <= 0))
        if not body.any():
            return view
        depth = np.where(body, t, view.depth).astype(np.float32)
        index = np.where(body, -1, view.object_index).astype(np.int32)

        def shade():
            rgb = view.rgb.copy()
            rgb[body] = AGENT_SHADE
            return rgb

        return Frame(shade, depth, index)

    def _visible(self, view: Frame) -> np.ndarray:
        """(objects,) whether each object has a pixel in the view within visibility_distance of
        the camera (distance = depth * the pixel's ray length)."""
        n = len(self.room.objects)
        # Object index where near, -1 elsewhere (and where nothing was hit: depth 0, index -1)
        near = np.where(view.depth <= self._depth_limit(), view.object_index, -1).ravel()
        # The objects present are those that begin a run of equal values in row-major order:
        # far fewer than the pixels, so counting them is cheap.
        starts = np.flatnonzero(near[1:] != near[:-1])
        present = np.concatenate([near[:1], near[starts + 1]])
        return np.bincount(present + 1, minlength=n + 1)[1:] > 0

    def _depth_limit(self) -> np.ndarray:
        """(H, W) float32: the greatest depth d with d * ray_length <= visibility_distance, as
        numpy works that product out (float32 depth times float64 ray length), pixel by pixel."""
        if getattr(self, "_limit_for", None) != (self.intrinsics, self.visibility_distance):
            lengths = self.intrinsics.ray_lengths
            limit = (self.visibility_distance / lengths).astype(np.float32)
            for _ in range(4):   # a float32 step or two either way of the float64 quotient
                over = limit.astype(np.float64) * lengths > self.visibility_distance
                limit[over] = np.nextafter(limit[over], np.float32(0))
                up = np.nextafter(limit, np.float32(np.inf))
                fits = up.astype(np.float64) * lengths <= self.visibility_distance
                limit[fits] = up[fits]
            self._limit, self._limit_for = limit, (self.intrinsics, self.visibility_distance)
        return self._limit

    def _wrap(self, agent_id: int) -> Event | MultiAgentEvent:
        return self._events[0] if self.agent_count == 1 else MultiAgentEvent(agent_id, list(self._events))


def _centre(entry: dict) -> list[float]:
    c = entry["axisAlignedBoundingBox"]["center"]
    return [c["x"], c["y"], c["z"]]


def _aabb_corners(box: np.ndarray) -> np.ndarray:
    """ai2thor's eight cornerPoints of an axis-aligned box (top face first)."""
    (x0, y0, z0), (x1, y1, z1) = box
    return np.array([[x1, y1, z1], [x1, y1, z0], [x0, y1, z0], [x0, y1, z1],
                     [x1, y0, z1], [x1, y0, z0], [x0, y0, z0], [x0, y0, z1]])
