"""Randomising quantities: how many objects of each pickupable category a room holds.

K-EQA asks "how many ..." with answers 0-4, so every room draws, for each pickupable category its
room type has, a target count from 0 to 4 (uniformly), then removes objects of the category or
adds copies of real ones until it has that many, or no free place is left.

Places are real. A *surface* is a level of a fixed receptacle (a counter, a shelf, a drawer's
bottom, the floor) where pickupable objects rested in the FloorPlan's default scene or in any of
its 100 rearrangement layouts (the starting and target poses of its 50 episodes); its *support*
is the footprints of those objects. So objects go only where the simulator's physics put objects
before: never over the empty corner of an L-shaped counter's box, never on the floor under a
table. A movable receptacle (a bowl, a plate, a pot) takes an object at its middle.

An added object is a copy of a real one (one of the room's own objects of that category, else a
default-scene object of the category from a FloorPlan of the room type) turned about the vertical
by a multiple of 90 degrees. It must be allowed on its receptacle (the simulator's placement
restrictions), rest on the surface (or a movable receptacle's inside bottom, or top), keep its
footprint over the support and inside the receptacle's footprint, rest by the database's
predicate on a receptacle it is allowed on, leave the agent's starting place free, and
interpenetrate no object but its receptacle and the furniture that encloses it.
"""

from __future__ import annotations

import dataclasses
import itertools
import random
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from keqa.scenes import geometry, thor
from keqa.scenes.thor import SceneObject

MAX_COUNT = 4
TRIES = 64                   # places tried per object before its category counts as full
LEVEL = 0.02                 # objects whose bottoms are this close rested on one surface
MARGIN = 0.1                 # how far past where objects stood a footprint may reach
SURFACE_SHARE = 0.25         # an 'on' receptacle bears objects at least this far up its box
SAME_SIZE = 0.01             # receptacles whose volumes differ by less than this share are of one size
AGENT_RADIUS = 0.25          # the floor round where an episode's agent starts is free floor


@dataclass
class Surface:
    """One level of a fixed receptacle where objects rested."""

    bottom: float            # the height objects rest at
    stood: list              # footprints ((low x, z), (high x, z)) of the objects that rested there
    support: np.ndarray      # (n, 2, 2) the same, grown by MARGIN
    uses: int                # how many objects of the layouts rested there


def receptacle_mask(objects: list[SceneObject]) -> np.ndarray:
    kinds = thor.receptacle_kinds()
    return np.array([o.category in kinds for o in objects])


def parent_index(box: np.ndarray, boxes: np.ndarray, receptacles: np.ndarray, skip: int | None = None) -> int | None:
    """The smallest receptacle the box rests in or on (how the database picks a parent); None
    also when two receptacles of one size would do (stacked drawers: the box-wise test finds an
    object in the upper one resting on the lower one as well)."""
    ok = geometry.supported_by(box, boxes) & receptacles
    if skip is not None:
        ok[skip] = False
    found = np.flatnonzero(ok)
    if not len(found):
        return None
    sizes = geometry.volumes(boxes[found])
    order = np.argsort(sizes)
    if len(found) > 1 and sizes[order[1]] < sizes[order[0]] * (1 + SAME_SIZE):
        return None
    return int(found[order[0]])


def _bears(receptacle: SceneObject, box: np.ndarray) -> bool:
    """Whether the box rests on an 'on' receptacle's surface rather than below it (on the floor
    under a table, which the box-wise test also calls its support), or inside an 'in' one
    rather than on top of it."""
    lo, hi = receptacle.box[0, 1], receptacle.box[1, 1]
    if thor.receptacle_kinds()[receptacle.category][0] == "in":
        return bool(box[0, 1] < hi - LEVEL)
    return bool(box[0, 1] >= lo + SURFACE_SHARE * (hi - lo))


