"""Questions in turn against the room's full scan: is a question answered wrong in turn one the
room's full-scan memory answers right, or does memory miss it either way?

    python bench/turns_against_scan.py [--turns paper/turns] [--scans paper/gt] [--json]

Reads records only: every answer of the ``--turns`` evaluation (``keqa eval turns``, or ``keqa eval
paper``'s turns part), and per room the gt full scan that the ``--scans`` evaluation ran (``keqa
eval explore``'s full-scan episodes, or the paper's gt part). Each question's answer program is run
again on that scan's memory and both answers are scored against the dataset's. Rooms with no full
scan recorded are counted and left out. Prints the four counts (right in both, wrong in both, wrong
only in turn, wrong only on the full scan), both accuracies on the same questions, and each
question missed only in turn with the frames its turn took.
"""

from __future__ import annotations

import argparse
import json
import sys

from keqa.answer import RAN_ITS_RUN, answer_on, same
from keqa.db import connect
from keqa.errors import KeqaError


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--turns", default="paper/turns", help="the questions-in-turn evaluation's name")
    parser.add_argument("--scans", default="paper/gt", help="an evaluation whose gt full scans to answer on")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with connect() as conn:
        rows = conn.execute(
            """SELECT e.room_id, e.question, e.answer, q.answer, q.answer_sql, e.frames
                 FROM keqa.episodes e JOIN keqa.dataset_questions q USING (question_id)
                WHERE e.evaluation = %s ORDER BY e.episode_id""", (args.turns,)).fetchall()
        scans = dict(conn.execute(
            """SELECT DISTINCT ON (e.room_id) e.room_id, e.run_id FROM keqa.episodes e
                WHERE e.evaluation = %s AND e.policy = 'full' AND e.stop_reason = 'scanned'
                  AND e.run_id IS NOT NULL AND e.settings->>'perception' = 'gt' AND """ + RAN_ITS_RUN + """
                ORDER BY e.room_id, e.episode_id""", (args.scans,)).fetchall())
        conn.commit()
        if not rows:
            print(f"error: no answers recorded under {args.turns!r}", file=sys.stderr)
            return 2
        counts = {"right_in_both": 0, "wrong_in_both": 0, "wrong_only_in_turn": 0, "wrong_only_on_scan": 0}
        missed, unscanned = [], set()
        for room, question, got, truth, answer_sql, frames in rows:
            if room not in scans:
                unscanned.add(room)
                continue
            try:
                on_scan = answer_on(conn, answer_sql, room, "memory", scans[room])
            except KeqaError:
                on_scan = None
            conn.rollback()
            in_turn = got is not None and same(got, truth)
            by_scan = on_scan is not None and same(on_scan, truth)
            key = ("right_in_both" if in_turn else "wrong_only_in_turn") if by_scan else \
                  ("wrong_only_on_scan" if in_turn else "wrong_in_both")
            counts[key] += 1
            if key == "wrong_only_in_turn":
                missed.append({"room": room, "question": question, "frames": frames, "in_turn": got,
                               "on_scan": on_scan, "truth": truth})
    n = sum(counts.values())
    report = {"turns": args.turns, "scans": args.scans, "answers": n, **counts,
              "turn_accuracy": round(100 * (counts["right_in_both"] + counts["wrong_only_on_scan"]) / max(n, 1), 1),
              "scan_accuracy": round(100 * (counts["right_in_both"] + counts["wrong_only_in_turn"]) / max(n, 1), 1),
              "rooms_without_scan": sorted(unscanned), "missed_only_in_turn": missed}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"{n} answers of {args.turns}, each again on its room's full scan in {args.scans} "
          f"({len(unscanned)} rooms without one left out):")
    print(f"  right in both {counts['right_in_both']}, wrong in both {counts['wrong_in_both']}, wrong only in turn "
          f"{counts['wrong_only_in_turn']}, wrong only on the full scan {counts['wrong_only_on_scan']}")
    print(f"  in turn {report['turn_accuracy']}%, on the full scan {report['scan_accuracy']}%")
    for m in missed:
        print(f"  {m['room']}, {m['frames']} frames: {m['question']} (in turn {json.dumps(m['in_turn'])}, "
              f"on the scan {json.dumps(m['on_scan'])})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
