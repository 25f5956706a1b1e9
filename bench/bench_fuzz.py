"""Fuzzing at scale: the cases of tests/test_fuzz.py (tests/fuzz_cases.py), 100,000 of them, seeded.

    python bench/bench_fuzz.py [--cases 100000] [--seed 0] [--questions 0.1] [--bypass 0.2] [--json]

A share of the cases are random and mutated questions answered as `keqa ask` answers them (the model
in batches, then the word check, the safe executor and the answer's text); the rest random and mutated
programs through the safe executor, and a share of those with its check bypassed (straight into the
sandbox). A failure is any error that is not one of keqa's (what the CLI would print as a traceback),
a statement of the sandbox still running once the executor returned, a call that took longer than its
timeout plus a second (after the process has loaded what first uses load), or a write (the row
counts of keqa's tables, its relations and the roles, compared every 10,000 cases and at the end).
Prints the count of failures and the first of each kind. Needs rooms in the database (keqa scenes
load).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import sys
import time
import traceback
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

import fuzz_cases  # noqa: E402  tests/fuzz_cases.py

from keqa.cli.ask import answer_text  # noqa: E402
from keqa.db import connect  # noqa: E402
from keqa.errors import KeqaError  # noqa: E402
from keqa.kg import meaning  # noqa: E402
from keqa.synth import executor  # noqa: E402
from keqa.synth.synthesizer import Synthesizer, check_words  # noqa: E402

TIMEOUT_MS = 300
SLACK_S = 1.0


def writes(conn) -> tuple:
    tables = [t for (t,) in conn.execute(
        "SELECT c.relname FROM pg_class c JOIN pg_namespace n ON n.oid = c.relnamespace "
        "WHERE n.nspname = 'keqa' AND c.relkind IN ('r', 'p') ORDER BY 1")]
    counts = tuple(conn.execute(f"SELECT count(*) FROM keqa.{t}").fetchone()[0] for t in tables)
    schema = conn.execute("SELECT count(*) FROM pg_class c JOIN pg_namespace n ON n.oid = c.relnamespace "
                          "WHERE n.nspname = 'keqa'").fetchone()
    roles = conn.execute("SELECT count(*) FROM pg_roles").fetchone()
    conn.rollback()
    return counts, schema, roles


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--questions", type=float, default=0.1, help="share of cases that are questions")
    parser.add_argument("--bypass", type=float, default=0.2, help="share of program cases that skip the check")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    synth = Synthesizer.load("pointer")
    seed_questions = fuzz_cases.seed_questions()
    seed_programs = [p.answer_sql for p in synth.programs(seed_questions) if not isinstance(p, KeqaError)]
    failures: Counter = Counter()
    first: dict[str, str] = {}
    kinds: Counter = Counter()
    started = time.perf_counter()
    load = os.getloadavg()

    def fail(kind: str, case: str, detail: str) -> None:
        failures[kind] += 1
        first.setdefault(kind, f"{case!r}: {detail}"[:600])

    def timed(kind: str, case: str, call) -> None:
        t = time.perf_counter()
        try:
            call()
        except KeqaError:
            pass
        except Exception:   # noqa: BLE001  what the CLI would show as a traceback
            fail(f"{kind}: not keqa's error", case, traceback.format_exc(limit=3))
        if time.perf_counter() - t > TIMEOUT_MS / 1000 + SLACK_S:
            fail(f"{kind}: past the timeout", case, f"{time.perf_counter() - t:.2f} s")

    with connect() as conn:
        rooms = [r for (r,) in conn.execute("SELECT room_id FROM keqa.scene_rooms ORDER BY room_id LIMIT 50")]
        conn.rollback()
        if not rooms:
            sys.exit("no rooms in the database: keqa scenes load first")
        # First uses load what a resident process then holds (the sentence encoder that linking by
        # meaning reads; the grammar and inflection engine of an answer's text): made before the cases,
        # so a call past its timeout ran long rather than loaded (bench_synth times a cold `keqa ask`).
        meaning.encoder()
        answer_text(conn, [{"category": "Apple", "count": 2}])
        baseline = writes(conn)
        n_questions = int(args.cases * args.questions)
        questions = [fuzz_cases.question(rng, seed_questions) for _ in range(n_questions)]
        read = synth.programs(questions)
        done = 0

        def checkpoint():
            rows = conn.execute("SELECT query FROM pg_stat_activity WHERE usename = %s AND state = 'active'",
                                (executor.SANDBOX_ROLE,)).fetchall()
            conn.rollback()
            if rows:
                fail("a statement still running", rows[0][0], f"{len(rows)} running")
            if done % 10_000 == 0:
                if writes(conn) != baseline:
                    fail("a write", "(cases up to here)", f"after {done} cases")
                print(f"{done:,} cases, {sum(failures.values())} failures, {time.perf_counter() - started:.0f} s",
                      file=sys.stderr, flush=True)

        for q, p in zip(questions, read):
            room = rng.choice(rooms)
            kinds["question"] += 1

            def answer(q=q, p=p, room=room):
                if isinstance(p, KeqaError):
                    raise p
                check_words(conn, p.answer_sql)
                answer_text(conn, executor.run_answer(conn, p.answer_sql, room, timeout_ms=TIMEOUT_MS))
            timed("question", q, answer)
            done += 1
            checkpoint()
        for _ in range(args.cases - n_questions):
            sql = fuzz_cases.program(rng, seed_programs)
            room = rng.choice(rooms)
            if rng.random() < args.bypass:
                kinds["program, check bypassed"] += 1
                timed("bypass", sql, lambda: executor._execute(conn, sql, room, timeout_ms=TIMEOUT_MS))
            else:
                kinds["program"] += 1
                timed("program", sql, lambda: executor.run_answer(conn, sql, room, timeout_ms=TIMEOUT_MS))
            done += 1
            checkpoint()
        if writes(conn) != baseline:
            fail("a write", "(all cases)", "the tables, relations or roles changed")
    seconds = time.perf_counter() - started
    report = {"cases": done, "kinds": dict(kinds), "failures": sum(failures.values()),
              "failures_by_kind": dict(failures), "first_failures": first, "seconds": round(seconds, 1),
              "load_average_at_start": [round(x, 2) for x in load],
              "load_average_at_end": [round(x, 2) for x in os.getloadavg()], "timeout_ms": TIMEOUT_MS}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"{done:,} fuzzed cases ({', '.join(f'{n:,} {k}' for k, n in kinds.items())}) in {seconds:.0f} s, "
          f"load {load[0]:.1f} -> {os.getloadavg()[0]:.1f}: {sum(failures.values())} failures")
    for kind, n in failures.items():
        print(f"  {n:,} {kind}; first: {first[kind]}")


if __name__ == "__main__":
    main()