@lru_cache(maxsize=4)
def surfaces(floorplan: int) -> dict[str, list[Surface]]:
    """{fixed receptacle's object id: its surfaces} over the FloorPlan's real layouts."""
    objects = thor.default_objects(floorplan)
    layouts = [objects] + [geometry.arranged(objects, e[key]) for e in thor.episodes()[thor.layout_id(floorplan)]
                           for key in ("starting_poses", "target_poses")]
    rested: dict[str, set] = {}
    for layout in layouts:
        boxes, receptacles = np.array([o.box for o in layout]), receptacle_mask(layout)
        for i, obj in enumerate(layout):
            # Furniture (fixed in every layout) shows where a surface is too: chairs stand on floor.
            if not obj.pickupable and layout is not objects:
                continue
            j = parent_index(obj.box, boxes, receptacles, skip=i)
            if j is None or layout[j].pickupable or not _bears(layout[j], obj.box):
                continue
            b = obj.box
            # To the centimetre, so one object left in place in many layouts counts once.
            rested.setdefault(layout[j].object_id, set()).add(
                tuple(np.round([b[0, 1], b[0, 0], b[0, 2], b[1, 0], b[1, 2]], 2)))
    # Objects seldom lie on the floor, but agents stand on it: where they start is floor too.
    for floor in (o for o in objects if o.category in thor.STRUCTURAL):
        for e in thor.episodes()[thor.layout_id(floorplan)]:
            x, z = e["agent_position"]["x"], e["agent_position"]["z"]
            rested.setdefault(floor.object_id, set()).add(tuple(np.round(
                [floor.box[1, 1], x - AGENT_RADIUS, z - AGENT_RADIUS, x + AGENT_RADIUS, z + AGENT_RADIUS], 2)))
    out = {}
    for rid, rows in sorted(rested.items()):
        rows = np.array(sorted(rows))
        # Levels: runs of bottoms with gaps under LEVEL.
        cuts = np.flatnonzero(np.diff(rows[:, 0]) > LEVEL) + 1
        out[rid] = [Surface(float(np.median(level[:, 0])), level[:, 1:].reshape(-1, 2, 2).tolist(),
                            level[:, 1:].reshape(-1, 2, 2) + np.array([[-MARGIN], [MARGIN]]), len(level))
                    for level in np.split(rows, cuts)]
    return out


@lru_cache(maxsize=None)
def templates(room_type: str) -> dict[str, list[SceneObject]]:
    """{pickupable category: its default-scene objects}, from FloorPlans of the room type first."""
    same, other = {}, {}
    for fp in thor.FLOORPLANS:
        for obj in thor.default_objects(fp):
            if obj.pickupable:
                (same if thor.room_type(fp) == room_type else other).setdefault(obj.category, []).append(obj)
    return {c: same.get(c) or other[c] for c in set(same) | set(other)}


@lru_cache(maxsize=None)
def counted_categories(room_type: str) -> tuple[str, ...]:
    """The pickupable categories a room type has (in at least one of its default FloorPlans)."""
    present = thor.room_type_floorplans()
    return tuple(sorted(c for c, allowed in thor.allowed_receptacles().items()
                        if allowed and (c, room_type) in present))


@lru_cache(maxsize=None)
def median_area(category: str) -> float:
    """The median top-down area of the category's default-scene objects."""
    objects = [o for fp in thor.FLOORPLANS for o in thor.default_objects(fp) if o.category == category]
    return float(np.median([np.prod(o.box[1, [0, 2]] - o.box[0, [0, 2]]) for o in objects]))


def _sides(box: np.ndarray) -> tuple[float, float]:
    return float(box[1, 0] - box[0, 0]), float(box[1, 2] - box[0, 2])


def _object_id(category: str, position: np.ndarray) -> str:
    """An id the way AI2-THOR writes them: 'Mug|+01.23|+00.95|-00.45'."""
    return category + "".join(f"|{v:+06.2f}" for v in position)


def _inside(points: np.ndarray, rects: np.ndarray) -> bool:
    """Whether every point (k, 2) lies in at least one of the rectangles (n, 2, 2)."""
    hit = np.all((rects[None, :, 0] <= points[:, None]) & (points[:, None] <= rects[None, :, 1]), axis=2)
    return bool(hit.any(axis=1).all())


