"""Monte Carlo tree search over viewpoint sequences (Tan et al.): which position to go to next so that
every cell the planner wants seen is seen by the shortest path.

A state is where the agent stands, the cells seen so far and the path walked. An action goes to a
candidate position and takes its views (turning is free; walking is the path on the reachable grid).
A rollout goes on from a leaf, picking by gain per metre with seeded randomness, until no position
gains ``min_gain`` cells; its value is the paper's 1 - (l - l_min) / (l_max - l_min) over the simulated
path lengths l of this search. Selection is UCT; the answer is the root's most visited child. The
number of iterations is fixed (not timed), so the same seed gives the same choice.
"""

from __future__ import annotations

import math

import numpy as np

ITERATIONS = 200
WIDTH = 6            # children per node: the positions of best gain per metre
EXPLORE = 0.7        # UCT's exploration constant (values are in 0..1)
GREEDY = 0.6         # a rollout step takes the best gain per metre with this probability, else one of the next 3
MAX_DEPTH = 40
GRID = 0.25


def packed(sets: list[np.ndarray], universe: np.ndarray) -> np.ndarray:
    """Per position, its cells (flat indices) as bits over ``universe`` (sorted flat indices): (P, W) uint64."""
    bits = np.zeros((len(sets), len(universe)), dtype=bool)
    for p, s in enumerate(sets):
        bits[p, np.searchsorted(universe, s)] = True
    pad = (-len(universe)) % 64
    bits = np.pad(bits, ((0, 0), (0, pad)))
    return np.packbits(bits, axis=1, bitorder="little").view(np.uint64).reshape(len(sets), -1)


class _Node:
    __slots__ = ("position", "covered", "length", "children", "visits", "total")

    def __init__(self, position: int, covered: np.ndarray, length: float):
        self.position, self.covered, self.length = position, covered, length
        self.children: list[_Node] | None = None
        self.visits, self.total = 0, 0.0


class Search:
    def __init__(self, sets: np.ndarray, metres_from_start: np.ndarray, metres: np.ndarray, min_gain: int,
                 rng: np.random.Generator):
        self.sets, self.start, self.metres = sets, metres_from_start, metres
        self.min_gain, self.rng = min_gain, rng
        self.l_min, self.l_max = math.inf, -math.inf

    def _gains(self, covered: np.ndarray) -> np.ndarray:
        return np.bitwise_count(self.sets & ~covered).sum(axis=1)

    def _distance(self, position: int) -> np.ndarray:
        return self.start if position < 0 else self.metres[position]

    def _ranked(self, node: _Node) -> tuple[np.ndarray, np.ndarray]:
        gain = self._gains(node.covered)
        ok = np.flatnonzero(gain >= self.min_gain)
        score = gain[ok] / (self._distance(node.position)[ok] + GRID)
        order = np.lexsort((ok, -score))
        return ok[order], gain

    def _expand(self, node: _Node) -> None:
        ranked, _ = self._ranked(node)
        d = self._distance(node.position)
        node.children = [_Node(int(p), node.covered | self.sets[p], node.length + float(d[p])) for p in ranked[:WIDTH]]

    def _rollout(self, node: _Node) -> float:
        covered, position, length = node.covered, node.position, node.length
        for _ in range(MAX_DEPTH):
            ranked, _ = self._ranked(_Node(position, covered, length))
            if not len(ranked):
                break
            pick = ranked[0] if len(ranked) == 1 or self.rng.random() < GREEDY else \
                ranked[self.rng.integers(0, min(3, len(ranked)))]
            length += float(self._distance(position)[pick])
            covered, position = covered | self.sets[pick], int(pick)
        return length

    def _value(self, node: _Node) -> float:
        mean = node.total / node.visits
        if self.l_max <= self.l_min:
            return 1.0
        return 1.0 - (mean - self.l_min) / (self.l_max - self.l_min)

    def run(self, iterations: int = ITERATIONS) -> int | None:
        """The position to go to next, or None where none gains min_gain cells."""
        root = _Node(-1, np.zeros(self.sets.shape[1], dtype=np.uint64), 0.0)
        self._expand(root)
        if not root.children:
            return None
        if len(root.children) == 1:
            return root.children[0].position
        for _ in range(iterations):
            node, path = root, [root]
            while True:
                if node.children is None:
                    self._expand(node)
                if not node.children:
                    break
                fresh = [c for c in node.children if c.visits == 0]
                if fresh:
                    node = fresh[0]
                    path.append(node)
                    break
                log_n = math.log(node.visits)
                node = max(node.children, key=lambda c: self._value(c) + EXPLORE * math.sqrt(log_n / c.visits))
                path.append(node)
            length = self._rollout(node)
            self.l_min, self.l_max = min(self.l_min, length), max(self.l_max, length)
            for n in path:
                n.visits += 1
                n.total += length
        best = max(root.children, key=lambda c: (c.visits, self._value(c), -c.position))
        return best.position
