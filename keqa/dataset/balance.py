"""Balancing, as the paper does it and one step finer.

Each question has a tag (its type, filters per group and answer: COUNTING_1_3) and a sub-tag
(the tag and its language features: COMPARE_less_1_1_No_near_above). The paper cuts the pool so
that every sub-tag has a uniform answer distribution, then samples to exact per-tag counts. Here
the answers are made uniform per *tree*: each chosen question (its meaning, whatever words say it)
is asked equally often with every answer of its type, in different rooms. That makes every
sub-tag, every tag and every type uniform too, and leaves nothing in the words that tells the
answer. Where too few rooms ask each tree (a handful of rooms, not the full 6,000), the unit of
balancing falls back to the paper's: the sub-tag's language features.

Trees belong to a room type (they name objects possible there), so first a small integer program
shares each type's questions among the room types, exactly filling each room type's rooms; then,
per room type, a maximum flow fills every room with 10 questions:

    source --10--> room --6--> (room, type) --1--> (unit, answer) --copies--> sink

where a room links to (unit, answer) if it has a question of that unit with that answer.
"""

from __future__ import annotations

import random
from collections import defaultdict

import numpy as np
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_flow

from keqa.dataset.trees import QUESTION_TYPES
from keqa.errors import KeqaError

ANSWER_CLASSES = {"existence": ("Yes", "No"), "counting": ("0", "1", "2", "3", "4"),
                  "comparing": ("Yes", "No"), "enumerating": ("1", "2", "3", "4")}
PER_TYPE_IN_A_ROOM = 6
REPAIR_ROUNDS = 30


