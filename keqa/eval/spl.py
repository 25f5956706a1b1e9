"""The SPL-style figure (success weighted by path length, Anderson et al. 2018) of exploring episodes:
per episode, right × l* / max(path, l*), where l* is an oracle's walk; the figure is the mean over
episodes. Ground truth is read here for scoring only, never by a policy.

What the oracle must see of a question: the ground-truth objects that make its answer program's
value, and the anchors their relations need. Per object-set expression of the program (the
dataset's grammar: keqa.objects_named / objects_with / objects_all, and objects_related,
objects_and, objects_or over them), evaluated on the room's ground truth:
  leaf                     its objects;
  objects_related(A, r, B) its objects, A's anchors, and all that B must see;
  objects_and(X, Y)        its objects and the anchors of X and Y;
  objects_or(X, Y)         all that X and Y must see;
(the anchors of an expression: what it must see beyond its own objects). So "something below a
credit card" must see the credit cards and what is below them, not every object in the room.

l*: from the room's start position, the greedy tour on the reachable grid that comes within
``VIEW_M`` of every object to see (each time to the nearest position that is within reach of an
object not yet seen; a position near several sees them all). Where nothing is to be seen (the
answer is that there is none), proving it takes the whole room: l* is the full scan's path with the
same perception, and an episode without one is left out.
"""

from __future__ import annotations

import re

import numpy as np

from keqa.agent import GRID, REACH, Grid
from keqa.errors import KeqaError

VIEW_M = REACH          # metres: near enough to see an object well (and to open it)
LEAVES = ("objects_named", "objects_with", "objects_all")
_CALL = re.compile(r"keqa\.(objects_\w+)\(")
_STRING = re.compile(r"'(?:[^']|'')*'")


def _calls(text: str) -> list[tuple[str, str, list[str]]]:
    """The outermost keqa.objects_* calls in ``text``: (function, the call's text, its call arguments)."""
    out, pos = [], 0
    while (m := _CALL.search(text, pos)) is not None:
        depth, i = 1, m.end()
        args, start = [], i
        while depth:
            if text[i] == "'":
                i = _STRING.match(text, i).end()
                continue
            if text[i] == "(":
                depth += 1
            elif text[i] == ")":
                depth -= 1
            if depth == 1 and text[i] == "," or depth == 0:
                args.append(text[start:i].strip())
                start = i + 1
            i += 1
        out.append((m.group(1), text[m.start():i], [a for a in args if a.startswith("keqa.objects_")]))
        pos = i
    return out


def must_see(conn, answer_sql: str, room: str) -> set[str]:
    """The ground-truth object ids an oracle must see to answer ``answer_sql`` in ``room`` (module doc)."""
    from keqa.synth import executor

    values: dict[str, set[str]] = {}

    def value(text: str) -> set[str]:
        if text not in values:
            values[text] = set(executor.run_answer(conn, f"SELECT {text}", room) or [])
        return values[text]

    def see(name: str, text: str, args: list[str]) -> set[str]:
        inner = [(c, see(*c)) for a in args for c in _calls(a)]
        if name in LEAVES:
            return value(text)
        if name == "objects_or":
            return set().union(*(s for _, s in inner))
        anchors = [s - value(c[1]) for c, s in inner]
        if name == "objects_related" and len(inner) == 2:
            return value(text) | anchors[0] | inner[1][1]
        return value(text).union(*anchors)

    return set().union(*(see(*c) for c in _calls(answer_sql)))


def oracle_path(grid: Grid, start: int, boxes: np.ndarray) -> float:
    """Metres of the greedy tour from grid node ``start`` to within VIEW_M of each of ``boxes`` ((N, 4):
    x0, z0, x1, z1, the objects' footprints)."""
    if not len(boxes):
        return 0.0
    x, z = grid.xz[:, None, 0], grid.xz[:, None, 1]
    dx = np.maximum(np.maximum(boxes[None, :, 0] - x, x - boxes[None, :, 2]), 0.0)
    dz = np.maximum(np.maximum(boxes[None, :, 1] - z, z - boxes[None, :, 3]), 0.0)
    far = np.hypot(dx, dz)
    near = far <= VIEW_M
    for j in np.flatnonzero(~near.any(axis=0)):       # out of reach from everywhere: its nearest position
        near[np.argmin(far[:, j]), j] = True
    left, here, moves = np.ones(len(boxes), dtype=bool), start, 0
    while True:
        left &= ~near[here]
        if not left.any():
            break
        d = grid.moves(here).copy()
        d[~near[:, left].any(axis=1)] = np.inf
        if not np.isfinite(d.min()):
            break                                      # the rest cannot be walked to
        here = int(np.argmin(d))
        moves += int(d[here])
    return moves * GRID


def shortest(conn, rooms_questions: dict[str, list[str]]) -> dict[tuple[str, str], float | None]:
    """{(room, answer_sql): l* in metres, or None where nothing is to be seen (module doc)}."""
    from keqa.env import make_controller

    out = {}
    for room, programs in rooms_questions.items():
        controller = make_controller(scene=room)
        try:
            reach = controller.step(action="GetReachablePositions")
            grid = Grid(reach.metadata["actionReturn"])
            position = reach.metadata["agent"]["position"]
            start = grid.nearest(position["x"], position["z"])
        finally:
            controller.stop()
        for sql in programs:
            try:
                ids = must_see(conn, sql, room)
            except KeqaError:
                ids = set()
            conn.rollback()
            if not ids:
                out[(room, sql)] = None
                continue
            rows = conn.execute("SELECT cube_ll_coord(box, 1), cube_ll_coord(box, 3), cube_ur_coord(box, 1), "
                                "cube_ur_coord(box, 3) FROM keqa.scene_objects WHERE room_id = %s AND "
                                "object_id = ANY(%s)", (room, sorted(ids))).fetchall()
            conn.commit()
            out[(room, sql)] = oracle_path(grid, start, np.array(rows, dtype=float).reshape(-1, 4))
    return out


BOOTSTRAP = 2000


def spl(right: list[bool], paths: list[float], best: list[float], seed: int = 0) -> dict:
    """The mean of right × l* / max(path, l*), with a 95% bootstrap interval (episodes resampled)."""
    if not right:
        return {"spl": None, "spl_ci": [None, None], "episodes": 0}
    p, b = np.asarray(paths, dtype=float), np.asarray(best, dtype=float)
    each = np.asarray(right, dtype=float) * np.where(np.maximum(p, b) > 0, b / np.maximum(np.maximum(p, b), 1e-9), 1.0)
    draws = np.random.default_rng(seed).integers(0, len(each), size=(BOOTSTRAP, len(each)))
    means = each[draws].mean(axis=1)
    return {"spl": float(each.mean()), "spl_ci": [float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))],
            "episodes": len(each)}
