"""Benchmark of answering: the model, the answer program on PostgreSQL, and `keqa ask` end to end.

    python bench/bench_synth.py [--questions 1000] [--seed 0] [--json]

On a seeded sample of test questions (both subsets): the shipped model's inference latency per
question (one question at a time, CPU, as `keqa ask` runs it), the latency of its answer program
on PostgreSQL (alone, and through the safe executor: check, read-only role, rolled back), and the wall time
of `keqa ask` as a user runs it, cold (a new process: alone, Python, torch and the model load; and
with a `keqa serve` of the bench's own running) and warm (the model loaded, a question answered
in-process). Needs the rooms and the dataset; run it with no `keqa serve` of your own running.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import subprocess
import sys
import time

from keqa.db import connect
from keqa.errors import BadInput
from keqa.synth import executor
from keqa.synth.synthesizer import Synthesizer, check_words
from keqa.synth.train import load_examples
from latency import summary  # bench/latency.py, beside this script

FLOOR_SQL = "SELECT count(*) FROM keqa.scene_graph_relations WHERE relation = 'near'"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--questions", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with connect() as conn:
        examples = load_examples(conn, "test")
    sample = random.Random(args.seed).sample(examples, min(args.questions, len(examples)))
    synth = Synthesizer.load("pointer")
    synth.programs([sample[0].question])  # warm-up

    inference, sql, raw, floor, programs, answered = [], [], [], [], [], []
    with connect() as conn:
        for e in sample:
            t = time.perf_counter()
            p = synth.programs([e.question])[0]
            inference.append((time.perf_counter() - t) * 1000)
            try:   # a question keqa refuses (a word it cannot read or link) has no program to run
                if isinstance(p, BadInput):
                    raise p
                check_words(conn, p.answer_sql)
            except BadInput:
                continue
            answered.append(e)
            programs.append(p)
    refused = len(sample) - len(answered)
    sample = answered
    right = 0
    with connect() as conn:
        for e, p in zip(sample, programs):
            t = time.perf_counter()
            answer = executor.run_answer(conn, p.answer_sql, e.room)
            sql.append((time.perf_counter() - t) * 1000)
            right += answer == e.answer
        for e, p in zip(sample, programs):   # the program alone on PostgreSQL, the room set beforehand
            conn.execute("SELECT set_config('keqa.room', %s, false)", (e.room,))
            t = time.perf_counter()
            conn.execute(p.answer_sql).fetchone()
            raw.append((time.perf_counter() - t) * 1000)
            t = time.perf_counter()      # PostgreSQL's floor beside it: one indexed read of the room's graph
            conn.execute(FLOOR_SQL).fetchone()
            floor.append((time.perf_counter() - t) * 1000)
        conn.rollback()

    e = sample[0]
    ask = [sys.executable, "-m", "keqa", "ask", e.question, "--scene", e.room]

    def cold_asks() -> list[float]:
        times = []
        for _ in range(3):
            t = time.perf_counter()
            subprocess.run(ask, check=True, capture_output=True)
            times.append(time.perf_counter() - t)
        return times

    cold = cold_asks()   # alone: Python, torch and the model load in the new process
    server = subprocess.Popen([sys.executable, "-m", "keqa", "serve"], stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True)
    try:   # a new process asks the resident keqa serve (None: it did not start, e.g. a keqa without it)
        served = cold_asks() if server.stdout.readline().startswith("keqa serves") else None
    finally:
        server.terminate()
        server.wait()
    warm = []
    with connect() as conn:
        for e in sample[:100]:
            t = time.perf_counter()
            p = synth.one(e.question)
            check_words(conn, p.answer_sql)
            executor.run_answer(conn, p.answer_sql, e.room)
            warm.append((time.perf_counter() - t) * 1000)

    figures = {
        "questions": len(sample) + refused, "refused": refused, "answered_right": right,
        "model_inference": summary(inference), "answer_sql_on_postgres": summary(raw),
        "floor_near_pairs": summary(floor),
        "answer_sql_through_executor": summary(sql),
        "ask_cold_s": round(statistics.median(cold), 2), "ask_cold_served_s": served and round(statistics.median(served), 2),
        "ask_warm": summary(warm),
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"{figures['questions']} test questions (seed {args.seed}): {refused} refused (words keqa cannot read or link), {right} of "
          f"the {len(sample)} others answered right on the ground-truth graphs")
    print(f"model inference per question: median {figures['model_inference']['median_ms']} ms, "
          f"p99 {figures['model_inference']['p99_ms']} ms (CPU, one question at a time)")
    print(f"answer SQL on PostgreSQL: median {figures['answer_sql_on_postgres']['median_ms']} ms, "
          f"p99 {figures['answer_sql_on_postgres']['p99_ms']} ms (PostgreSQL's floor beside it, a room's near-pair "
          f"count: median {figures['floor_near_pairs']['median_ms']} ms)")
    print(f"answer SQL through the safe executor (check, read-only role, rollback): median "
          f"{figures['answer_sql_through_executor']['median_ms']} ms, p99 {figures['answer_sql_through_executor']['p99_ms']} ms")
    print(f"keqa ask end to end: cold {figures['ask_cold_s']} s (a new process, alone), cold with keqa serve "
          f"running {figures['ask_cold_served_s']} s, warm median {figures['ask_warm']['median_ms']} ms, "
          f"p99 {figures['ask_warm']['p99_ms']} ms")


if __name__ == "__main__":
    main()
