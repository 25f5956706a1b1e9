"""What the loaded rooms hold: counts, and the distribution of the counting answers they make.

K-EQA's counting questions ask how many objects of a category a room has (or how many stand in a
relation to an object); their answers 0-4 must all arise from the rooms themselves.
"""

from __future__ import annotations

from collections import Counter, defaultdict


def summary(conn) -> dict[str, dict]:
    def grouped(query: str) -> dict:
        return dict(conn.execute(query).fetchall())

    return {
        "layouts by split": grouped("SELECT split, count(*) FROM keqa.scene_layouts GROUP BY 1 ORDER BY 1"),
        "rooms by split": grouped("""SELECT l.split, count(*) FROM keqa.scene_rooms r
                                       JOIN keqa.scene_layouts l USING (layout_id) GROUP BY 1 ORDER BY 1"""),
        "objects by placement": grouped("SELECT placement, count(*) FROM keqa.scene_objects GROUP BY 1 ORDER BY 1"),
        "relations": grouped("SELECT relation, count(*) FROM keqa.scene_relations GROUP BY 1 ORDER BY 2 DESC"),
    }


def count_distribution(conn, rooms: list[str] | None = None) -> dict[str, dict[str, Counter]]:
    """{room type: {pickupable category the room type has: Counter(count in a room -> rooms)}}."""
    out: dict[str, dict[str, Counter]] = defaultdict(lambda: defaultdict(Counter))
    for room_type, category, n, k in conn.execute("""
            WITH pickupable AS (SELECT DISTINCT category FROM keqa.scene_objects WHERE pickupable)
            SELECT room_type, category, n, count(*) FROM (
                SELECT l.room_type, t.category, r.room_id,
                       (SELECT count(*) FROM keqa.scene_objects o
                         WHERE o.room_id = r.room_id AND o.category = t.category) AS n
                  FROM keqa.scene_rooms r
                  JOIN keqa.scene_layouts l USING (layout_id)
                  JOIN keqa.category_room_types t ON t.room_type = l.room_type
                 WHERE t.category IN (SELECT category FROM pickupable)
                   AND (%(rooms)s::text[] IS NULL OR r.room_id = ANY(%(rooms)s))) c
             GROUP BY 1, 2, 3""", {"rooms": rooms}):
        out[room_type][category][n] = k
    return out


def related_count_distribution(conn) -> dict[str, Counter]:
    """{relation: Counter(n -> cases)}: over (room, category, object) with n >= 1 objects of the
    category that are in, on or near the object ("how many apples are on the counter")."""
    out: dict[str, Counter] = defaultdict(Counter)
    for relation, n, k in conn.execute("""
            SELECT relation, n, count(*) FROM (
                SELECT r.relation, count(*) AS n
                  FROM keqa.scene_relations r
                  JOIN keqa.scene_objects a ON a.room_id = r.room_id AND a.object_id = r.subject_id
                 WHERE r.relation IN ('in', 'on', 'near') AND a.pickupable
                 GROUP BY r.room_id, r.relation, r.object_id, a.category) c
             GROUP BY 1, 2"""):
        out[relation][n] = k
    return out
