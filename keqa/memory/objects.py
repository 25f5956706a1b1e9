"""Perceived objects from a run's voxels, and their relations.

A voxel is occupied by the rule of keqa.voxel_is_occupied (the view keqa.memory_voxels_occupied). It
belongs to every category that has at least ``MIN_SHARE`` of its accumulated score (a 5 cm voxel
often holds two objects: a phone and the table it lies on, a knob and the stove's front), unless
more than ``SEAM_SHARE`` of that category's observations in it lay on a seam between two
instances of the category (migration 0010): such voxels are left out, which cuts two drawers side
by side apart (their boxes stop at the last voxel before the seam: up to one voxel short there).

Which voxels make one object: where the perception told instances apart (gt, noisy), what each
frame segmented (migration 0012; keqa.memory.segments.associate joins what a frame saw as one and
keeps apart what a frame saw as two: on the 12 test rooms' gt scans object precision 0.917 ->
0.992 and recall 0.917 -> 0.964 against voxels alone). Otherwise (learned perception, and runs
made before 0012) occupied voxels of one category connect when within ``LINK`` voxels of each
other along every axis (1, the default, is the 26-neighbourhood: a shared face, edge or corner; 2
also bridges a one-voxel gap, which mends surfaces seen at grazing angles but merges neighbours
such as a row of vases, and measured worse). Each object of at least ``min_voxels`` voxels is an
object ``Category|pN`` (N numbered from 1 per category, in the order of the component's lowest
voxel key, so the same memory gives the same ids). Its box is the extent of the surface points
seen in its voxels (migration 0009 explains why not the voxel bounds; a voxel written before that
step contributes its bounds), its score the mean share of its voxels' scores that its category
has, and its voxel count the component's size.

MIN_SHARE 0.1 and MIN_VOXELS 1 were chosen on gt scans of six training rooms (variant 0 of
FloorPlans 1, 10, 201, 210, 301, 401; 120 questions), over MIN_SHARE 0.05 / 0.1 / 0.2 and
MIN_VOXELS 1 / 2 / 3: a lone voxel is a small object (a pen seen end on, a card) more often than a
fragment once segments join the pieces of an object (answers 84.2% against 80.8% with 2, object
precision 0.981 against 0.986, recall 0.899 against 0.893); MIN_SHARE changed recall by under 0.005.

Relations: keqa.scenes.relations.compute_perceived, the ground truth's query and predicates.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from keqa.memory import segments
from keqa.memory.store import Run
from keqa.perception.fusion import pack
from keqa.scenes import relations as relations_

MIN_SHARE = 0.1
SEAM_SHARE = 0.2
MIN_VOXELS = 1     # with segments a lone voxel is a small object more often than a fragment
# An object whose voxels give its category less than this share of their score on average is left
# out: what a false label painted in a frame or two over voxels that other frames saw as something
# else. 0.3 on the six training rooms: noisy answers 48.3% -> 64.2% (precision 0.50 -> 0.89), gt
# unchanged (84.2%); 0.4 cost gt 4 points.
MIN_SCORE = 0.3
MIN_VOXELS_ALONE = 2   # from voxels alone (no segments) it is a fragment more often: the earlier default
LINK = 1     # voxels: Chebyshev distance within which voxels of a category connect (1: 26-neighbourhood)

_LABELLED = """
    SELECT * FROM (
    SELECT l.i, l.j, l.k, l.category, l.score / sum(l.score) OVER (PARTITION BY l.i, l.j, l.k) AS share,
           l.seams > %(seam)s * l.observations AS seam,
           coalesce(l.x0, l.i * %(v)s), coalesce(l.y0, l.j * %(v)s), coalesce(l.z0, l.k * %(v)s),
           coalesce(l.x1, (l.i + 1) * %(v)s), coalesce(l.y1, (l.j + 1) * %(v)s), coalesce(l.z1, (l.k + 1) * %(v)s)
      FROM keqa.memory_voxel_labels_fused l
      JOIN keqa.memory_voxels_occupied v USING (room_id, run_id, i, j, k)
     WHERE l.room_id = %(room)s AND l.run_id = %(run)s
    ) s WHERE share >= %(share)s AND NOT seam ORDER BY i, j, k, category"""


def cluster(rows: list[tuple], min_voxels: int | None = None, link: int = LINK, frames=None) -> list[dict]:
    """Objects from (i, j, k, category, share, seam, x0, y0, z0, x1, y1, z1) rows of labelled voxels.

    With ``frames`` (keqa.memory.segments.read: what perception told apart, frame by frame), voxels
    join into objects as keqa.memory.segments.associate says; without (a perception that does not
    tell instances apart), voxels of a category within ``link`` of each other connect. Objects of
    fewer than ``min_voxels`` (default MIN_VOXELS, or MIN_VOXELS_ALONE without segments) are left out."""
    if not rows:
        return []
    if min_voxels is None:
        min_voxels = MIN_VOXELS if frames else MIN_VOXELS_ALONE
    keys = np.array([r[:3] for r in rows], dtype=np.int64)
    category = np.array([r[3] for r in rows], dtype=object)
    share = np.array([r[4] for r in rows], dtype=float)
    lo = np.array([r[6:9] for r in rows], dtype=float)
    hi = np.array([r[9:12] for r in rows], dtype=float)
    if frames:
        component = segments.associate(keys, category, frames)
    else:
        component = np.full(len(rows), -1, dtype=np.int64)
        for c in sorted(set(category)):
            members = np.flatnonzero(category == c)
            pairs = cKDTree(keys[members]).query_pairs(r=link, p=np.inf, output_type="ndarray")
            graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(members),) * 2)
            component[members] = connected_components(graph, directed=False)[1] + component.max() + 1
    objects = []
    found: dict[str, list] = {}
    packed = pack(keys)      # in the keys' order
    order = np.argsort(component, kind="stable")
    order = order[component[order] >= 0]
    for members in np.split(order, np.flatnonzero(np.diff(component[order])) + 1):
        if len(members) < min_voxels:
            continue
        first = int(packed[members].min())   # the lowest key (components are disjoint: no ties)
        found.setdefault(category[members[0]], []).append((first, members))
    for c in sorted(found):
        for number, (_, members) in enumerate(sorted(found[c], key=lambda f: f[0]), start=1):
            objects.append({"object_id": f"{c}|p{number}", "category": c,
                            "lo": lo[members].min(axis=0), "hi": hi[members].max(axis=0),
                            "score": float(share[members].mean()), "voxel_count": int(len(members))})
    return objects


def build(conn, run: Run, min_voxels: int | None = None, link: int = LINK,
          min_share: float = MIN_SHARE, seam_share: float = SEAM_SHARE, min_score: float = MIN_SCORE) -> dict:
    """Replace the run's perceived objects and relations with those its voxels give now."""
    return Builder(run, min_voxels, link, min_share, seam_share, min_score).build(conn)


