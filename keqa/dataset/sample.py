"""Sampling syntax trees: the shared pools of candidate questions of each room type.

Following the paper, a question samples its type, the number of object filters (2-3 joined by
connectors in the Extension), objects from those possible in the room type (present or not),
whether to name each by a knowledge clause, and a scene relation. Each room type of each subset
gets one pool per question type; every room then evaluates a random ~300 of its type's pool, so
that one tree is asked in many rooms and balancing can give each the same answers equally often.
"""

from __future__ import annotations

import random

from keqa.dataset.rooms import RoomTypeVocabulary
from keqa.dataset.trees import QUESTION_TYPES, SCENE_RELATIONS, Filter, Group, Knowledge, Question

HEAD_KINDS = ("category", "knowledge", "any")
HEAD_WEIGHTS = (0.45, 0.35, 0.20)
RELATION_PROBABILITY = 0.5   # of a category or knowledge head
FROM_PRIORS = 0.6            # a relation drawn from where such objects are found in training rooms
BROAD = 3                    # categories a clause selects to head an Enumerating question


class TreeSampler:
    def __init__(self, vocabulary: RoomTypeVocabulary, clauses: dict[Knowledge, frozenset[str]], subset: str):
        self.vocabulary = vocabulary
        self.subset = subset
        frequency = dict(zip(vocabulary.categories, vocabulary.weights))
        # Common objects first: a clause weighs as much as the room type's objects it selects.
        self.clauses = sorted(clauses, key=Knowledge.key)
        self.clause_weights = [sum(frequency.get(c, 0) for c in clauses[k]) for k in self.clauses]
        self.selects = clauses
        # What an Enumerating question lists must not be told by its words: its head may be of
        # several types (a clause of 3 or more, or any object), never one category.
        self.broad = [k for k in self.clauses if len(clauses[k]) >= BROAD]
        self.broad_weights = [sum(frequency.get(c, 0) for c in clauses[k]) for k in self.broad]

    def _relation(self, rng: random.Random, head) -> tuple[str, str]:
        heads = [head] if isinstance(head, str) else sorted(self.selects[head]) if head else []
        seen = [p for h in heads for p in self.vocabulary.priors.get(h, [])]
        if seen and rng.random() < FROM_PRIORS:
            relation, target, _ = rng.choices(seen, [p for _, _, p in seen])[0]
            return relation, target
        choices = [r for r in SCENE_RELATIONS if [t for t in self.vocabulary.targets[r] if t != head]]
        relation = rng.choice(choices)
        return relation, rng.choice([t for t in self.vocabulary.targets[relation] if t != head])

    def filter(self, rng: random.Random, kinds=HEAD_KINDS, weights=HEAD_WEIGHTS, broad: bool = False) -> Filter:
        kind = rng.choices(kinds, weights)[0]
        if kind == "any":
            return Filter(None, *self._relation(rng, None))
        if kind == "category":
            head = rng.choices(self.vocabulary.categories, self.vocabulary.weights)[0]
        elif broad:
            head = rng.choices(self.broad, self.broad_weights)[0]
        else:
            head = rng.choices(self.clauses, self.clause_weights)[0]
        if rng.random() < RELATION_PROBABILITY:
            return Filter(head, *self._relation(rng, head))
        return Filter(head)

    def possible(self, group: Group) -> frozenset[str]:
        """The categories a group's heads can select (whatever the relations and the room)."""
        sets = [frozenset(self.vocabulary.categories) if f.head is None
                else frozenset((f.head,)) if isinstance(f.head, str) else self.selects[f.head]
                for f in group.filters]
        union = group.connector == "or"
        return frozenset().union(*sets) if union else frozenset.intersection(*sets)

    def group(self, rng: random.Random, listing: bool = False) -> Group:
        """A group of filters. What an Enumerating question lists (``listing``) must not be told by
        its words: its filters never name a category, their clauses are broad, and together
        they can select at least ``BROAD`` categories."""
        # A room type whose clauses are all narrow lists what lies somewhere ("objects on the bed").
        broad = (("knowledge", "any"), (0.6, 0.4)) if self.broad else (("any",), (1.0,))
        if self.subset == "keqa":
            return Group((self.filter(rng, *broad, broad=True) if listing else self.filter(rng),))
        while True:
            n = rng.choice((2, 3))
            connector = rng.choice(("and", "or"))
            if listing:
                filters = [self.filter(rng, *broad, broad=True) for _ in range(n)]
            elif connector == "or":
                filters = [self.filter(rng) for _ in range(n)]
            else:  # the intersection names at most one category, its first head
                filters = [self.filter(rng)] + [self.filter(rng, *broad) for _ in range(n - 1)]
            group = Group(tuple(filters), connector)
            if len({f.key() for f in filters}) == n and (not listing or len(self.possible(group)) >= BROAD):
                return group

    def question(self, rng: random.Random, qtype: str) -> Question:
        if qtype == "comparing":
            a, b = self.group(rng), self.group(rng)
            while b.key() == a.key():
                b = self.group(rng)
            return Question(qtype, (a, b), rng.choice(("more", "less")))
        return Question(qtype, (self.group(rng, listing=qtype == "enumerating"),))

    def pool(self, seed: str, qtype: str, size: int) -> list[Question]:
        """``size`` distinct trees, the same for the same seed."""
        assert qtype in QUESTION_TYPES
        rng = random.Random(seed)
        trees: dict[str, Question] = {}
        attempts = 0
        while len(trees) < size and attempts < size * 20:
            q = self.question(rng, qtype)
            trees.setdefault(q.key(), q)
            attempts += 1
        return list(trees.values())