class _Room:
    """The objects of a room being randomised, with their boxes stacked for the geometric tests."""

    def __init__(self, objects: list[SceneObject], floorplan: int, agent_xz: np.ndarray, rng: random.Random):
        self.floorplan = floorplan
        self.agent = tuple(agent_xz.tolist())
        self.rng = rng
        self.surfaces = surfaces(floorplan)
        self._set(list(objects))

    def _set(self, objects: list[SceneObject]) -> None:
        self.objects = objects
        self.boxes = np.array([o.box for o in objects])
        self.receptacles = receptacle_mask(objects)
        self.fixed = np.array([not o.pickupable for o in objects])

    def count(self, category: str) -> int:
        return sum(o.category == category for o in self.objects)

    def holders(self) -> set[str]:
        """The objects something rests in or on."""
        found = (parent_index(o.box, self.boxes, self.receptacles, skip=i) for i, o in enumerate(self.objects))
        return {self.objects[j].object_id for j in found if j is not None}

    def remove(self, category: str, n: int, keep: set[str]) -> None:
        """Remove n objects of the category, none of those to keep."""
        free = [o.object_id for o in self.objects if o.category == category and o.object_id not in keep]
        gone = set(self.rng.sample(free, min(n, len(free))))
        self._set([o for o in self.objects if o.object_id not in gone])

    def places(self, category: str, templates: list[SceneObject]) -> tuple[list, list[int]]:
        """(receptacle, surface) for every place the category may go, and how often objects went
        there: a fixed receptacle's surfaces as the layouts used them, a movable receptacle's middle
        (no surface) as often as its own rest. Receptacles too narrow for the smallest of the
        templates (a pan in a sink basin) are left out."""
        allowed = thor.allowed_receptacles()[category]
        smallest = min((sorted(_sides(t.box)) for t in templates), key=lambda f: f[0] * f[1])
        out, weights = [], []
        for r in self.objects:
            if r.category not in allowed or any(np.array(sorted(_sides(r.box))) < smallest):
                continue
            if r.pickupable:
                out.append((r, None))
                weights.append(1)
            for s in self.surfaces.get(r.object_id, ()):
                out.append((r, s))
                weights.append(s.uses)
        return out, weights

    def add(self, category: str) -> bool:
        """Add one object of the category at a free place; False when none of TRIES fits."""
        models = [o for o in self.objects if o.category == category] \
            or templates(thor.room_type(self.floorplan))[category]
        places, weights = self.places(category, models)
        if not places:
            return False
        cumulative = list(itertools.accumulate(weights))
        for _ in range(TRIES):
            template = self.rng.choice(models)
            (receptacle, surface), = self.rng.choices(places, cum_weights=cumulative)
            obj = self._fit(template, self.rng.randrange(4), receptacle, surface)
            if obj is not None:
                self._set(self.objects + [obj])
                return True
        return False

    def _fit(self, template, quarter_turns, receptacle, surface) -> SceneObject | None:
        # Plain floats for the first tests, which turn most places down: numpy is slow on scalars.
        r = receptacle.box
        (rx0, ry0, rz0), (rx1, ry1, rz1) = r.tolist()
        if surface is None:
            inside = thor.receptacle_kinds()[receptacle.category][0] == "in"
            centre, bottom = ((rx0 + rx1) / 2, (rz0 + rz1) / 2), ry0 if inside else ry1
        else:
            # Somewhere an object stood.
            (sx0, sz0), (sx1, sz1) = surface.stood[self.rng.randrange(len(surface.stood))]
            centre, bottom = (self.rng.uniform(sx0, sx1), self.rng.uniform(sz0, sz1)), surface.bottom
        position, rotation, box = geometry.placed(template, quarter_turns, centre, bottom)
        allowed = thor.allowed_receptacles()[template.category]
        (x0, _, z0), (x1, _, z1) = box.tolist()
        t, (ax, az), a = geometry.TOUCH, self.agent, AGENT_RADIUS
        if x0 < rx0 - t or z0 < rz0 - t or x1 > rx1 + t or z1 > rz1 + t:
            return None
        if x0 < ax + a and x1 > ax - a and z0 < az + a and z1 > az - a:
            return None     # where the room's agent starts stays free
        if any(self.objects[j] is not receptacle for j in geometry.blocking(box, self.boxes, r, self.fixed)):
            return None
        points = np.array([centre, (x0, z0), (x1, z1), (x0, z1), (x1, z0)])
        if surface is not None and not _inside(points, surface.support):
            return None
        # The receptacle the database will find it on may be another allowed one (a pot on a stove
        # burner, which the predicate finds too small for it, rests on the counter round it); then
        # only that one may overlap it.
        k = parent_index(box, self.boxes, self.receptacles)
        parent = self.objects[k] if k is not None else None
        if parent is None or parent.category not in allowed or not _bears(parent, box):
            return None
        if parent is not receptacle and any(
                self.objects[j] is not parent for j in geometry.blocking(box, self.boxes, parent.box, self.fixed)):
            return None
        object_id = _object_id(template.category, position)
        if any(o.object_id == object_id for o in self.objects):
            return None
        name = f"{template.category}_{self.rng.getrandbits(32):08x}"
        return dataclasses.replace(template, object_id=object_id, name=name, box=box, position=position,
                                   rotation=rotation, placement="added")


def randomise(objects: list[SceneObject], floorplan: int, agent_xz: np.ndarray,
              rng: random.Random) -> list[SceneObject]:
    """The room's objects with each counted category brought to a random count 0-MAX_COUNT."""
    room = _Room(objects, floorplan, agent_xz, rng)
    categories = counted_categories(thor.room_type(floorplan))
    target = {c: rng.randrange(MAX_COUNT + 1) for c in categories}
    holders = room.holders()
    for c in categories:
        if room.count(c) > target[c]:
            room.remove(c, room.count(c) - target[c], keep=holders)
    # One object per category a round, so space is shared alike; the largest first, as small
    # objects still fit where large ones no longer do.
    want = {c: target[c] - room.count(c) for c in categories if room.count(c) < target[c]}
    while want:
        for c in sorted(want, key=lambda c: (-median_area(c), c)):
            if room.add(c):
                want[c] -= 1
                if want[c] == 0:
                    del want[c]
            else:
                del want[c]
    return room.objects
