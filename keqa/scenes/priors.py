"""Scene priors: how often objects of one category stand in a relation to objects of another,
counted over the training rooms only (test rooms must not leak into what plans assume).

count: the (object1, object2) pairs in that relation, over all training rooms; probability: the
share of the object1 category's objects in training rooms that have the relation to at least one
object of the object2 category.
"""

from __future__ import annotations

REFRESH = """
    INSERT INTO keqa.scene_priors (object1_category, relation, object2_category, count, probability)
    WITH objects AS (
        SELECT o.room_id, o.object_id, o.category
          FROM keqa.scene_objects o
          JOIN keqa.scene_rooms r ON r.room_id = o.room_id
          JOIN keqa.scene_layouts l ON l.layout_id = r.layout_id AND l.split = 'train'
          JOIN keqa.object_categories c ON c.category = o.category AND NOT c.structural),
    per_subject AS (
        SELECT a.category AS c1, rel.relation, b.category AS c2, count(*) AS pairs
          FROM keqa.scene_relations rel
          JOIN objects a ON a.room_id = rel.room_id AND a.object_id = rel.subject_id
          JOIN objects b ON b.room_id = rel.room_id AND b.object_id = rel.object_id
         GROUP BY a.category, rel.relation, b.category, rel.room_id, rel.subject_id),
    totals AS (SELECT category, count(*) AS n FROM objects GROUP BY category)
    SELECT s.c1, s.relation, s.c2, sum(s.pairs), count(*)::real / t.n
      FROM per_subject s JOIN totals t ON t.category = s.c1
     GROUP BY s.c1, s.relation, s.c2, t.n"""


def refresh(conn) -> int:
    """Replace keqa.scene_priors (in the caller's transaction); the number of rows written."""
    conn.execute("DELETE FROM keqa.scene_priors")
    return conn.execute(REFRESH).rowcount
