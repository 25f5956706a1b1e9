"""Objects from what perception told apart (keqa.memory.segments), on small voxel blocks whose
answer is known by construction. The same code on real scans: tests/test_perception.py."""

from __future__ import annotations

import numpy as np

from keqa.memory.segments import associate
from keqa.perception.fusion import pack, segments_of


def _block(x0, x1, y=(0, 3), z=(0, 1)):
    return [(i, j, k) for i in range(x0, x1) for j in range(*y) for k in range(*z)]


def _frame(*parts):
    """A frame's segments: parts are (voxels, instance number), all of category 0 ('Cabinet')."""
    keys = np.concatenate([pack(np.array(v)) for v, _ in parts])
    segment = np.concatenate([np.full(len(v), s) for v, s in parts])
    return keys, segment, np.zeros(len(keys), dtype=np.int64), ["Cabinet"]


def _objects(voxels, frames):
    owner = associate(np.array(voxels), np.array(["Cabinet"] * len(voxels), dtype=object), frames)
    return {tuple(v): int(o) for v, o in zip(voxels, owner)}


def test_a_voxel_two_instances_of_a_category_share_is_left_out():
    keys = pack(np.array([(0, 0, 0), (0, 0, 0), (1, 0, 0), (1, 0, 0), (2, 0, 0)]))
    unique, rank = np.unique(keys, return_inverse=True)
    voxels, segment, category = segments_of(rank, unique, labels=np.array([3, 3, 3, 5, 3]),
                                            instances=np.array([1, 2, 1, 7, 1]))
    # voxel 0 held two instances of category 3: a seam; voxel 1 two categories: both kept
    assert sorted(zip(voxels.tolist(), category.tolist(), segment.tolist())) == sorted(
        [(int(pack(np.array([(1, 0, 0)]))[0]), 3, 1), (int(pack(np.array([(1, 0, 0)]))[0]), 5, 7),
         (int(pack(np.array([(2, 0, 0)]))[0]), 3, 1)])


def test_touching_neighbours_seen_apart_stay_two_objects():
    left, right = _block(0, 4), _block(4, 8)          # two cabinets side by side, touching
    frames = [_frame((left, 0), (right, 1)),           # a frame that sees both, as two instances
              _frame((left[:6], 3)), _frame((right, 0))]
    owner = _objects(left + right, frames)
    assert len({owner[v] for v in left}) == 1 and len({owner[v] for v in right}) == 1
    assert owner[left[0]] != owner[right[0]]


def test_pieces_one_frame_saw_as_one_instance_are_one_object():
    top, inside = _block(0, 6, y=(5, 6)), _block(1, 3, y=(0, 1))     # apart, nothing touching
    frames = [_frame((top, 0)), _frame((inside, 2)), _frame((top, 4), (inside, 4))]
    owner = _objects(top + inside, frames)
    assert len(set(owner.values())) == 1


def test_touching_pieces_no_frame_saw_apart_are_one_object():
    a, b = _block(0, 3), _block(3, 6)                  # each piece seen alone, never both at once
    owner = _objects(a + b, [_frame((a, 0)), _frame((b, 0))])
    assert len(set(owner.values())) == 1
    # and without any segment, no object: associate only places voxels segments held
    owner = associate(np.array(a), np.array(["Cabinet"] * len(a), dtype=object), [])
    assert (owner == -1).all()


def test_each_category_is_associated_as_if_it_were_alone():
    """Two categories in the same voxels, seen in the same frames: each one's objects are those it
    gives alone (keqa.memory.objects.Builder clusters again only the categories that changed)."""
    cabinets, drawers = _block(0, 4) + _block(4, 8), _block(2, 6)
    both = cabinets + drawers
    category = np.array(["Cabinet"] * len(cabinets) + ["Drawer"] * len(drawers), dtype=object)
    frame = lambda *parts: (np.concatenate([pack(np.array(v)) for v, _, _ in parts]),      # noqa: E731
                            np.concatenate([np.full(len(v), s) for v, s, _ in parts]),
                            np.concatenate([np.full(len(v), c) for v, _, c in parts]), ["Cabinet", "Drawer"])
    frames = [frame((_block(0, 4), 0, 0), (_block(4, 8), 1, 0), (drawers, 0, 1)),
              frame((_block(0, 4), 2, 0), (drawers[:6], 5, 1)), frame((_block(4, 8), 0, 0), (drawers[6:], 1, 1))]
    together = associate(np.array(both), category, frames)

    def groups(voxels, owner):
        out = {}
        for v, o in zip(voxels, owner):
            out.setdefault(int(o), set()).add(tuple(v))
        return sorted(map(sorted, out.values()))

    for name, voxels in (("Cabinet", cabinets), ("Drawer", drawers)):
        alone = associate(np.array(voxels), np.array([name] * len(voxels), dtype=object), frames)
        assert groups(voxels, together[category == name]) == groups(voxels, alone)
    assert len(groups(cabinets, together[category == "Cabinet"])) == 2
