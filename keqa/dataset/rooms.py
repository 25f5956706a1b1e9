"""Rooms as the generator sees them: scene graphs read from the ground-truth tables, and what a
room type makes possible (its categories, the receptacles of its in/on relations)."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

from keqa.dataset.evaluate import RoomGraph
from keqa.errors import BadInput

ROOM_TYPES = ("kitchen", "living_room", "bedroom", "bathroom")


def room_ids(conn, rooms: list[str] | None = None) -> list[str]:
    """The rooms to generate for, in FloorPlan and variant order; every named one must exist."""
    rows = conn.execute("""
        SELECT r.room_id FROM keqa.scene_rooms r JOIN keqa.scene_layouts l USING (layout_id)
         ORDER BY l.floorplan, r.variant""").fetchall()
    known = [r for (r,) in rows]
    if not known:
        raise BadInput("no rooms in the database", hint="run `keqa scenes load` first")
    if rooms is None:
        return known
    wanted = set(rooms)
    missing = sorted(wanted - set(known))
    if missing:
        raise BadInput(f"unknown room id {', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}",
                       hint="room ids look like FloorPlan28_v3; `keqa scenes load` makes them")
    return [r for r in known if r in wanted]


def load_rooms(conn, ids: list[str]) -> list[RoomGraph]:
    info = {r: (t, s) for r, t, s in conn.execute("""
        SELECT r.room_id, l.room_type, l.split FROM keqa.scene_rooms r JOIN keqa.scene_layouts l USING (layout_id)
         WHERE r.room_id = ANY(%s)""", (ids,))}
    objects: dict[str, dict[str, str]] = defaultdict(dict)
    for room, oid, cat in conn.execute("""
            SELECT o.room_id, o.object_id, o.category FROM keqa.scene_objects o
              JOIN keqa.object_categories c ON c.category = o.category
             WHERE o.room_id = ANY(%s) AND NOT c.structural""", (ids,)):
        objects[room][oid] = cat
    relations: dict[str, set] = defaultdict(set)
    for room, s, rel, o in conn.execute(
            "SELECT room_id, subject_id, relation, object_id FROM keqa.scene_relations WHERE room_id = ANY(%s)",
            (ids,)):
        relations[room].add((s, rel, o))
    return [RoomGraph(r, info[r][0], info[r][1], objects[r], relations[r]) for r in ids]


@dataclass
class RoomTypeVocabulary:
    """What questions in rooms of one type may name, and how common each thing is there."""

    categories: tuple[str, ...]                  # non-structural categories of the room type
    weights: tuple[float, ...]                   # in how many of its FloorPlans each occurs
    targets: dict[str, tuple[str, ...]]          # scene relation -> categories a target can be
    priors: dict[str, list[tuple[str, str, float]]]  # category -> (relation, target, probability)


def room_type_vocabularies(conn, linkable: set[str]) -> dict[str, RoomTypeVocabulary]:
    possible = defaultdict(list)
    for cat, room_type, floorplans in conn.execute("""
            SELECT t.category, t.room_type, t.floorplans FROM keqa.category_room_types t
              JOIN keqa.object_categories c USING (category)
             WHERE NOT c.structural ORDER BY t.room_type, t.category"""):
        if cat in linkable:
            possible[room_type].append((cat, floorplans))
    kinds = dict(conn.execute("SELECT category, kind FROM keqa.category_receptacles"))
    priors = defaultdict(list)
    for a, rel, b, p in conn.execute("""
            SELECT object1_category, relation, object2_category, probability FROM keqa.scene_priors
             WHERE relation IN ('in', 'on', 'above', 'below', 'near') ORDER BY 1, 2, 3"""):
        priors[a].append((rel, b, p))
    out = {}
    for room_type in ROOM_TYPES:
        cats = tuple(c for c, _ in possible[room_type])
        allowed = set(cats)
        out[room_type] = RoomTypeVocabulary(
            cats, tuple(float(n) for _, n in possible[room_type]),
            {"in": tuple(c for c in cats if kinds.get(c) == "in"),
             "on": tuple(c for c in cats if kinds.get(c) == "on"),
             "above": cats, "below": cats, "near": cats},
            {c: [(r, b, p) for r, b, p in priors[c] if b in allowed and b != c] for c in cats})
    return out
