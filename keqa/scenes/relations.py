"""Ground-truth scene graphs, computed inside the database by the extension's predicates.

For every ordered pair of distinct objects of a room, structural categories left out:
A 'in' B and B 'contain' A when keqa.box_supported_by(A, B) and B's receptacle kind is 'in';
'on' and 'holding' likewise for kind 'on'; A 'above' B by keqa.box_above, A 'below' B by
keqa.box_below; A 'near' B by keqa.box_near (symmetric by the predicate). Every predicate needs the
two footprints within its 0.25 m threshold of each other, so pairs are cut down by that cheap test
on plain coordinates before the predicates run.

An object's parent is the smallest receptacle it rests in or on by keqa.box_supported_by, the floor
included (it is a receptacle, though no relation names it).
"""

from __future__ import annotations

from collections import Counter, defaultdict

from keqa.scenes import thor

THRESHOLD = 0.25   # the predicates' default threshold, which the pair cut must not be tighter than

_OBJECTS = """
    SELECT s.room_id, s.object_id, s.category, s.box, k.kind, c.structural,
           cube_ll_coord(s.box, 1) AS x0, cube_ur_coord(s.box, 1) AS x1,
           cube_ll_coord(s.box, 2) AS y0, cube_ur_coord(s.box, 2) AS y1,
           cube_ll_coord(s.box, 3) AS z0, cube_ur_coord(s.box, 3) AS z1,
           (cube_ll_coord(s.box, 1) + cube_ur_coord(s.box, 1)) / 2 AS cx,
           (cube_ll_coord(s.box, 3) + cube_ur_coord(s.box, 3)) / 2 AS cz
      FROM {table} s
      JOIN keqa.object_categories c ON c.category = s.category
      LEFT JOIN keqa.category_receptacles k ON k.category = s.category
     WHERE s.room_id = ANY(%(rooms)s)"""

_CLOSE = """b.room_id = a.room_id AND b.object_id <> a.object_id
       AND a.x0 <= b.x1 + %(cut)s AND b.x0 <= a.x1 + %(cut)s AND a.z0 <= b.z1 + %(cut)s AND b.z0 <= a.z1 + %(cut)s"""

# A rests on B only with its footprint's centre over B's footprint (a test on plain coordinates
# that spares most calls of the predicate, which PostgreSQL cannot inline), and B on A likewise.
_ON = "a.cx BETWEEN b.x0 AND b.x1 AND a.cz BETWEEN b.z0 AND b.z1"
_HOLDS = "b.cx BETWEEN a.x0 AND a.x1 AND b.cz BETWEEN a.z0 AND a.z1"

# Parents of staged objects (the loader's temporary table, before they go into scene_objects).
PARENTS = f"""
    CREATE TEMP TABLE staged_parents ON COMMIT DROP AS
    WITH o AS MATERIALIZED ({_OBJECTS.format(table="staged_objects")})
    SELECT DISTINCT ON (a.room_id, a.object_id) a.room_id, a.object_id, b.object_id AS parent_id
      FROM o a JOIN o b ON {_CLOSE} AND {_ON}
     WHERE NOT a.structural AND b.kind IS NOT NULL AND keqa.box_supported_by(a.box, b.box)
     ORDER BY a.room_id, a.object_id, keqa.box_volume(b.box), b.object_id"""

# Each predicate runs only where its cheap necessary condition holds (nested CASEs keep that order).
# One query for both graphs: the ground truth's objects, and a memory run's perceived objects
# (keqa.memory.objects), whose relations must come from the very same predicates. ``gap``: how far
# above B's top A's bottom must be for 'above' (0 for the ground truth). A perceived box's bottom is
# where its object stops being visible, so an object resting on a surface reads as touching it
# exactly, while in the ground truth most resting objects sink a few millimetres into their support
# (80% of the 'on' pairs of the FloorPlan2* rooms' variant 0 are not 'above'); memory asks for a
# gap (PERCEIVED_GAP) before it calls one 'above' the other. 1 mm, chosen on gt scans of six training
# rooms (bench/tune_gap.py: answers 83.3% at 1 and 2 mm, 81.7% at 0 and from 7.5 mm up); boxes made
# of the surface points seen are exact to well under that, and most of the ground truth's 'above'
# pairs are 0-9 mm apart.
def _relations(table: str, into: str, run: str = "", gap: str = "0") -> str:
    return f"""
    INSERT INTO {into}
    WITH o AS MATERIALIZED ({_OBJECTS.format(table=table)} AND NOT c.structural)
    SELECT a.room_id, {run}a.object_id, r.relation, b.object_id
      FROM o a JOIN o b ON {_CLOSE}
     CROSS JOIN LATERAL (VALUES
           (CASE WHEN b.kind IS NOT NULL AND {_ON}
                 THEN CASE WHEN keqa.box_supported_by(a.box, b.box) THEN b.kind END END),
           (CASE WHEN a.kind IS NOT NULL AND {_HOLDS}
                 THEN CASE WHEN keqa.box_supported_by(b.box, a.box)
                           THEN CASE a.kind WHEN 'in' THEN 'contain' ELSE 'holding' END END END),
           (CASE WHEN b.y1 + {gap} <= a.y0 THEN CASE WHEN keqa.box_above(a.box, b.box) THEN 'above' END END),
           (CASE WHEN a.y1 + {gap} <= b.y0 THEN CASE WHEN keqa.box_below(a.box, b.box) THEN 'below' END END),
           (CASE WHEN keqa.box_near(a.box, b.box) THEN 'near' END)) r(relation)
     WHERE r.relation IS NOT NULL"""


