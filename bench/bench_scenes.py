"""Benchmark of the rooms: building and loading all 6,000 rooms with their ground-truth relations.

    python bench/bench_scenes.py [--variants 50] [--workers N] [--seed 0] [--json]

Works in a database of its own (keqa_bench_scenes) on the server keqa uses (the embedded one, or
KEQA_DATABASE_URL's), so the user's database is left alone. Prints:
- the wall time of `keqa scenes load` over all 120 FloorPlans (rooms built by N worker processes,
  written one transaction per FloorPlan, relations computed by the database);
- the wall time of recomputing every room's relations alone, and of refreshing the scene priors;
- what the rooms hold: objects by placement, relations by kind, the counting-answer distribution
  per room type, and how often the relations agree with the simulator's parent receptacles.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import Counter

import psycopg

from keqa.db import database_url, fresh_database, migrate
from keqa.scenes import loader, priors, relations, rooms, stats, thor


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=thor.VARIANTS)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--seed", type=int, default=rooms.DEFAULT_SEED)
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args()

    url = fresh_database(database_url(), "keqa_bench_scenes")
    migrate.migrate(url)
    out: dict = {"variants": args.variants, "workers": args.workers, "cpus": os.cpu_count()}
    with psycopg.connect(url, autocommit=True) as conn:
        report = loader.load(conn, None, args.variants, args.seed, args.workers, progress=not args.json)
        out.update(rooms=report.rooms, objects=dict(report.objects), relations=report.relations,
                   load_s=round(report.seconds, 1))

        ids = [r for (r,) in conn.execute("SELECT room_id FROM keqa.scene_rooms ORDER BY room_id")]
        started = time.perf_counter()
        for fp in thor.FLOORPLANS:
            batch = [r for r in ids if r.startswith(f"{thor.layout_id(fp)}_")]
            with conn.transaction():
                relations.compute(conn, batch)
        out["relations_alone_s"] = round(time.perf_counter() - started, 1)

        started = time.perf_counter()
        with conn.transaction():
            out["priors"] = priors.refresh(conn)
        out["priors_s"] = round(time.perf_counter() - started, 1)

        out["relations_by_kind"] = stats.summary(conn)["relations"]
        out["counts_by_room_type"] = {}
        for room_type, categories in stats.count_distribution(conn).items():
            total = sum(categories.values(), start=Counter())
            n = sum(total.values())
            out["counts_by_room_type"][room_type] = {str(k): round(total[k] / n, 3) for k in sorted(total)}
        out["related_counts"] = {rel: {str(k): v for k, v in sorted(c.items())}
                                 for rel, c in stats.related_count_distribution(conn).items()}
        agreement = relations.parent_agreement(conn)
        out["parent_agreement"] = {g: {"pairs": a["pairs"], "in_or_on": round(a["agreement"], 3),
                                       "same_parent": round(a["same_parent"], 3)} for g, a in agreement.items()}

    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{out['rooms']:,} rooms ({args.variants} variants of 120 FloorPlans), {args.workers} workers, "
          f"{out['cpus']} CPUs")
    print(f"build and load, relations included: {out['load_s']} s "
          f"({sum(out['objects'].values()):,} objects {out['objects']}, {out['relations']:,} relations)")
    print(f"relations alone, recomputed for every room: {out['relations_alone_s']} s")
    print(f"scene priors refresh: {out['priors_s']} s ({out['priors']:,} rows)")
    print(f"relations by kind: {out['relations_by_kind']}")
    for room_type, shares in out["counts_by_room_type"].items():
        print(f"counts per (room, category) in {room_type}: " + ", ".join(f"{k}: {v:.0%}" for k, v in shares.items()))
    for rel, c in out["related_counts"].items():
        print(f"objects of a category {rel} one object: {c}")
    for group, a in out["parent_agreement"].items():
        print(f"metadata parent agreement ({group}): {a['in_or_on']:.1%} in/on it by the relations, "
              f"{a['same_parent']:.1%} the computed parent, over {a['pairs']:,} objects")


if __name__ == "__main__":
    main()
