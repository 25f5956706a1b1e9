"""Balancing, as the paper does it and one step finer.

Each question has a tag (its type, filters per group and answer: COUNTING_1_3) and a sub-tag
(the tag and its language features: COMPARE_less_1_1_No_near_above). The paper cuts the pool so
that every sub-tag has a uniform answer distribution, then samples to exact per-tag counts. Here
the answers are made uniform per *tree*: each chosen question (its meaning, whatever words say it)
is asked equally often with every answer of its type, in different rooms. That makes every
sub-tag, every tag and every type uniform too, and leaves nothing in the words that tells the
answer. The rooms are then filled exactly (10 questions each) by a maximum flow:

    source --10--> room --4--> (room, type) --1--> (tree, answer) --copies--> sink

where a room links to (tree, answer) if that tree has that answer in that room.
"""

from __future__ import annotations

import random
from collections import defaultdict

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_flow

from keqa.dataset.trees import QUESTION_TYPES
from keqa.errors import KeqaError

ANSWER_CLASSES = {"existence": ("Yes", "No"), "counting": ("0", "1", "2", "3", "4"),
                  "comparing": ("Yes", "No"), "enumerating": ("1", "2", "3", "4")}
PER_TYPE_IN_A_ROOM = 4


def targets(rooms: int, per_room: int) -> dict[str, int]:
    """Questions of each answer of each type (the paper: 25% per type, answers uniform)."""
    total = rooms * per_room
    per_type = {t: total // 4 + (1 if i < total % 4 else 0) for i, t in enumerate(QUESTION_TYPES)}
    return {t: per_type[t] // len(ANSWER_CLASSES[t]) for t in QUESTION_TYPES}


def select(candidates: list[dict[int, str]], tree_types: list[str], per_room: int, seed: str) -> list[list[int]]:
    """Choose the trees of every room: ``candidates[r]`` maps tree id -> answer class in room r.

    Returns, per room, the chosen tree ids. Every chosen tree has each answer of its type equally
    often; each type has exactly ``targets()`` questions per answer.
    """
    rng = random.Random(seed)
    n_rooms = len(candidates)
    want = targets(n_rooms, per_room)
    rooms_with: dict[tuple[int, str], list[int]] = defaultdict(list)
    for r, cands in enumerate(candidates):
        for tree, cls in cands.items():
            rooms_with[(tree, cls)].append(r)
    complete: dict[str, list[int]] = defaultdict(list)
    for tree in sorted({t for t, _ in rooms_with}):
        qtype = tree_types[tree]
        if all((tree, c) in rooms_with for c in ANSWER_CLASSES[qtype]):
            complete[qtype].append(tree)
    limit = {tree: min(len(rooms_with[(tree, c)]) for c in ANSWER_CLASSES[tree_types[tree]])
             for trees in complete.values() for tree in trees}

    copies: dict[int, int] = {}
    for qtype in QUESTION_TYPES:
        trees = complete[qtype]
        rng.shuffle(trees)
        if sum(limit[t] for t in trees) < want[qtype]:
            raise KeqaError(f"cannot balance {qtype} questions: {sum(limit[t] for t in trees)} complete "
                            f"answer sets for {want[qtype]} needed",
                            hint="generate from more rooms, or with larger candidate pools")
        copies.update(_spread(trees, limit, want[qtype]))

    for _ in range(30):
        chosen, short = _fill_rooms(candidates, tree_types, rooms_with, copies, per_room, rng)
        if not short:
            return chosen
        for tree, missing in short.items():
            copies[tree] -= missing
            limit[tree] = copies[tree]  # this tree cannot hold more in these rooms
        for qtype in QUESTION_TYPES:
            lacking = want[qtype] - sum(copies.get(t, 0) for t in complete[qtype])
            spare = [t for t in complete[qtype] if copies.get(t, 0) < limit[t]]
            rng.shuffle(spare)
            spare.sort(key=lambda t: copies.get(t, 0))
            for tree in spare:
                if lacking == 0:
                    break
                copies[tree] = copies.get(tree, 0) + 1
                lacking -= 1
            if lacking:
                raise KeqaError(f"cannot balance {qtype} questions over these rooms ({lacking} short)",
                                hint="generate from more rooms, or with larger candidate pools")
    raise KeqaError("balancing did not converge", hint="generate from more rooms")


def _spread(trees: list[int], limit: dict[int, int], total: int) -> dict[int, int]:
    """Copies per tree summing to ``total``, as even as the limits allow (many trees, few copies each)."""
    copies = dict.fromkeys(trees, 0)
    left, cap = total, 0
    while left:
        cap += 1
        for t in trees:
            if left and copies[t] < min(cap, limit[t]):
                copies[t] += 1
                left -= 1
    return copies


def _fill_rooms(candidates, tree_types, rooms_with, copies, per_room, rng):
    n_rooms = len(candidates)
    cells = [(tree, cls) for tree in sorted(copies) if copies[tree] for cls in ANSWER_CLASSES[tree_types[tree]]]
    rng.shuffle(cells)  # which cells a room fills first, so rooms get varied questions
    cell_index = {cell: i for i, cell in enumerate(cells)}
    type_index = {t: i for i, t in enumerate(QUESTION_TYPES)}
    source, first_type, first_cell = 0, 1 + n_rooms, 1 + 5 * n_rooms
    sink = first_cell + len(cells)
    rows, cols, caps = [], [], []

    def edge(a, b, c):
        rows.append(a)
        cols.append(b)
        caps.append(c)

    for r in range(n_rooms):
        edge(source, 1 + r, per_room)
        for t in range(4):
            edge(1 + r, first_type + 4 * r + t, PER_TYPE_IN_A_ROOM)
    for (tree, cls), i in cell_index.items():
        for r in rooms_with[(tree, cls)]:
            edge(first_type + 4 * r + type_index[tree_types[tree]], first_cell + i, 1)
        edge(first_cell + i, sink, copies[tree])
    graph = csr_matrix((np.array(caps, dtype=np.int32), (np.array(rows), np.array(cols))),
                       shape=(sink + 1, sink + 1))
    flow = maximum_flow(graph, source, sink, method="dinic").flow.tocoo()

    chosen: list[list[int]] = [[] for _ in range(n_rooms)]
    filled: dict[tuple[int, str], int] = defaultdict(int)
    for a, b, f in zip(flow.row, flow.col, flow.data):
        if f > 0 and first_type <= a < first_cell and first_cell <= b < sink:
            tree, cls = cells[b - first_cell]
            chosen[(a - first_type) // 4].append(tree)
            filled[(tree, cls)] += 1
    short = {}
    for tree, cls in cells:
        missing = copies[tree] - filled[(tree, cls)]
        if missing:
            short[tree] = max(short.get(tree, 0), missing)
    return [sorted(c) for c in chosen], short
