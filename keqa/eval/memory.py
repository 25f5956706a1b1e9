"""``keqa eval memory``: reconstruction quality after a full scan, per perception mode.

On test rooms (split 'test'; the same rooms for every mode: variant 0 of FloorPlans 26, 226, 326,
426, 27, 227, ... so that every 4 rooms take each room type once and ``--rooms 20`` covers every
test FloorPlan once; then variant 1, ...), after a full
scan (``keqa.memory.scan``; a finished scan of the room with the same settings is reused):

- Objects. Structural categories (the floor) are left out on both sides. Within each category,
  perceived and ground-truth objects are paired one to one by the assignment that minimises the
  total distance between box centres (Hungarian), and a pair counts as a match when its centres
  are within max(0.10 m, half the ground-truth box's diagonal). Precision = matches / perceived
  objects, recall = matches / ground-truth objects.
- Relations. A perceived relation (s, r, o) is right when s and o are matched and the ground
  truth has (match(s), r, match(o)). Precision over the perceived relations, recall over the
  ground truth's, F1. Ground-truth objects the scan never saw count against recall, here too.
- Answers. Every question of the room (both subsets) has its ground-truth answer program run on
  the run's memory (keqa.synth.executor.run_answer, graph 'memory') and compared with the stored
  answer; accuracy over all of them, by type, and over the first question of each room and
  subset (the paper's population).

A finished scan of the room with the same perception and voxel size is reused (``--rescan``
scans again); its objects and relations are rebuilt from its voxels first.

Totals are summed over rooms (micro averages). Beside them, the same recalls over what the scan
could see: the ground-truth objects with at least ``VISIBLE_PIXELS`` pixels in some frame of the
scan's plan (replayed in the simulator for this count only; memory never gets object ids), and the
relations between two such objects. The gap between the two says how much is lost to what the
simulator hides (objects inside a counter's box, under a bed's headboard box) rather than to memory.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict

import numpy as np
from scipy.optimize import linear_sum_assignment

from keqa.errors import BadInput, KeqaError
from keqa.memory import objects, store
from keqa import agent
from keqa.answer import same
from keqa.memory import scan as scanning
from keqa.synth import executor

MIN_MATCH = 0.10
VISIBLE_PIXELS = 20


def test_rooms(conn, n: int) -> list[str]:
    rows = conn.execute(
        """SELECT r.room_id, r.layout_id, r.variant FROM keqa.scene_rooms r
             JOIN keqa.scene_layouts l USING (layout_id)
            WHERE l.split = 'test' AND EXISTS (SELECT 1 FROM keqa.dataset_questions q WHERE q.room_id = r.room_id)
            ORDER BY r.variant, l.floorplan % 100, l.floorplan""").fetchall()
    if not rows:
        raise BadInput("the database has no test rooms with questions",
                       hint="keqa scenes load, then keqa dataset generate")
    return [r[0] for r in rows[:n]]


def _objects(conn, sql: str, args) -> dict[str, tuple[str, np.ndarray]]:
    out = {}
    for oid, category, box in conn.execute(
            f"""SELECT o.object_id, o.category, ARRAY[cube_ll_coord(o.box, 1), cube_ll_coord(o.box, 2),
                       cube_ll_coord(o.box, 3), cube_ur_coord(o.box, 1), cube_ur_coord(o.box, 2), cube_ur_coord(o.box, 3)]
                  FROM {sql} o JOIN keqa.object_categories c USING (category) WHERE NOT c.structural AND """
            + ("o.room_id = %s" if len(args) == 1 else "o.room_id = %s AND o.run_id = %s"), args):
        out[oid] = (category, np.array(box, dtype=float).reshape(2, 3))
    return out


def match(perceived: dict, truth: dict) -> dict[str, str]:
    """{perceived id: ground-truth id} by the rule above."""
    pairs = {}
    cats = defaultdict(lambda: ([], []))
    for oid, (c, _) in sorted(perceived.items()):
        cats[c][0].append(oid)
    for oid, (c, _) in sorted(truth.items()):
        cats[c][1].append(oid)
    for c, (ps, ts) in cats.items():
        if not ps or not ts:
            continue
        pc = np.array([perceived[p][1].mean(axis=0) for p in ps])
        tb = np.array([truth[t][1] for t in ts])
        tc = tb.mean(axis=1)
        cost = np.linalg.norm(pc[:, None, :] - tc[None, :, :], axis=-1)
        limit = np.maximum(MIN_MATCH, np.linalg.norm(tb[:, 1] - tb[:, 0], axis=-1) / 2)
        for i, j in zip(*linear_sum_assignment(cost)):
            if cost[i, j] <= limit[j]:
                pairs[ps[i]] = ts[j]
    return pairs


def visible_objects(conn, run: store.Run) -> set[str]:
    """Objects with at least VISIBLE_PIXELS pixels in some frame of the run (its steps taken again)."""
    seen = set()
    for event in agent.replay(conn, run):
        seen |= {oid for oid, mask in event.instance_masks.items() if mask.sum() >= VISIBLE_PIXELS}
    return seen


def room_report(conn, run: store.Run) -> dict:
    room = run.room_id
    visible = visible_objects(conn, run)
    truth = _objects(conn, "keqa.scene_objects", (room,))
    perceived = _objects(conn, "keqa.perceived_objects", (room, run.run_id))
    pairs = match(perceived, truth)
    gt_rel = set(conn.execute("SELECT subject_id, relation, object_id FROM keqa.scene_relations WHERE room_id = %s",
                              (room,)).fetchall())
    p_rel = conn.execute("SELECT subject_id, relation, object_id FROM keqa.perceived_relations "
                         "WHERE room_id = %s AND run_id = %s", (room, run.run_id)).fetchall()
    right_rel = sum((pairs.get(s), r, pairs.get(o)) in gt_rel for s, r, o in p_rel)
    missed = Counter(c for oid, (c, _) in truth.items() if oid not in set(pairs.values()))
    answers = []
    for qid, subset, qtype, sql, answer in conn.execute(
            "SELECT question_id, subset, qtype, answer_sql, answer FROM keqa.dataset_questions "
            "WHERE room_id = %s ORDER BY subset, question_id", (room,)).fetchall():
        try:
            got = executor.run_answer(conn, sql, room, graph="memory", run=run.run_id)
        except KeqaError:
            got = None
        answers.append((subset, qid, qtype, same(got, answer)))
    matched_truth = set(pairs.values())
    gt_visible_rel = {(s, r, o) for s, r, o in gt_rel if s in visible and o in visible}
    right_visible = sum((pairs.get(s), r, pairs.get(o)) in gt_visible_rel for s, r, o in p_rel)
    return {"room": room, "run": run.run_id, "perceived": len(perceived), "truth": len(truth), "matched": len(pairs),
            "truth_visible": len(visible & set(truth)), "matched_visible": len(matched_truth & visible),
            "truth_relations_visible": len(gt_visible_rel), "right_relations_visible": right_visible,
            "perceived_relations": len(p_rel), "truth_relations": len(gt_rel), "right_relations": right_rel,
            "answers": answers, "missed_categories": dict(missed.most_common(5))}


def _ratio(a, b):
    return a / b if b else None


def summary(rooms: list[dict]) -> dict:
    tot = Counter()
    for r in rooms:
        for k in ("perceived", "truth", "matched", "perceived_relations", "truth_relations", "right_relations",
                  "truth_visible", "matched_visible", "truth_relations_visible", "right_relations_visible"):
            tot[k] += r[k]
    p, rc = _ratio(tot["matched"], tot["perceived"]), _ratio(tot["matched"], tot["truth"])
    rp, rr = _ratio(tot["right_relations"], tot["perceived_relations"]), _ratio(tot["right_relations"], tot["truth_relations"])
    by_type, first = defaultdict(list), []
    for r in rooms:
        seen = set()
        for subset, qid, qtype, ok in r["answers"]:
            by_type[qtype].append(ok)
            by_type["all"].append(ok)
            if subset not in seen:
                seen.add(subset)
                first.append(ok)
    acc = {t: 100.0 * sum(v) / len(v) for t, v in by_type.items()}
    return {"rooms": len(rooms), "objects": dict(tot), "object_precision": p, "object_recall": rc,
            "relation_precision": rp, "relation_recall": rr,
            "relation_f1": 2 * rp * rr / (rp + rr) if rp and rr else 0.0,
            "object_recall_visible": _ratio(tot["matched_visible"], tot["truth_visible"]),
            "relation_recall_visible": _ratio(tot["right_relations_visible"], tot["truth_relations_visible"]),
            "answer_accuracy": acc, "answer_accuracy_first_per_room": 100.0 * sum(first) / len(first) if first else None,
            "questions": len(by_type["all"])}


def _finished_run(conn, room: str, perception: str, voxel: float, flags: dict | None = None) -> store.Run | None:
    row = conn.execute(
        """SELECT run_id FROM keqa.memory_runs WHERE room_id = %s AND status = 'done'
              AND settings->>'kind' = 'full_scan' AND settings->'perception'->>'mode' = %s
              AND coalesce(settings->'perception'->'flags', '{}') = %s::jsonb
              AND (settings->>'voxel')::float8 = %s ORDER BY run_id DESC LIMIT 1""",
        (room, perception, json.dumps(flags or {}), voxel)).fetchone()
    return store.get_run(conn, row[0]) if row else None


def evaluate(conn, perception: str = "gt", rooms: int = 10, voxel: float = 0.05, rescan: bool = False,
             progress=None, flags: dict | None = None) -> dict:
    chosen = test_rooms(conn, rooms)
    reports = []
    for n, room in enumerate(chosen):
        run = None if rescan else _finished_run(conn, room, perception, voxel, flags)
        if run is None:
            run, _ = scanning.scan(conn, room, perception=perception, voxel=voxel, perception_flags=flags)
        else:
            objects.build(conn, run)     # a stored scan's voxels, clustered by the current code
        reports.append(room_report(conn, run))
        if progress is not None:
            progress(n + 1, len(chosen), reports[-1])
    return {"perception": perception, "flags": flags or {}, "voxel": voxel, **summary(reports),
            "per_room": [{k: v for k, v in r.items() if k != "answers"}
                         | {"answer_accuracy": 100.0 * sum(a[3] for a in r["answers"]) / max(1, len(r["answers"]))}
                         for r in reports]}
