"""A room's physical shape for the simulator, read from PostgreSQL.

Objects come from keqa.scene_objects (the room as keqa built it: category, axis-aligned box,
pose, parent). Where the source data has an object-oriented box (the pickupables of iTHOR's
metadata), the object is drawn as that box turned to its pose (keqa.scenes.geometry); other
objects (furniture, turned in quarter turns, so their boxes are exact) as their axis-aligned box.

The room's shell is derived: the Floor object's box gives the floor and the room's extent on
x and z; four walls stand at that extent's boundary and a ceiling above the highest object.
They carry ids of their own ('Wall|+x', ..., 'Ceiling') so every pixel names an object.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from keqa.db import connect
from keqa.errors import BadInput
from keqa.scenes import geometry, thor

WALL_THICKNESS = 0.1
MIN_CEILING = 2.5          # metres above the floor: iTHOR rooms' ceilings are about this or higher
CEILING_CLEARANCE = 0.2
ORIENTED_MATCH = 0.01      # an oriented box may poke out of the stored box by this much
# Openable receptacles that open upward (a lid, a drawer pulled out); the others open at the side.
TOP_OPENING = ("Drawer", "Box", "Toilet", "LaundryHamper")
ENCLOSED = 0.02            # an object whose centre is this far inside furniture's box is held in it
# A hole over what a box holds is wider than it by twice its depth below the box's top, within
# these bounds (metres): seen from the agent's eye height a metre or so away, rays come down at
# about 30 degrees, so what lies in a chair's box shows from beside it, not only from above.
HOLE_MARGIN = (0.03, 0.3)
HOLE_SLOPE = 2.0
SUPPORT_SHARE = 0.5        # a board covering this share of a box's top (a side table's shelf) is no hole


@dataclass
class RoomObject:
    object_id: str
    category: str
    box: np.ndarray                      # (2, 3) axis-aligned box, world
    position: np.ndarray
    rotation: np.ndarray
    parent_id: str | None
    pickupable: bool
    structural: bool = False
    corners: np.ndarray | None = None    # (8, 3) oriented box corners (geometry.corners order), world
    openable: bool = False               # has an isOpen state (OpenObject/CloseObject apply)
    default_open: bool = False
    opening: str | None = None           # the face drawn open: 'top' | 'side'; an openable's only while open
    # Holes in the top face over what the box holds: (u0, v0, u1, v1, through) as fractions of the
    # box's own x and z edges (corner 0 to 4, 0 to 1); ``through`` cuts the bottom face too.
    holes: list[tuple[float, float, float, float, bool]] = field(default_factory=list)

    def box_corners(self) -> np.ndarray:
        return self.corners if self.corners is not None else geometry.corners(self.box)


@dataclass
class Room:
    room_id: str
    floorplan: int
    objects: list[RoomObject]
    agent_position: np.ndarray | None    # as keqa.scene_rooms has it (None: the data has none)
    agent_yaw: float | None
    floor_y: float
    extent: np.ndarray                   # (2, 2): low and high (x, z) corners of the floor
    ceiling_y: float
    index: dict[str, int] = field(default_factory=dict)

    def __post_init__(self):
        self.index = {o.object_id: i for i, o in enumerate(self.objects)}

    def object(self, object_id: str) -> RoomObject:
        try:
            return self.objects[self.index[object_id]]
        except KeyError:
            raise BadInput(f"no object {object_id!r} in room {self.room_id}") from None

    def children(self, object_id: str) -> list[RoomObject]:
        """Objects held by this one, and what those hold, recursively."""
        out, frontier = [], [object_id]
        while frontier:
            parent = frontier.pop()
            for o in self.objects:
                if o.parent_id == parent:
                    out.append(o)
                    frontier.append(o.object_id)
        return out


@lru_cache(maxsize=None)
def _openable_receptacle_types() -> frozenset[str]:
    """Types the iTHOR metadata has as both openable and a receptacle (Fridge, Cabinet, Drawer ...)."""
    return frozenset(o["objectType"] for objs in thor.scene_metadata().values() for o in objs
                     if o["openable"] and o["receptacle"])


@lru_cache(maxsize=None)
def _openable_types() -> frozenset[str]:
    return frozenset(o["objectType"] for objs in thor.scene_metadata().values() for o in objs if o["openable"])


@lru_cache(maxsize=None)
def _templates() -> dict[str, tuple[thor.SceneObject, ...]]:
    """{type: default objects of every FloorPlan that have an object-oriented box}: an added copy
    in a room is one of these, turned about the vertical and moved."""
    out: dict[str, list] = {}
    for fp in thor.FLOORPLANS:
        for d in thor.default_objects(fp):
            if d.local is not None:
                out.setdefault(d.category, []).append(d)
    return {c: tuple(v) for c, v in out.items()}


def _quarter_turn_of(template: thor.SceneObject, rotation: np.ndarray) -> bool:
    turn = (rotation - template.rotation + 180.0) % 360.0 - 180.0
    return bool(abs(turn[0]) < geometry.SAME_ANGLE and abs(turn[2]) < geometry.SAME_ANGLE
                and abs((turn[1] + 45.0) % 90.0 - 45.0) < geometry.SAME_ANGLE)


def _oriented(obj: RoomObject, own: thor.SceneObject | None) -> np.ndarray | None:
    """World corners of the object's oriented box, where the source data has one and it lies within
    the stored box (a tilted object's oriented box pokes out of its axis-aligned one; that object
    is drawn as the axis-aligned box, which is what the scene graph holds).

    The box in the object's frame is its own default object's, or, for an added copy, that of the
    template it was copied from: same type, same tilt, a quarter turn apart, same box size."""
    if own is not None and own.local is not None:
        candidates = [own]
    else:
        size = np.sort(obj.box[1] - obj.box[0])
        candidates = [t for t in _templates().get(obj.category, ())
                      if _quarter_turn_of(t, obj.rotation)
                      and np.abs(np.sort(t.box[1] - t.box[0]) - size).max() < 1e-3]
    for t in candidates:
        world = geometry.world_corners(t.local, obj.position, obj.rotation)
        low, high = geometry.bounds(world)
        if (low >= obj.box[0] - ORIENTED_MATCH).all() and (high <= obj.box[1] + ORIENTED_MATCH).all():
            return world
    return None


def _start_openness(floorplan: int, variant: int) -> dict[str, bool]:
    """{objectId: open} as the room's episode starts it (the rearrangement data's openable_data)."""
    return {d["objectId"]: d["start_openness"] > 0.0 for d in thor.episode(floorplan, variant)["openable_data"]}


def load_room(room_id: str, url: str | None = None) -> Room:
    """The room ``room_id`` (e.g. 'FloorPlan28_v3') as loaded by ``keqa scenes load``."""
    floorplan, variant = thor.parse_room_id(room_id)
    with connect(url) as conn:
        head = conn.execute("SELECT agent_position, agent_yaw FROM keqa.scene_rooms WHERE room_id = %s",
                            (room_id,)).fetchone()
        if head is None:
            raise BadInput(f"room {room_id} is not in the database",
                           hint=f"load it: keqa scenes load --floorplans {floorplan}")
        rows = conn.execute(
            """SELECT o.object_id, o.category, ARRAY[cube_ll_coord(o.box, 1), cube_ll_coord(o.box, 2), cube_ll_coord(o.box, 3),
                                                    cube_ur_coord(o.box, 1), cube_ur_coord(o.box, 2), cube_ur_coord(o.box, 3)],
                      o.position, o.rotation, o.parent_id, o.pickupable, c.structural
                 FROM keqa.scene_objects o JOIN keqa.object_categories c USING (category)
                WHERE o.room_id = %s ORDER BY o.object_id""", (room_id,)).fetchall()
    defaults = {d.object_id: d for d in thor.default_objects(floorplan)}
    default_open = {o["objectId"]: bool(o["isOpen"]) for o in thor.scene_metadata()[thor.layout_id(floorplan)]}
    default_open.update(_start_openness(floorplan, variant))
    openables = _openable_types()
    objects = []
    for object_id, category, b, position, rotation, parent_id, pickupable, structural in rows:
        box = np.array(b, dtype=float).reshape(2, 3)
        position, rotation = np.array(position, dtype=float), np.array(rotation, dtype=float)
        obj = RoomObject(object_id, category, box, position, rotation, parent_id, pickupable,
                         structural=structural, openable=category in openables,
                         default_open=default_open.get(object_id, False))
        if not structural:
            obj.corners = _oriented(obj, defaults.get(object_id))
        objects.append(obj)
    _openings(objects)
    _holes(objects)
    floors = [o for o in objects if o.category == "Floor"]
    if not floors:
        raise BadInput(f"room {room_id} has no Floor object to stand on")
    floor = floors[0].box
    tops = max((o.box[1, 1] for o in objects if not o.structural), default=floor[1, 1])
    ceiling = max(floor[1, 1] + MIN_CEILING, tops + CEILING_CLEARANCE)
    extent = floor[:, [0, 2]]
    objects += _shell(extent, floor[1, 1], ceiling)
    agent = np.array(head[0], dtype=float) if head[0] is not None else None
    return Room(room_id, floorplan, objects, agent, head[1], float(floor[1, 1]), extent, float(ceiling))


def has_inside(obj: RoomObject) -> bool:
    """Whether the object is an openable receptacle (a closed one hides what is in it)."""
    return obj.openable and obj.category in _openable_receptacle_types()


def _openings(objects: list[RoomObject]) -> None:
    """Which objects are drawn as hollow shells, so that what they hold shows as in AI2-THOR.

    A box drawn solid hides everything inside it, which is right for a closed fridge and wrong
    for a sink, a bowl or a side table with shelves. So: an openable receptacle opens (while open)
    at its side, or its top for drawers and lids; a container that cannot close (an 'in'
    receptacle: sink, bowl, pot, garbage can) is open at the top; furniture whose box holds other
    objects (shelves inside a side table) is open on the side toward the room.
    """
    kinds = thor.receptacle_kinds()
    solid = [o for o in objects if not o.structural]
    centres = np.array([o.box.mean(axis=0) for o in solid]).reshape(-1, 3)
    volumes = geometry.volumes(np.array([o.box for o in solid]).reshape(-1, 2, 3))
    for k, obj in enumerate(solid):
        kind = kinds.get(obj.category, (None,))[0]
        if has_inside(obj):
            obj.opening = "top" if obj.category in TOP_OPENING else "side"
        elif obj.openable:
            continue
        elif kind == "in":
            obj.opening = "top"
        elif not obj.pickupable:
            inside = (((centres > obj.box[0] + ENCLOSED) & (centres < obj.box[1] - ENCLOSED)).all(axis=1)
                      & (volumes < volumes[k]))
            if inside.any():
                obj.opening = "side"


def _upright_frame(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(origin, x edge, z edge) of a box whose own y axis is vertical (None if it is tilted)."""
    up = corners[2] - corners[0]
    if abs(up[1]) < 0.999 * np.linalg.norm(up):
        return None
    return corners[0], corners[4] - corners[0], corners[1] - corners[0]


