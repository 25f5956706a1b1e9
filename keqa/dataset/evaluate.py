"""The independent evaluator of question trees: the test oracle for the generated programs.

It answers a tree from a room's scene graph held in memory and the knowledge base's category
sets (worked out in Python, keqa.dataset.knowledge), sharing nothing with the SQL programs but
the ground-truth tables. Generation fails loudly wherever the two disagree.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass, field

from keqa.dataset.trees import Filter, Group, Knowledge, Question


@dataclass
class RoomGraph:
    room_id: str
    room_type: str
    split: str
    objects: dict[str, str]                          # object id -> category (no walls or floor)
    relations: set[tuple[str, str, str]]             # (subject id, relation, object id)
    by_category: dict[str, frozenset[str]] = field(init=False)
    _related: dict[tuple[str, str], frozenset[str]] = field(init=False)

    def __post_init__(self):
        groups = defaultdict(set)
        for oid, cat in self.objects.items():
            groups[cat].add(oid)
        self.by_category = {c: frozenset(ids) for c, ids in groups.items()}
        related = defaultdict(set)
        for s, rel, o in self.relations:
            if s in self.objects and o in self.objects:
                related[(rel, self.objects[o])].add(s)
        self._related = {k: frozenset(v) for k, v in related.items()}

    def related_to(self, relation: str, category: str) -> frozenset[str]:
        """The objects in ``relation`` to at least one object of ``category``."""
        return self._related.get((relation, category), frozenset())

    def count(self, category: str) -> int:
        return len(self.by_category.get(category, ()))

    def counts(self) -> dict[str, int]:
        """Objects per category: what a question's articles depend on ("the sink" of the one sink)."""
        return {c: len(ids) for c, ids in self.by_category.items()}


class Evaluator:
    def __init__(self, knowledge: dict[Knowledge, frozenset[str]]):
        self.knowledge = knowledge

    def filter_objects(self, f: Filter, room: RoomGraph) -> frozenset[str]:
        if f.head is None:
            ids = frozenset(room.objects)
        elif isinstance(f.head, str):
            ids = room.by_category.get(f.head, frozenset())
        else:
            ids = frozenset(o for c in self.knowledge[f.head] for o in room.by_category.get(c, ()))
        if f.relation:
            ids = ids & room.related_to(f.relation, f.target)
        return ids

    def group_objects(self, g: Group, room: RoomGraph) -> frozenset[str]:
        sets = [self.filter_objects(f, room) for f in g.filters]
        out = sets[0]
        for s in sets[1:]:
            out = out & s if g.connector == "and" else out | s
        return out

    def answer(self, q: Question, room: RoomGraph):
        """existence/comparing: bool; counting: int; enumerating: [(category, count)] by category."""
        sets = [self.group_objects(g, room) for g in q.groups]
        if q.qtype == "existence":
            return len(sets[0]) > 0
        if q.qtype == "counting":
            return len(sets[0])
        if q.qtype == "comparing":
            return len(sets[0]) > len(sets[1]) if q.comparator == "more" else len(sets[0]) < len(sets[1])
        return sorted(Counter(room.objects[o] for o in sets[0]).items())