def targets(rooms: int, per_room: int) -> dict[str, int]:
    """Questions of each answer of each type (the paper: 25% per type, answers uniform)."""
    total = rooms * per_room
    per_type = {t: total // 4 + (1 if i < total % 4 else 0) for i, t in enumerate(QUESTION_TYPES)}
    return {t: per_type[t] // len(ANSWER_CLASSES[t]) for t in QUESTION_TYPES}


def _cannot(what: str) -> KeqaError:
    return KeqaError(f"cannot balance {what}", hint="generate from more rooms, or with larger candidate pools")


def select(candidates: list[list[tuple[int, str, int]]], unit_types: dict[int, str], unit_groups: dict[int, str],
           room_groups: list[str], per_room: int, seed: str, unit_features: dict[int, str] | None = None,
           mix: dict[str, dict[str, float]] | None = None) -> list[list[int]]:
    """Choose the questions of every room.

    ``candidates[r]`` lists room r's (unit, answer class, tree); ``unit_types`` and ``unit_groups``
    give a unit's question type and room type, ``room_groups`` each room's room type. Returns, per
    room, the chosen tree ids: every chosen unit has each answer of its type equally often, and
    each type has exactly ``targets()`` questions per answer.

    ``unit_features`` names each unit's language features (relations, knowledge clauses,
    connectors, filters: ``features()``) and ``mix`` the share of each per room type and question
    type ("kitchen/counting"): the copies of a room type's units are shared out over the features
    in that mix as far as the units allow, so that two splits balanced to one mix say their
    questions alike.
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
    complete: dict[tuple[str, str], list[int]] = defaultdict(list)
    limit: dict[int, int] = {}
    for unit in sorted({u for u, _ in rooms_with}):
        classes = ANSWER_CLASSES[unit_types[unit]]
        if all((unit, c) in rooms_with for c in classes):
            complete[(unit_groups[unit], unit_types[unit])].append(unit)
            limit[unit] = min(len(rooms_with[(unit, c)]) for c in classes)

    groups = sorted(set(room_groups))
    supply = {g: per_room * room_groups.count(g) for g in groups}
    share = _allocate(want, supply, {k: sum(limit[u] for u in units) for k, units in complete.items()})

    copies: dict[int, int] = {}
    for (g, qtype), n in share.items():
        units = complete[(g, qtype)]
        # Units that many rooms can answer every way first: room filling has the most freedom
        # with them. Ties in a seeded random order.
        rng.shuffle(units)
        units.sort(key=lambda u: -limit[u])
        if unit_features is None or mix is None:
            copies.update(_spread(units, limit, n))
            continue
        classes: dict[str, list[int]] = defaultdict(list)
        for u in units:
            classes[unit_features[u]].append(u)
        quota = _quotas({k: sum(limit[u] for u in us) for k, us in classes.items()}, mix.get(f"{g}/{qtype}", {}), n)
        for feature, members in sorted(classes.items()):
            if quota.get(feature):
                copies.update(_spread(members, limit, quota[feature]))

    chosen: list[list[int]] = [[] for _ in candidates]
    for g in groups:
        rooms = [r for r, rg in enumerate(room_groups) if rg == g]
        for r, cells in _fill_group(rooms, g, complete, unit_types, rooms_with, copies, limit, per_room, rng,
                                    unit_features).items():
            chosen[r] = sorted(tree_of[(r, u, c)] for u, c in cells)
    return chosen


def _allocate(want: dict[str, int], supply: dict[str, int], available: dict[tuple[str, str], int]):
    """Copies per (room type, question type): each type's total exact, no room type over its rooms'
    capacity, as close to proportional as integers allow (a tiny integer program)."""
    groups, types = sorted(supply), list(QUESTION_TYPES)
    keys = [(g, q) for g in groups for q in types]
    n = len(keys)
    total = sum(supply.values())
    nominal = np.array([want[q] * supply[g] / total for g, q in keys])
    size = np.array([len(ANSWER_CLASSES[q]) for _, q in keys], dtype=float)
    # variables: x (copies) then d (distance from nominal); minimise sum(d)
    c = np.concatenate([np.zeros(n), np.ones(n)])
    rows, lo, hi = [], [], []
    for q in types:  # each type's total, exactly
        rows.append([1.0 if k[1] == q else 0.0 for k in keys] + [0.0] * n)
        lo.append(want[q])
        hi.append(want[q])
    for g in groups:  # each room type's rooms, at most full
        rows.append([size[i] if k[0] == g else 0.0 for i, k in enumerate(keys)] + [0.0] * n)
        lo.append(0)
        hi.append(supply[g])
    eye = np.eye(n)
    rows += list(np.hstack([eye, -eye]))       # x - d <= nominal
    lo += [-np.inf] * n
    hi += list(nominal)
    rows += list(np.hstack([-eye, -eye]))      # -x - d <= -nominal
    lo += [-np.inf] * n
    hi += list(-nominal)
    upper = np.concatenate([[available.get(k, 0) for k in keys], np.full(n, np.inf)])
    result = milp(c, constraints=LinearConstraint(np.array(rows), lo, hi),
                  integrality=np.concatenate([np.ones(n), np.zeros(n)]), bounds=Bounds(0, upper))
    if not result.success:
        raise _cannot("the question types over the room types of these rooms")
    return {k: int(round(x)) for k, x in zip(keys, result.x[:n]) if round(x) > 0}


def _quotas(capacity: dict[str, int], mix: dict[str, float], total: int) -> dict[str, int]:
    """``total`` copies over feature classes in the proportions of ``mix``, none over its capacity;
    what a class cannot take goes to the others in the mix, then to classes outside it."""
    quota = dict.fromkeys(capacity, 0)
    left = total
    for active in ({k for k in capacity if mix.get(k, 0) > 0}, set(capacity)):
        while left:
            open_ = sorted(k for k in active if quota[k] < capacity[k])
            if not open_:
                break
            weight = {k: mix.get(k, 0) or 1.0 for k in open_}
            scale = left / sum(weight.values())
            give = {k: min(int(weight[k] * scale), capacity[k] - quota[k]) for k in open_}
            if not any(give.values()):   # fewer copies left than classes: largest remainders first
                k = max(open_, key=lambda k: (weight[k] * scale - int(weight[k] * scale), k))
                give = {k: 1}
            for k, g in give.items():
                quota[k] += g
                left -= g
    if left:
        raise _cannot(f"{total} questions over the features' capacity {sum(capacity.values())}")
    return quota


def features(question) -> str:
    """What the split-shift figures compare: whether a question has a scene relation and a knowledge
    clause, its connectors, and its filters per group ("rel|kg|or|2")."""
    filters = list(question.filters())
    return "|".join((
        "rel" if any(f.relation for f in filters) else "norel",
        "kg" if any(f.head_kind == "knowledge" for f in filters) else "nokg",
        "+".join(sorted({g.connector for g in question.groups if g.connector})) or "single",
        str(max(len(g.filters) for g in question.groups))))


def mix_of(questions) -> dict[str, dict[str, float]]:
    """Per room type and question type ("kitchen/counting"), the share of each feature class among
    ``questions``, (room type, question) pairs."""
    counts: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for room_type, q in questions:
        counts[f"{room_type}/{q.qtype}"][features(q)] += 1
    return {t: {k: n / sum(c.values()) for k, n in sorted(c.items())} for t, c in counts.items()}


def shift(a: dict[str, dict[str, float]], b: dict[str, dict[str, float]]) -> float:
    """The largest difference, in points, between two mixes' shares of one feature class."""
    return max((abs(a.get(t, {}).get(k, 0) - b.get(t, {}).get(k, 0)) * 100
                for t in set(a) | set(b) for k in set(a.get(t, {})) | set(b.get(t, {}))), default=0.0)


def _spread(units: list[int], limit: dict[int, int], total: int) -> dict[int, int]:
    """Copies per unit summing to ``total``, as even as the limits allow (many units, few copies each)."""
    copies = dict.fromkeys(units, 0)
    left, cap = total, 0
    while left:
        cap += 1
        if cap > max(limit[u] for u in units):
            raise _cannot(f"{total} questions over {len(units)} units")
        for u in units:
            if left and copies[u] < min(cap, limit[u]):
                copies[u] += 1
                left -= 1
    return copies


def _fill_group(rooms, group, complete, unit_types, rooms_with, copies, limit, per_room, rng, unit_features=None):
    """Fill one room type's rooms; where a unit's copies cannot all be placed, others take them."""
    units = {u for (g, _), us in complete.items() if g == group for u in us}
    gave_up: set[int] = set()
    for _ in range(REPAIR_ROUNDS):
        chosen, short = _flow(rooms, units, unit_types, rooms_with, copies, per_room, rng)
        if not short:
            return chosen
        gave_up |= set(short)
        for unit, missing in short.items():
            copies[unit] -= missing
        for (g, qtype), members in complete.items():
            if g != group:
                continue
            lacking = {u: short[u] for u in members if u in short}
            spare = [u for u in members if u not in gave_up and copies.get(u, 0) < limit[u]]
            rng.shuffle(spare)
            spare.sort(key=lambda u: copies.get(u, 0) - limit[u])
            feature = (unit_features or {}).get
            still_short = 0
            for unit_short, missing in sorted(lacking.items()):
                # units of the short one's features first, so that the mix holds
                alike = [u for u in spare if feature(u) == feature(unit_short)]
                for unit in alike + [u for u in spare if feature(u) != feature(unit_short)]:
                    if missing == 0:
                        break
                    if copies.get(unit, 0) < limit[unit]:
                        copies[unit] = copies.get(unit, 0) + 1
                        missing -= 1
                still_short += missing
            if still_short:
                raise _cannot(f"{qtype} questions in the {group} rooms ({still_short} short)")
    raise _cannot(f"the {group} rooms: room filling did not converge")


def _flow(rooms, units, unit_types, rooms_with, copies, per_room, rng):
    cells = [(u, cls) for u in sorted(units) if copies.get(u) for cls in ANSWER_CLASSES[unit_types[u]]]
    rng.shuffle(cells)  # which cells a room fills first, so rooms get varied questions
    local = {r: i for i, r in enumerate(rooms)}
    n_rooms = len(rooms)
    type_index = {t: i for i, t in enumerate(QUESTION_TYPES)}
    source, first_type, first_cell = 0, 1 + n_rooms, 1 + 5 * n_rooms
    sink = first_cell + len(cells)
    rows, cols, caps = [], [], []

    def edge(a, b, c):
        rows.append(a)
        cols.append(b)
        caps.append(c)

    for i in range(n_rooms):
        edge(source, 1 + i, per_room)
        for t in range(4):
            edge(1 + i, first_type + 4 * i + t, PER_TYPE_IN_A_ROOM)
    for j, (unit, cls) in enumerate(cells):
        for r in rooms_with[(unit, cls)]:
            edge(first_type + 4 * local[r] + type_index[unit_types[unit]], first_cell + j, 1)
        edge(first_cell + j, sink, copies[unit])
    graph = csr_matrix((np.array(caps, dtype=np.int32), (np.array(rows), np.array(cols))),
                       shape=(sink + 1, sink + 1))
    flow = maximum_flow(graph, source, sink, method="dinic").flow.tocoo()

    chosen: dict[int, list[tuple[int, str]]] = {r: [] for r in rooms}
    filled: dict[tuple[int, str], int] = defaultdict(int)
    for a, b, f in zip(flow.row, flow.col, flow.data):
        if f > 0 and first_type <= a < first_cell and first_cell <= b < sink:
            cell = cells[b - first_cell]
            chosen[rooms[(a - first_type) // 4]].append(cell)
            filled[cell] += 1
    short = {}
    for unit, cls in cells:
        missing = copies[unit] - filled[(unit, cls)]
        if missing:
            short[unit] = max(short.get(unit, 0), missing)
    return chosen, short