def _holes(objects: list[RoomObject]) -> None:
    """Holes in the top face of boxes over the objects sunk in them, so that those show.

    Objects are their boxes here, and a box drawn whole hides what lies inside it: a pen on a
    chair's seat (the box reaches up to the backrest), a book on a bed below its headboard, a
    credit card lying a few millimetres into a table top, a sink set into a counter. In AI2-THOR
    their meshes leave those in view. So a piece of furniture that has no door or lid of its own
    (openables keep theirs; open-top containers have no top) gets a hole in its top face over
    each object whose centre lies in its footprint below its top, and cut through its bottom too
    where the object reaches below it (the sink under a counter's slab). The box is drawn hollow
    (its faces only), so through the hole one sees what it holds. Boards that cover most of the
    box's top (a side table's lower shelf) cut no hole: what stands on the table top would float.
    """
    kinds = thor.receptacle_kinds()
    solid = [o for o in objects if not o.structural]
    boxes = np.array([o.box for o in solid]).reshape(-1, 2, 3)
    centres = boxes.mean(axis=1)
    areas = (boxes[:, 1, 0] - boxes[:, 0, 0]) * (boxes[:, 1, 2] - boxes[:, 0, 2])   # footprints
    for k, obj in enumerate(solid):
        if obj.openable or obj.pickupable or obj.opening == "top":
            continue
        frame = _upright_frame(obj.box_corners())
        if frame is None:
            continue
        origin, ex, ez = frame
        top, bottom = obj.box[1, 1], obj.box[0, 1]
        held = (centres[:, 1] < top) & (boxes[:, 1, 1] > bottom) & (areas < areas[k])
        for q in np.flatnonzero(held):
            other = solid[q]
            if areas[q] > SUPPORT_SHARE * areas[k] and kinds.get(other.category, (None,))[0] != "in":
                continue
            rel = other.box_corners() - origin
            u, v = rel @ ex / (ex @ ex), rel @ ez / (ez @ ez)
            cu, cv = (centres[q] - origin) @ ex / (ex @ ex), (centres[q] - origin) @ ez / (ez @ ez)
            if not (0.0 < cu < 1.0 and 0.0 < cv < 1.0):
                continue
            margin = float(np.clip(HOLE_SLOPE * (top - other.box[1, 1]), *HOLE_MARGIN))
            mu, mv = margin / np.linalg.norm(ex), margin / np.linalg.norm(ez)
            obj.holes.append((max(0.0, u.min() - mu), max(0.0, v.min() - mv), min(1.0, u.max() + mu),
                              min(1.0, v.max() + mv), bool(other.box[0, 1] < bottom + 1e-3)))


def _shell(extent: np.ndarray, floor_y: float, ceiling_y: float) -> list[RoomObject]:
    """Walls just outside the floor's extent, and a ceiling, as thin boxes."""
    (x0, z0), (x1, z1) = extent
    t = WALL_THICKNESS
    boxes = {
        "Wall|-x": [[x0 - t, floor_y, z0 - t], [x0, ceiling_y, z1 + t]],
        "Wall|+x": [[x1, floor_y, z0 - t], [x1 + t, ceiling_y, z1 + t]],
        "Wall|-z": [[x0 - t, floor_y, z0 - t], [x1 + t, ceiling_y, z0]],
        "Wall|+z": [[x0 - t, floor_y, z1], [x1 + t, ceiling_y, z1 + t]],
        "Ceiling": [[x0 - t, ceiling_y, z0 - t], [x1 + t, ceiling_y + t, z1 + t]],
    }
    out = []
    for object_id, box in boxes.items():
        box = np.array(box, dtype=float)
        out.append(RoomObject(object_id, object_id.split("|")[0], box, box.mean(axis=0), np.zeros(3), None,
                              False, structural=True))
    return out