class Builder:
    """A run's objects, built again and again as its frames come (the episode loop, before each decision),
    each time the same objects a whole build gives.

    The objects of a category depend on its labelled voxels and on what frames segmented of it alone
    (segments.associate never joins or parts two categories), so a category whose labelled voxels are
    as at the last build, and of which no frame since segmented anything, keeps its objects; only the
    others are clustered again. Frames' segments never change: each is read once."""

    def __init__(self, run: Run, min_voxels: int | None = None, link: int = LINK, min_share: float = MIN_SHARE,
                 seam_share: float = SEAM_SHARE, min_score: float = MIN_SCORE):
        self.run, self.min_voxels, self.link = run, min_voxels, link
        self.min_share, self.seam_share, self.min_score = min_share, seam_share, min_score
        self.frames: list[segments.Frame] = []
        self.rows: dict[str, list[tuple]] = {}        # per category, its labelled voxels at the last build
        self.objects: dict[str, list[dict]] = {}      # and its objects
        self.kept: list[str] = []                     # the categories the last build did not cluster again

    def build(self, conn, relations: bool = True) -> dict:
        """Replace the run's perceived objects with those its voxels give now, and their relations (or,
        without ``relations``, none: a caller that reads objects only)."""
        run = self.run
        with conn.transaction():
            # The run's rows all came since autovacuum last looked: on statistics that stale, the planner
            # joined labels to voxels by nested loops over millions of rows. Hash and merge joins are right
            # for any size of run, and in memory its sorts stay off the disk.
            conn.execute("SET LOCAL enable_nestloop = off")
            conn.execute("SET LOCAL work_mem = '64MB'")
            rows = conn.execute(_LABELLED, {"room": run.room_id, "run": run.run_id, "v": run.voxel,
                                            "share": self.min_share, "seam": self.seam_share}).fetchall()
            conn.execute("RESET enable_nestloop")      # the caller's transaction goes on as it was
            conn.execute("RESET work_mem")
        last: dict[int, int] = {}
        for f in self.frames:
            last[f.agent] = max(last.get(f.agent, -1), f.step)
        new = segments.read(conn, run.room_id, run.run_id, last)
        if new:
            self.frames = sorted(self.frames + new, key=lambda f: (f.step, f.agent))
        by_category: dict[str, list[tuple]] = {}
        for r in rows:
            by_category.setdefault(r[3], []).append(r)
        segmented = {f.names[c] for f in new for c in np.unique(f.category)}
        changed = sorted(c for c in set(by_category) | set(self.rows)
                         if c in segmented or by_category.get(c) != self.rows.get(c))
        self.kept = sorted(set(by_category) - set(changed))
        found: dict[str, list[dict]] = {c: [] for c in changed}
        for o in cluster([r for c in changed for r in by_category.get(c, [])], self.min_voxels, self.link,
                         self.frames):
            if o["score"] >= self.min_score:
                found[o["category"]].append(o)
        self.rows, self.objects = by_category, {c: o for c, o in (self.objects | found).items() if o}
        objects = [o for c in sorted(self.objects) for o in self.objects[c]]
        with conn.transaction():
            conn.execute("DELETE FROM keqa.perceived_objects WHERE room_id = %s AND run_id = %s",
                         (run.room_id, run.run_id))   # their relations go with them (ON DELETE CASCADE)
            with conn.cursor() as cur:
                cur.executemany(
                    "INSERT INTO keqa.perceived_objects (room_id, run_id, object_id, category, box, score, voxel_count) "
                    "VALUES (%s, %s, %s, %s, cube(%s::float8[], %s::float8[]), %s, %s)",
                    [(run.room_id, run.run_id, o["object_id"], o["category"], o["lo"].tolist(), o["hi"].tolist(),
                      o["score"], o["voxel_count"]) for o in objects])
            n_relations = relations_.compute_perceived(conn, run.room_id, run.run_id) if relations else 0
        return {"objects": len(objects), "relations": n_relations}
