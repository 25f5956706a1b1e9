"""Benchmark of dataset generation: throughput and the wall time of both subsets.

    python bench/bench_dataset.py [--workers 2] [--seed 0]

Generates the K-EQA and the K-EQA Extension subsets for every room in the database (as
`keqa dataset generate` does, replacing the questions there) and prints, per subset, candidate
questions evaluated per second, answer programs executed (and checked) on PostgreSQL per second,
and the wall time of each stage; then the total for both. Needs the rooms: `keqa scenes load`.
"""

from __future__ import annotations

import argparse
import json
import time

from keqa.dataset.generate import generate
from keqa.db import migrate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    migrate.migrate()
    results, started = {}, time.perf_counter()
    for subset in ("keqa", "extension"):
        r = generate(subset, workers=args.workers, seed=args.seed)
        results[subset] = {
            "rooms": r.rooms, "questions": r.questions, "candidates": r.candidates,
            "candidates_per_s": round(r.candidates / r.seconds["candidates"]),
            "answer_sql_per_s": round(r.sql_checked / r.seconds["questions"]),
            "balanced_by": r.balanced_by, "seconds": {k: round(v, 1) for k, v in r.seconds.items()}}
    results["total_minutes"] = round((time.perf_counter() - started) / 60, 1)
    results["workers"] = args.workers
    if args.json:
        print(json.dumps(results, indent=2))
        return
    for subset in ("keqa", "extension"):
        r = results[subset]
        print(f"{subset}: {r['questions']:,} questions from {r['candidates']:,} candidates in {r['rooms']:,} rooms; "
              f"{r['candidates_per_s']:,} candidates/s, {r['answer_sql_per_s']:,} answer programs/s; "
              f"balanced per {r['balanced_by']}; stages (s): {r['seconds']}")
    print(f"both subsets: {results['total_minutes']} min with {args.workers} workers")


if __name__ == "__main__":
    main()
