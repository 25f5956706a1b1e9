"""Balancing, as the paper does it and one step finer.

Each question has a tag (its type, filters per group and answer: COUNTING_1_3) and a sub-tag
(the tag and its language features: COMPARE_less_1_1_No_near_above). The paper cuts the pool so
that every sub-tag has a uniform answer distribution, then samples to exact per-tag counts. Here
the answers are made uniform per *tree*: each chosen question (its meaning, whatever words say it)
is asked equally often with every answer of its type, in different rooms. That makes every
sub-tag, every tag and every type uniform too, and leaves nothing in the words that tells the
answer. The rooms are then filled exactly (10 questions each) by a maximum flow:

    source --10--> room --4--> (room, type) --1--> (tree, answer) --copies--> sink

where a room links to (tree, answer) if that tree has that answer in that room. Where too few
rooms ask each tree (a handful of rooms, not the full 6,000), the unit of balancing falls back to
the paper's: the sub-tag's language features.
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


def select(candidates: list[list[tuple[int, str, int]]], unit_types: dict[int, str], per_room: int,
           seed: str) -> list[list[int]]:
    """Choose the questions of every room.

    ``candidates[r]`` lists room r's (unit, answer class, tree): the unit is what balancing makes
    uniform, a tree itself, or a sub-tag's language signature when too few rooms ask each tree.
    Returns, per room, the chosen tree ids. Every chosen unit has each answer of its type equally
    often, and each type has exactly ``targets()`` questions per answer.
    """
    rng = random.Random(seed)
    want = targets(len(candidates), per_room)
    rooms_with: dict[tuple[int, str], list[int]] = defaultdict(list)
    tree_of: dict[tuple[int, int, str], int] = {}
    for r, cands in enumerate(candidates):
        for unit, cls, tree in cands:
            if (r, unit, cls) not in tree_of:  # a room asks one question per (unit, answer)
                tree_of[(r, unit, cls)] = tree
                rooms_with[(unit, cls)].append(r)
    complete: dict[str, list[int]] = defaultdict(list)
    for unit in sorted({u for u, _ in rooms_with}):
        if all((unit, c) in rooms_with for c in ANSWER_CLASSES[unit_types[unit]]):
            complete[unit_types[unit]].append(unit)
    limit = {u: min(len(rooms_with[(u, c)]) for c in ANSWER_CLASSES[unit_types[u]])
             for units in complete.values() for u in units}

    copies: dict[int, int] = {}
    for qtype in QUESTION_TYPES:
        units = complete[qtype]
        rng.shuffle(units)
        if sum(limit[u] for u in units) < want[qtype]:
            raise KeqaError(f"cannot balance {qtype} questions: {sum(limit[u] for u in units)} complete "
                            f"answer sets for {want[qtype]} needed",
                            hint="generate from more rooms, or with larger candidate pools")
        copies.update(_spread(units, limit, want[qtype]))

    for _ in range(30):
        chosen, short = _fill_rooms(len(candidates), unit_types, rooms_with, copies, per_room, rng)
        if not short:
            return [sorted(tree_of[(r, u, c)] for u, c in cells) for r, cells in enumerate(chosen)]
        for unit, missing in short.items():
            copies[unit] -= missing
            limit[unit] = copies[unit]  # this unit cannot hold more in these rooms
        for qtype in QUESTION_TYPES:
            lacking = want[qtype] - sum(copies.get(u, 0) for u in complete[qtype])
            spare = [u for u in complete[qtype] if copies.get(u, 0) < limit[u]]
            rng.shuffle(spare)
            spare.sort(key=lambda u: copies.get(u, 0))
            for unit in spare:
                if lacking == 0:
                    break
                copies[unit] = copies.get(unit, 0) + 1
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


def _fill_rooms(n_rooms, unit_types, rooms_with, copies, per_room, rng):
    cells = [(u, cls) for u in sorted(copies) if copies[u] for cls in ANSWER_CLASSES[unit_types[u]]]
    rng.shuffle(cells)  # which cells a room fills first, so rooms get varied questions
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
    for i, (unit, cls) in enumerate(cells):
        for r in rooms_with[(unit, cls)]:
            edge(first_type + 4 * r + type_index[unit_types[unit]], first_cell + i, 1)
        edge(first_cell + i, sink, copies[unit])
    graph = csr_matrix((np.array(caps, dtype=np.int32), (np.array(rows), np.array(cols))),
                       shape=(sink + 1, sink + 1))
    flow = maximum_flow(graph, source, sink, method="dinic").flow.tocoo()

    chosen: list[list[tuple[int, str]]] = [[] for _ in range(n_rooms)]
    filled: dict[tuple[int, str], int] = defaultdict(int)
    for a, b, f in zip(flow.row, flow.col, flow.data):
        if f > 0 and first_type <= a < first_cell and first_cell <= b < sink:
            cell = cells[b - first_cell]
            chosen[(a - first_type) // 4].append(cell)
            filled[cell] += 1
    short = {}
    for unit, cls in cells:
        missing = copies[unit] - filled[(unit, cls)]
        if missing:
            short[unit] = max(short.get(unit, 0), missing)
    return chosen, short
