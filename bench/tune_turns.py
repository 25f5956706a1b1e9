"""What a later question in turn takes as seen already, over a grid of rules, on training rooms:
questions in turn (MCTS, gt perception) against the room's gt full scan.

    python bench/tune_turns.py [--rooms FloorPlan2_v0,...] [--observed 6] [--earlier-reach 4,3,2.5,2,0]
                               [--turns 10] [--workers 2] [--json]

Constants are chosen on training rooms: the default rooms are variant 0 of FloorPlans 2, 5, 8,
11, 14 of each room type (20 rooms, none of the six tune_gap.py and objects.MIN_SHARE used). Per
rule, each room's first ``--turns`` questions of the keqa subset are asked one after another on
one run, as ``keqa eval turns`` asks them, and recorded under ``tune/turns/<rule>``. The rules:
``--observed`` (regions.OBSERVED: seen voxels of a planning cell that make it observed) and
``--earlier-reach`` (policies.EARLIER_REACH: within how many metres of an earlier question's view
a later question leaves alone the cells of its own regions that the view should have shown; 4,
the rays' range, is all of them, 0 none). Each question is answered again on the room's finished
gt full scan (reused, or made once). Prints per rule: accuracy of the first question and of the
later ones, both also on the full scan; the later ones answered wrong only in turn (and of them,
with no new frame); the first question's path, the mean path per question and the speed-up at
``--turns``. A rerun takes over what is recorded (delete the ``tune/turns/%`` episodes to run a
rule anew).
"""

from __future__ import annotations

import argparse
import itertools
import json
import multiprocessing
import os
import statistics
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")

from keqa.answer import Programs, answer_on, explore_and_answer, same   # noqa: E402
from keqa.db import connect                                             # noqa: E402
from keqa.errors import KeqaError                                       # noqa: E402
from keqa.eval import memory as evalmem                                  # noqa: E402
from keqa.eval.turns import room_questions                              # noqa: E402
from keqa.memory import objects                                         # noqa: E402
from keqa.memory import scan as scanning                                # noqa: E402

ROOMS = ",".join(f"FloorPlan{base + n}_v0" for base in (0, 200, 300, 400) for n in (2, 5, 8, 11, 14))


def _rule(observed: int, reach: float) -> str:
    return f"observed={observed},earlier_reach={reach:g}"


def _set(observed: int, reach: float) -> None:
    from keqa.planner import policies, regions

    regions.OBSERVED = observed
    policies.EARLIER_REACH = reach


def _scan(room: str) -> int:
    """The room's finished gt full scan (made once, reused after), with its objects and relations."""
    with connect() as conn:
        run = evalmem._finished_run(conn, room, "gt", 0.05)
        if run is None:
            run, _ = scanning.scan(conn, room, perception="gt", voxel=0.05)
        objects.build(conn, run)
        conn.commit()
        return run.run_id


