"""The gap memory asks for before it calls one perceived object 'above' another (PERCEIVED_GAP in
keqa/scenes/relations.py), over a grid of gaps, on gt full scans of training rooms.

    python bench/tune_gap.py [--rooms FloorPlan1_v0,FloorPlan10_v0,...] [--gaps 0.001,0.002,...] [--json]

Constants are chosen on training rooms: the default rooms are variant 0 of FloorPlans 1, 10, 201,
210, 301 and 401 (the six that chose objects.MIN_SHARE), each with a finished gt full scan reused
or made. For each gap the run's perceived relations are computed again and every question of the
room (both subsets) has its dataset answer program run on memory; answer accuracy (all, by type)
and relation precision, recall and F1 against the ground truth (objects paired as `keqa eval
memory` pairs them). The relations are left as the shipped gap gives them.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import defaultdict

os.environ.setdefault("OMP_NUM_THREADS", "1")

from keqa.answer import same                       # noqa: E402
from keqa.db import connect                        # noqa: E402
from keqa.errors import KeqaError                  # noqa: E402
from keqa.eval import memory as evalmem            # noqa: E402
from keqa.memory import objects                    # noqa: E402
from keqa.memory import scan as scanning           # noqa: E402
from keqa.scenes import relations                  # noqa: E402
from keqa.synth import executor                    # noqa: E402

ROOMS = "FloorPlan1_v0,FloorPlan10_v0,FloorPlan201_v0,FloorPlan210_v0,FloorPlan301_v0,FloorPlan401_v0"
GAPS = "0.0,0.001,0.002,0.003,0.005,0.0075,0.01,0.02"


def _relate(conn, room: str, run: int, gap: float) -> None:
    conn.execute("DELETE FROM keqa.perceived_relations WHERE room_id = %s AND run_id = %s", (room, run))
    conn.execute(relations.PERCEIVED_RELATIONS, {"rooms": [room], "run": run, "cut": relations.THRESHOLD, "gap": gap})
    conn.commit()        # the answer programs read what is committed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rooms", default=ROOMS)
    parser.add_argument("--gaps", default=GAPS)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    gaps = [float(g) for g in args.gaps.split(",")]
    scores = {g: defaultdict(list) for g in gaps}
    rel = {g: [0, 0, 0] for g in gaps}      # right, perceived, truth
    with connect() as conn:
        split = dict(conn.execute("SELECT r.room_id, l.split FROM keqa.scene_rooms r JOIN keqa.scene_layouts l "
                                  "USING (layout_id) WHERE r.room_id = ANY(%s)", (args.rooms.split(","),)).fetchall())
        for room in args.rooms.split(","):
            if split.get(room) != "train":
                print(f"error: {room} is not a training room", file=sys.stderr)
                return 2
            run = evalmem._finished_run(conn, room, "gt", 0.05)
            if run is None:
                run, _ = scanning.scan(conn, room, perception="gt", voxel=0.05)
            objects.build(conn, run)
            conn.commit()
            truth = evalmem._objects(conn, "keqa.scene_objects", (room,))
            perceived = evalmem._objects(conn, "keqa.perceived_objects", (room, run.run_id))
            pairs = evalmem.match(perceived, truth)
            gt_rel = set(conn.execute("SELECT subject_id, relation, object_id FROM keqa.scene_relations "
                                      "WHERE room_id = %s", (room,)).fetchall())
            questions = conn.execute("SELECT qtype, answer_sql, answer FROM keqa.dataset_questions WHERE room_id = %s "
                                     "ORDER BY subset, question_id", (room,)).fetchall()
            for g in gaps:
                _relate(conn, room, run.run_id, g)
                p_rel = conn.execute("SELECT subject_id, relation, object_id FROM keqa.perceived_relations "
                                     "WHERE room_id = %s AND run_id = %s", (room, run.run_id)).fetchall()
                rel[g][0] += sum((pairs.get(s), r, pairs.get(o)) in gt_rel for s, r, o in p_rel)
                rel[g][1] += len(p_rel)
                rel[g][2] += len(gt_rel)
                for qtype, sql, answer in questions:
                    try:
                        got = executor.run_answer(conn, sql, room, graph="memory", run=run.run_id)
                    except KeqaError:
                        got = None
                    ok = same(got, answer)
                    scores[g][qtype].append(ok)
                    scores[g]["all"].append(ok)
            _relate(conn, room, run.run_id, relations.PERCEIVED_GAP)
            print(f"{room}: run {run.run_id}, {len(questions)} questions", file=sys.stderr, flush=True)
    report = {}
    for g in gaps:
        right, got, truth = rel[g]
        p, r = right / got if got else 0.0, right / truth if truth else 0.0
        report[g] = {"answers": {t: round(100.0 * sum(v) / len(v), 1) for t, v in sorted(scores[g].items())},
                     "questions": len(scores[g]["all"]), "relation_precision": round(p, 3),
                     "relation_recall": round(r, 3), "relation_f1": round(2 * p * r / (p + r) if p + r else 0.0, 3)}
    if args.json:
        print(json.dumps({"rooms": args.rooms.split(","), "load_average": os.getloadavg(), "gaps": report}, indent=1))
    else:
        print(f"{'gap (m)':>8} {'answers':>8} {'exist.':>7} {'count.':>7} {'comp.':>7} {'enum.':>7} {'rel P':>6} {'rel R':>6} {'rel F1':>6}")
        for g, v in report.items():
            a = v["answers"]
            print(f"{g:>8} {a['all']:>8} {a.get('existence', 0):>7} {a.get('counting', 0):>7} "
                  f"{a.get('comparing', 0):>7} {a.get('enumerating', 0):>7} {v['relation_precision']:>6} "
                  f"{v['relation_recall']:>6} {v['relation_f1']:>6}")
        print(f"{len(args.rooms.split(','))} rooms, load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
