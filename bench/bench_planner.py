"""The planner's costs, per decision and per episode, on a fixed set of test rooms.

    python bench/bench_planner.py [--rooms FloorPlan26_v0,FloorPlan226_v0,FloorPlan326_v0,FloorPlan426_v0]
                                  [--policy mcts] [--max-steps N] [--json]

For each room, the first K-EQA question of the dataset (its plan program's triplets), one episode
of the policy with gt perception (seed 0), timed: the whole episode (wall), each decision of the
policy (regions in SQL, viewpoint gains by casting, the choice: MCTS's search), each rebuild of the
run's objects that the loop does before a decision (keqa.memory.objects.Builder: the categories
whose voxels changed), and how long each decision waited for the folds of the batches ended before
it. Prints medians and p90s, and each room's run (to compare episodes row for row).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

from keqa import agent  # noqa: E402
from keqa.answer import Programs, answer_on, make_policy, plan_triplets, same  # noqa: E402
from keqa.db import connect  # noqa: E402

ROOMS = "FloorPlan26_v0,FloorPlan226_v0,FloorPlan326_v0,FloorPlan426_v0"


def stats(values: list[float]) -> dict:
    if not values:
        return {}
    return {"n": len(values), "median_s": round(statistics.median(values), 3),
            "p90_s": round(float(np.percentile(values, 90)), 3), "mean_s": round(statistics.fmean(values), 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rooms", default=ROOMS)
    parser.add_argument("--policy", default="mcts")
    parser.add_argument("--max-steps", type=int, default=None)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    load = os.getloadavg()
    timings = {"regions": [], "gains": [], "choose": [], "decision": [], "rebuild": [], "fold_wait": [],
               "episode": []}
    per_room = []
    with connect() as conn:
        for room in args.rooms.split(","):
            row = conn.execute("SELECT question, answer_sql, plan_sql, answer FROM keqa.dataset_questions "
                               "WHERE room_id = %s AND subset = 'keqa' ORDER BY question_id LIMIT 1", (room,)).fetchone()
            conn.commit()
            if row is None:
                raise SystemExit(f"no questions for {room}: keqa dataset generate first")
            t0 = time.perf_counter()
            triplets = plan_triplets(conn, row[2], room)
            policy = make_policy(args.policy, triplets)
            episode = agent.explore(conn, room, policy, max_steps=args.max_steps, seed=0)
            wall = time.perf_counter() - t0
            got = answer_on(conn, Programs(row[1], row[2]).answer_sql, room, "memory", episode.run.run_id)
            conn.rollback()
            for k in ("regions", "gains", "choose"):
                timings[k] += getattr(policy, "timings", {}).get(k, [])
            timings["decision"] += episode.decisions[1:]      # the first is the look-around, decided on nothing
            timings["rebuild"] += episode.rebuilds
            timings["fold_wait"] += episode.fold_waits[1:]
            timings["episode"].append(wall)
            per_room.append({"room": room, "run": episode.run.run_id, "question": row[0], "right": same(got, row[3]),
                             "frames": episode.frames, "path_m": episode.path_m, "stop": episode.stop_reason,
                             "wall_s": round(wall, 2)})
    report = {"policy": args.policy, "load_average_at_start": [round(v, 2) for v in load],
              "load_average_at_end": [round(v, 2) for v in os.getloadavg()],
              "timings": {k: stats(v) for k, v in timings.items()}, "rooms": per_room}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"{args.policy}, {len(per_room)} rooms, load average {report['load_average_at_start']} -> "
          f"{report['load_average_at_end']}")
    for k, v in report["timings"].items():
        if v:
            print(f"  {k:10s} n={v['n']:3d}  median {v['median_s']:.3f} s  p90 {v['p90_s']:.3f} s")
    for r in per_room:
        print(f"  {r['room']} (run {r['run']}): {r['frames']} frames, {r['path_m']:.2f} m, {r['stop']}, "
              f"{r['wall_s']} s, {'right' if r['right'] else 'wrong'}")


if __name__ == "__main__":
    main()