RELATIONS = _relations("keqa.scene_objects", "keqa.scene_relations (room_id, subject_id, relation, object_id)")
PERCEIVED_GAP = 0.001
PERCEIVED_RELATIONS = _relations(
    "(SELECT * FROM keqa.perceived_objects WHERE run_id = %(run)s)",
    "keqa.perceived_relations (room_id, run_id, subject_id, relation, object_id)", "%(run)s::bigint, ",
    gap="%(gap)s")


def compute_parents(conn, rooms: list[str]) -> None:
    """Fill staged_parents for the staged objects of ``rooms``."""
    conn.execute(PARENTS, {"rooms": rooms, "cut": THRESHOLD})


def compute(conn, rooms: list[str]) -> int:
    """Replace the relations of ``rooms`` with those their objects' boxes imply; the number written."""
    conn.execute("DELETE FROM keqa.scene_relations WHERE room_id = ANY(%s)", (rooms,))
    return conn.execute(RELATIONS, {"rooms": rooms, "cut": THRESHOLD}).rowcount


def compute_perceived(conn, room: str, run: int) -> int:
    """Replace the perceived relations of memory run ``run`` with those its objects' boxes imply."""
    conn.execute("DELETE FROM keqa.perceived_relations WHERE room_id = %s AND run_id = %s", (room, run))
    return conn.execute(PERCEIVED_RELATIONS, {"rooms": [room], "run": run, "cut": THRESHOLD,
                                              "gap": PERCEIVED_GAP}).rowcount


def parent_agreement(conn, rooms: list[str] | None = None) -> dict[str, dict]:
    """How often the relations agree with the simulator's own parent receptacles.

    Over the objects at their default pose whose metadata parent (other than the floor) is in the
    room at its default pose too: the share that the relations put in or on that parent, overall
    and by the parent's category, and the share whose computed parent is it; for all such objects
    and for the pickupable ones (those questions count).
    """
    scope = "WHERE room_id = ANY(%(rooms)s)" if rooms is not None else ""
    placed = defaultdict(dict)
    for room, oid, placement, parent in conn.execute(
            f"SELECT room_id, object_id, placement, parent_id FROM keqa.scene_objects {scope}", {"rooms": rooms}):
        placed[room][oid] = (placement, parent)
    related = set(conn.execute(
        f"""SELECT room_id, subject_id, object_id FROM keqa.scene_relations
             {scope or "WHERE true"} AND relation IN ('in', 'on')""", {"rooms": rooms}).fetchall())
    counts = {group: (Counter(), Counter(), Counter()) for group in ("all", "pickupable")}
    for room, objects in placed.items():
        fp, _ = thor.parse_room_id(room)
        meta = thor.metadata_parents(fp)
        default = {o.object_id: o for o in thor.default_objects(fp)}
        for oid, (placement, parent) in objects.items():
            if placement != "default" or default[oid].category in thor.STRUCTURAL:
                continue
            for p in meta[oid]:
                if default[p].category in thor.STRUCTURAL or objects.get(p, ("gone",))[0] != "default":
                    continue
                for group in ("all", "pickupable") if default[oid].pickupable else ("all",):
                    totals, agreed, same = counts[group]
                    totals[default[p].category] += 1
                    agreed[default[p].category] += (room, oid, p) in related
                    same[default[p].category] += parent == p
    out = {}
    for group, (totals, agreed, same) in counts.items():
        n = sum(totals.values())
        out[group] = {"pairs": n,
                      "agreement": sum(agreed.values()) / n if n else None,
                      "same_parent": sum(same.values()) / n if n else None,
                      "by_parent": {c: (totals[c], agreed[c] / totals[c])
                                    for c in sorted(totals, key=lambda c: (-totals[c], c))}}
    return out
