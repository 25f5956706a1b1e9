"""What perception told apart, frame by frame, and objects made from it (migration 0012).

A perception mode that tells instances apart (gt, noisy) numbers them per frame; those numbers are
not object ids and mean nothing from one frame to the next. Within a frame they say two things
voxels alone cannot: these voxels are one thing (a table top and its inside seen through a hole,
the two sides of a chair a table's edge cuts apart), and these two touching blocks of one
category are two things (a row of cabinets, two cell phones side by side).

Per frame, fusion keeps for each labelled voxel the instance whose points fell in it, unless two
instances of one category did (keqa.perception.fusion.segments_of; the voxel is then on their seam
and says nothing of which is which), and memory stores them with the frame (keqa.memory.store).
``associate`` then makes objects the way an online panoptic map does, frame after frame in
step order:

- A segment claims an existing object of its category when at least ``JOIN_SHARE`` of its voxels
  (and ``JOIN_MIN`` at least) belong to it already; within a frame an object goes to one segment
  at most (the one with most voxels in it): two segments of a frame are two objects.
- A segment that claims two or more objects shows they are one: they merge (fragments of a table).
- A segment that claims none starts a new object. Its voxels, and a claiming segment's voxels
  not yet owned, go to its object; a voxel owned already stays with its owner.
- At the end, objects of a category whose voxels touch (26-neighbours) merge, unless some frame
  saw them as two segments: pieces that no frame happened to see together become one, while
  neighbours seen side by side stay apart.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from keqa.perception.fusion import pack

JOIN_SHARE = 0.2
JOIN_MIN = 2


class Frame(NamedTuple):
    """What one frame segmented: its voxel keys, their segment numbers and category indices (into
    ``names``, the frame's category names); and which step of which agent it was."""

    keys: np.ndarray
    segment: np.ndarray
    category: np.ndarray
    names: list[str]
    step: int
    agent: int


def read(conn, room: str, run_id: int, after: dict[int, int] | None = None) -> list[Frame]:
    """The run's frames' segments, in step order (then agent); with ``after`` ({agent: step}), only
    those of later steps (an agent not in it: all its steps)."""
    last = [after.get(a, -1) for a in range(max(after, default=-1) + 1)] if after else []
    return [Frame(np.array(keys, dtype=np.int64), np.array(segment, dtype=np.int64), np.array(category, dtype=np.int64),
                  names, step, agent)
            for keys, segment, category, names, step, agent in conn.execute(
                "SELECT voxel_key, segment, category, categories, step, agent FROM keqa.memory_segments "
                "WHERE room_id = %s AND run_id = %s AND step > coalesce((%s::integer[])[agent + 1], -1) "
                "ORDER BY step, agent", (room, run_id, last))]


class _Owners:
    """Union-find over object numbers."""

    def __init__(self):
        self.parent: list[int] = []

    def new(self) -> int:
        self.parent.append(len(self.parent))
        return len(self.parent) - 1

    def find(self, a: int) -> int:
        root = a
        while self.parent[root] != root:
            root = self.parent[root]
        while self.parent[a] != root:
            self.parent[a], a = root, self.parent[a]
        return root

    def roots(self, numbers: np.ndarray) -> np.ndarray:
        """The root of each object number (-1, no object, stays -1)."""
        unique, inverse = np.unique(numbers, return_inverse=True)
        return np.array([self.find(int(o)) if o >= 0 else -1 for o in unique], dtype=np.int64)[inverse.ravel()]

    def union(self, a: int, b: int) -> int:
        a, b = self.find(a), self.find(b)
        if a != b:
            self.parent[max(a, b)] = min(a, b)
        return min(a, b)


def associate(voxel_keys: np.ndarray, voxel_category: np.ndarray, frames) -> np.ndarray:
    """Object number of each labelled voxel (-1: no segment ever held it alone), by the rules above.

    ``voxel_keys`` (V, 3) int and ``voxel_category`` (V,) names: the labelled, occupied voxels
    clustering works on; ``frames``: ``read``'s list."""
    n = len(voxel_keys)
    owner = np.full(n, -1, dtype=np.int64)
    if n == 0:
        return owner
    names = {c: i for i, c in enumerate(sorted(set(voxel_category)))}
    cat = np.array([names[c] for c in voxel_category], dtype=np.int64)
    packed = pack(np.asarray(voxel_keys))
    voxels = np.unique(packed)
    # (voxel, category) as one number: the voxel's rank among the labelled voxels, then the category
    combined = np.searchsorted(voxels, packed) * 4096 + cat
    order = np.argsort(combined)
    sorted_combined = combined[order]
    owners = _Owners()
    apart: set[tuple[int, int]] = set()
    for keys, segment, category, frame_names, *_ in frames:       # a Frame, or its first four fields
        fc = np.array([names.get(c, -1) for c in frame_names] + [-1], dtype=np.int64)[category]
        rank = np.minimum(np.searchsorted(voxels, keys), len(voxels) - 1)
        fc[voxels[rank] != keys] = -1                        # a voxel clustering does not have
        wanted = rank * 4096 + fc
        at = np.minimum(np.searchsorted(sorted_combined, wanted), n - 1)
        hit = (fc >= 0) & (sorted_combined[at] == wanted)
        rows, group_cat, group_seg = order[at[hit]], fc[hit], segment[hit]
        if not len(rows):
            continue
        group_key = group_cat * 65536 + group_seg
        by = np.argsort(group_key, kind="stable")
        bounds = np.flatnonzero(np.diff(group_key[by])) + 1
        groups = [(int(group_key[g[0]]), rows[g]) for g in np.split(by, bounds)]
        claims = []          # (votes, group, object)
        for gi, (_, members) in enumerate(groups):
            held = owner[members]
            held = held[held >= 0]
            if len(held):
                numbers, which = np.unique(held, return_inverse=True)     # find() once per object number
                roots = np.array([owners.find(int(o)) for o in numbers], dtype=np.int64)[which.ravel()]
                objs, votes = np.unique(roots, return_counts=True)
                need = max(JOIN_MIN, JOIN_SHARE * len(members))
                claims += [(int(v), gi, int(o)) for o, v in zip(objs, votes) if v >= need]
        taken: dict[int, int] = {}
        for votes, gi, obj in sorted(claims, key=lambda c: (-c[0], c[1], c[2])):
            taken.setdefault(obj, gi)
        primary: dict[int, int] = {}
        for obj, gi in sorted(taken.items(), key=lambda t: (t[1], t[0])):
            primary[gi] = owners.union(primary[gi], obj) if gi in primary else obj
        by_category: dict[int, set[int]] = {}
        for gi, (key, members) in enumerate(groups):
            obj = owners.find(primary[gi]) if gi in primary else owners.new()
            free = members[owner[members] < 0]
            owner[free] = obj
            by_category.setdefault(key // 65536, set()).add(obj)
        for objs in by_category.values():
            objs = sorted({owners.find(o) for o in objs})
            apart.update((a, b) for i, a in enumerate(objs) for b in objs[i + 1:])
    roots = owners.roots(owner)
    apart = {(owners.find(a), owners.find(b)) for a, b in apart}
    apart |= {(b, a) for a, b in apart}
    # Touching pieces that no frame saw apart are one object.
    pairs = cKDTree(np.asarray(voxel_keys)).query_pairs(r=1, p=np.inf, output_type="ndarray")
    pairs = pairs[(cat[pairs[:, 0]] == cat[pairs[:, 1]]) & (roots[pairs[:, 0]] >= 0) & (roots[pairs[:, 1]] >= 0)]
    a, b = roots[pairs[:, 0]], roots[pairs[:, 1]]
    for ra, rb in np.unique(np.column_stack([a, b])[a != b], axis=0).tolist():     # in order, each once
        ra, rb = owners.find(ra), owners.find(rb)
        if ra == rb or (ra, rb) in apart:
            continue
        merged = owners.union(ra, rb)
        other = rb if merged == ra else ra
        for x, y in [p for p in apart if other in p]:
            apart.add((merged if x == other else x, merged if y == other else y))
    return owners.roots(roots)