def _turns(job: tuple) -> list[tuple]:
    """(turn, question_id, answer, truth, frames, path_m, on_scan) of a room's questions in turn."""
    room, observed, reach, turns, scan_run = job
    _set(observed, reach)
    name = f"tune/turns/{_rule(observed, reach)}"
    out = []
    with connect() as conn:
        done = conn.execute("SELECT question_id, run_id, answer, frames, path_m FROM keqa.episodes "
                            "WHERE evaluation = %s AND room_id = %s ORDER BY episode_id", (name, room)).fetchall()
        conn.commit()
        run_id = done[-1][1] if done else None
        for t, (qid, question, answer_sql, plan_sql) in enumerate(room_questions(conn, room, "keqa", turns)):
            truth = conn.execute("SELECT answer FROM keqa.dataset_questions WHERE question_id = %s",
                                 (qid,)).fetchone()[0]
            if t < len(done):
                got, frames, path = done[t][2], done[t][3], done[t][4]
            else:
                r = explore_and_answer(conn, room, question, Programs(answer_sql, plan_sql), policy="mcts",
                                       evaluation=name, question_id=qid, extend=run_id)
                run_id, got, frames, path = r["run"], r["answer"], r["frames"], r["path_m"]
            try:
                on_scan = answer_on(conn, answer_sql, room, "memory", scan_run)
            except KeqaError:
                on_scan = None
            conn.rollback()
            out.append((t, qid, got, truth, frames, path, on_scan))
    print(f"{room} {_rule(observed, reach)}: {sum(same(o[2], o[3]) for o in out)}/{len(out)} right",
          file=sys.stderr, flush=True)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rooms", default=ROOMS)
    parser.add_argument("--observed", default="6", help="regions.OBSERVED values, comma-separated")
    parser.add_argument("--earlier-reach", default="4,3,2.5,2,0", help="policies.EARLIER_REACH values (metres), comma-separated")
    parser.add_argument("--turns", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rooms = args.rooms.split(",")
    rules = list(itertools.product([int(v) for v in args.observed.split(",")],
                                   [float(v) for v in args.earlier_reach.split(",")]))
    with connect() as conn:
        split = dict(conn.execute("SELECT r.room_id, l.split FROM keqa.scene_rooms r JOIN keqa.scene_layouts l "
                                  "USING (layout_id) WHERE r.room_id = ANY(%s)", (rooms,)).fetchall())
    for room in rooms:
        if split.get(room) != "train":
            print(f"error: {room} is not a training room", file=sys.stderr)
            return 2
    with multiprocessing.Pool(args.workers) as pool:
        scans = dict(zip(rooms, pool.map(_scan, rooms)))
        jobs = [(room, o, c, args.turns, scans[room]) for o, c in rules for room in rooms]
        results = pool.map(_turns, jobs, chunksize=1)
    report = {}
    for (o, c), chunk in zip(rules, [results[i:i + len(rooms)] for i in range(0, len(results), len(rooms))]):
        first = [r[0] for r in chunk if r]
        later = [x for r in chunk for x in r[1:]]
        right = lambda rows, k: sum(same(x[k], x[3]) for x in rows)  # noqa: E731
        per_q = [statistics.fmean(x[5] for x in r) for r in chunk if r]
        one = [r[0][5] for r in chunk if r]
        wrong_only = [x for x in later if same(x[6], x[3]) and not same(x[2], x[3])]
        report[_rule(o, c)] = {
            "first_accuracy": round(100.0 * right(first, 2) / len(first), 1),
            "first_on_scan": round(100.0 * right(first, 6) / len(first), 1),
            "later_accuracy": round(100.0 * right(later, 2) / len(later), 1),
            "later_on_scan": round(100.0 * right(later, 6) / len(later), 1),
            "later_wrong_only_in_turn": len(wrong_only),
            "of_them_no_new_frame": sum(x[4] == 0 for x in wrong_only),
            "all_accuracy": round(100.0 * right(first + later, 2) / len(first + later), 1),
            "first_path_m": round(statistics.fmean(one), 2),
            "path_per_question_m": round(statistics.fmean(per_q), 2),
            "speed_up": round(statistics.fmean(one) / statistics.fmean(per_q), 2),
            "questions": len(first) + len(later)}
    if args.json:
        print(json.dumps({"rooms": rooms, "load_average": os.getloadavg(), "rules": report}, indent=1))
    else:
        w = max(map(len, report))
        print(f"{'rule':<{w}} {'1st':>5} {'scan':>5} {'later':>6} {'scan':>5} {'only':>5} {'0 fr':>5} "
              f"{'all':>5} {'1st m':>6} {'m/q':>6} {'speed':>6}")
        for k, v in report.items():
            print(f"{k:<{w}} {v['first_accuracy']:>5} {v['first_on_scan']:>5} {v['later_accuracy']:>6} "
                  f"{v['later_on_scan']:>5} {v['later_wrong_only_in_turn']:>5} {v['of_them_no_new_frame']:>5} "
                  f"{v['all_accuracy']:>5} {v['first_path_m']:>6} {v['path_per_question_m']:>6} {v['speed_up']:>6}")
        print(f"{len(rooms)} rooms, {args.turns} questions in turn, load average {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
