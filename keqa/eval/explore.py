"""``keqa eval explore``: the exploring agent against the full scan, on test rooms (record, then score).

Rooms: test rooms with questions, taken in an order stratified by room type (variant 0 of FloorPlans
26, 226, 326, 426, 27, ..., then variant 1, ...: every 4 rooms take each room type once), the first
``rooms``. Questions: the first question of each room in each subset asked (the paper's population),
with the dataset's programs (the model writes the same ones: keqa eval synth), gt perception by
default. The full scan, which does not depend on the question, is one finished scan of the room
with the same perception (reused: its path is recomputed from its steps, its wall time not measured).

Each policy explores each (room, question) into a new memory run and answers on it; the episode is a
row of keqa.episodes under the evaluation's name as soon as it finishes. An episode already recorded
under that name is not run again, so a stopped evaluation resumes, and a finished one re-scores
without rerunning (``--score-only``). Scoring reads the rows: answer accuracy against the dataset's
answer (keqa.answer.same) by question type, mean path length (metres) and frames, and the stop reasons.
"""

from __future__ import annotations

import csv
import io
import math
import statistics
import time
import zlib
from collections import Counter, defaultdict
from contextlib import contextmanager

import numpy as np

from keqa.answer import POLICY_NAMES, Programs, explore_and_answer, same
from keqa.db import database_url
from keqa.errors import BadInput, KeqaError
from keqa.eval.memory import test_rooms


def questions(conn, rooms: list[str], subsets: list[str]) -> list[tuple]:
    """(room, subset, question_id, question, answer_sql, plan_sql, qtype): the first question per room and subset."""
    rows = conn.execute(
        """SELECT DISTINCT ON (room_id, subset) room_id, subset, question_id, question, answer_sql, plan_sql, qtype
             FROM keqa.dataset_questions WHERE room_id = ANY(%s) AND subset = ANY(%s)
            ORDER BY room_id, subset, question_id""", (rooms, subsets)).fetchall()
    conn.commit()
    order = {r: n for n, r in enumerate(rooms)}
    return sorted(rows, key=lambda r: (order[r[0]], r[1]))


def wilson(right: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95% Wilson score interval of an accuracy, in percent."""
    if n == 0:
        return (math.nan, math.nan)
    p = right / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (100.0 * max(0.0, centre - half), 100.0 * min(1.0, centre + half))


BOOTSTRAP = 2000


def path_ratio(paths: list[float], reference: list[float], seed: int = 0) -> dict:
    """Mean path over the reference's mean path on the same questions, with a 95% bootstrap interval
    (questions resampled ``BOOTSTRAP`` times, seeded)."""
    a, b = np.asarray(paths, dtype=float), np.asarray(reference, dtype=float)
    if not len(a) or b.sum() <= 0:
        return {"ratio": None, "ci": [None, None]}
    draws = np.random.default_rng(seed).integers(0, len(a), size=(BOOTSTRAP, len(a)))
    ratios = a[draws].sum(axis=1) / np.maximum(b[draws].sum(axis=1), 1e-9)
    return {"ratio": float(a.sum() / b.sum()),
            "ci": [float(np.percentile(ratios, 2.5)), float(np.percentile(ratios, 97.5))]}


# Session advisory locks of the episodes being run (class; the key is a hash of what is run): a
# worker takes an episode only when it holds its lock and finds it not recorded, so workers side by
# side never run one twice. The full scans of a room share one key, so the room is scanned once and
# its other questions reuse that scan.
EPISODE_LOCKS = 1801810274


def _lock_of(name: str, q: tuple, policy: str) -> str:
    """What an episode's lock is named by (``claimed`` hashes it)."""
    return f"{name}/{q[0]}/full" if policy == "full" else f"{name}/{q[2]}/{policy}"


BACKENDS = ("local", "ray")


def check_backend(backend: str, address: str | None):
    """Refuse a backend keqa cannot use here, before any work; Ray's module where it is asked for."""
    if backend not in BACKENDS:
        raise BadInput(f"unknown backend {backend!r}", hint="--backend local (processes on this machine) or ray")
    if address is not None and backend != "ray":
        raise BadInput("--address names a Ray cluster: it goes with --backend ray",
                       hint="keqa eval explore --backend ray --address ADDR")
    if backend != "ray":
        return None
    try:
        import ray
    except ImportError:
        raise BadInput("--backend ray needs Ray, which is not installed", hint="pip install 'keqa[ray]'") from None
    return ray


def run(conn, name: str, policies: list[str], rooms: int = 20, subsets: tuple[str, ...] = ("keqa", "extension"),
        perception: str = "gt", max_steps: int | None = None, seed: int = 0, progress=None,
        limit: int | None = None, workers: int | None = None, backend: str = "local",
        address: str | None = None) -> int:
    """Record the episodes not recorded yet (at most ``limit`` of them), ``workers`` side by side: local
    processes, or Ray tasks (``backend='ray'``, on the cluster at ``address`` or a local Ray instance);
    how many were run."""
    ray = check_backend(backend, address)
    for p in policies:
        if p not in POLICY_NAMES:
            raise BadInput(f"unknown policy {p!r}", hint="policies: " + ", ".join(POLICY_NAMES))
    chosen = test_rooms(conn, rooms)
    qs = questions(conn, chosen, list(subsets))
    conn.commit()
    todo = [(q, p) for q in qs for p in policies]       # every policy on a question, then the next: a stopped run compares
    if ray is not None:
        return _run_ray(ray, conn, name, todo, perception, max_steps, seed, progress, limit, workers, address)
    if (workers or 1) <= 1:
        return _work(conn, name, todo, perception, max_steps, seed, progress, limit)
    return side_by_side(workers, limit, _work_printing, (name, todo, perception, max_steps, seed, progress is not None))


_left = None


def _share(left) -> None:
    global _left
    _left = left


def side_by_side(workers: int, limit: int | None, target, args: tuple) -> int:
    """``workers`` processes, each running ``target(conn, *args)`` on a connection of its own to this
    database, sharing one count of the episodes they may still run (``limit``; ``take_one`` draws
    from it); the episodes they ran. ``target`` claims what it runs, so none is run twice."""
    import multiprocessing

    context = multiprocessing.get_context("spawn")
    left = context.Value("i", -1 if limit is None else limit)      # episodes the workers may still run (-1: any)
    with context.Pool(workers, initializer=_share, initargs=(left,)) as pool:
        return sum(pool.starmap(_in_worker, [(database_url(), target, args)] * workers))


def _in_worker(url, target, args) -> int:
    with _connect_to(url) as conn:
        return target(conn, *args)


def _work_printing(conn, name, todo, perception, max_steps, seed, verbose) -> int:
    """A worker's share of the episodes, each said in a line where ``verbose``."""
    progress = None
    if verbose:
        def progress(done, total, q, p, out):
            print(f"[{done}/{total}] {q[0]} {q[1]} {p}: {episode_line(out)}", flush=True)
    return _work(conn, name, todo, perception, max_steps, seed, progress, None)


def run_rooms(conn, rooms_of, args: tuple, workers: int | None, limit: int | None, progress) -> int:
    """``rooms_of(conn, *args, progress, limit)`` here, or in ``workers`` processes side by side, each
    claiming the rooms it runs (a worker prints each episode's line where ``progress`` was given)."""
    if (workers or 1) > 1:
        return side_by_side(workers, limit, rooms_of, (*args, progress is not None))
    return rooms_of(conn, *args, progress, limit)


def episode_printer(progress, line):
    """A rooms function's ``progress``: a callback stays; True (a worker process) prints each episode's
    ``line(...)``; False is none."""
    if progress is True:
        return lambda *a: print(line(*a), flush=True)
    return None if progress is False else progress


@contextmanager
def claimed(conn, what: str):
    """Whether this session holds the lock of ``what`` (a room of an evaluation, say) for the block:
    False where another session holds it (it runs that now)."""
    key = zlib.crc32(what.encode()) - (1 << 31)
    mine = conn.execute("SELECT pg_try_advisory_lock(%s, %s)", (EPISODE_LOCKS, key)).fetchone()[0]
    conn.commit()
    try:
        yield mine
    finally:
        if mine:
            conn.execute("SELECT pg_advisory_unlock(%s, %s)", (EPISODE_LOCKS, key))
            conn.commit()


def _connect_to(url: str):
    """A worker's connection to the database at ``url``, the one the evaluation was started on. The URL
    becomes the process's KEQA_DATABASE_URL, so every connection an episode opens (the simulator's too)
    goes there, and a worker never starts a server of its own."""
    import os

    from keqa.db import connect

    os.environ["KEQA_DATABASE_URL"] = url
    return connect(url)


def episode_line(out: dict) -> str:
    """An episode's outcome in one line: answer, stop reason, path, frames, wall time."""
    return (f"{out['answer']} ({out['stop_reason']}, {out['path_m']:.2f} m, {out['frames']} frames, "
            f"{out['wall_s']:.1f} s)")


def take_one(limit: int | None, ran: int) -> bool:
    """Whether one more episode may run (``limit`` for this process, or the workers' shared count)."""
    if _left is None:
        return limit is None or ran < limit
    with _left.get_lock():
        if _left.value == 0:
            return False
        if _left.value > 0:
            _left.value -= 1
        return True


def _pending(conn, name: str, todo: list) -> list[tuple]:
    """(position, question, policy) of the episodes of ``todo`` not recorded under ``name``."""
    done = set(conn.execute("SELECT question_id, policy FROM keqa.episodes WHERE evaluation = %s",
                            (name,)).fetchall())
    conn.commit()
    return [(n, q, p) for n, (q, p) in enumerate(todo) if (q[2], p) not in done]


# What trying an episode gave, where it did not run it.
HELD = "held"            # another session holds its lock: it runs it, or the room's full scan, now
RECORDED = "recorded"    # another session finished it since this one looked
STOP = "stop"            # the limit is reached


def _try(conn, name, q, p, perception, max_steps, seed, may_run) -> dict | str:
    """Run one episode where this session holds its lock, finds it not recorded, and ``may_run()``
    says one more may run: its outcome (the episode's row), or HELD, RECORDED or STOP. The one claim
    of an episode, for local processes and Ray tasks alike."""
    with claimed(conn, _lock_of(name, q, p)) as mine:
        if not mine:
            return HELD
        if conn.execute("SELECT 1 FROM keqa.episodes WHERE evaluation = %s AND question_id = %s "
                        "AND policy = %s", (name, q[2], p)).fetchone() is not None:
            conn.commit()
            return RECORDED
        conn.commit()
        if not may_run():
            return STOP
        return explore_and_answer(conn, q[0], q[3], Programs(q[4], q[5]), policy=p, perception=perception,
                                  max_steps=max_steps, seed=seed, evaluation=name, question_id=q[2],
                                  reuse_scan=True)


def _work(conn, name, todo, perception, max_steps, seed, progress, limit) -> int:
    ran = 0
    while True:
        pending = _pending(conn, name, todo)
        if not pending:
            return ran
        took = False
        for n, q, p in pending:
            out = _try(conn, name, q, p, perception, max_steps, seed, lambda: take_one(limit, ran))
            if out == STOP:
                return ran
            if isinstance(out, dict):
                ran += 1
                took = True
                if progress is not None:
                    progress(n + 1, len(todo), q, p, out)
        if not took:
            time.sleep(1.0)         # what is left is held by other workers: look again when one finishes


# ---- Ray: the driver hands out episodes, a task runs one -----------------------------------------

def _run_ray(ray, conn, name, todo, perception, max_steps, seed, progress, limit, workers, address) -> int:
    """The episodes as Ray tasks, ``workers`` of them in flight (default: a local instance's one, or the
    cluster's CPUs). The driver hands them out, so it counts the limit; never two of one lock at once
    (a room's full scans go one after the other, as local processes take them); each task claims its
    episode as a local process does (``_try``), so a second evaluation beside this one runs none twice.
    Every task speaks to the driver's database, by its URL."""
    import logging
    from collections import deque

    url = database_url()
    quiet = {"log_to_driver": False, "logging_level": logging.WARNING}
    if address is not None:
        ray.init(address=address, **quiet)
    else:
        # "local": a new instance of keqa's own, even where `ray start` left one running on this machine
        ray.init(address="local", num_cpus=workers or 1, include_dashboard=False, **quiet)
    try:
        slots = workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        task = ray.remote(num_cpus=1, max_retries=0)(_ray_episode)
        queue = deque(_pending(conn, name, todo))
        ran, flying, holding, retry = 0, {}, set(), {}
        while queue or flying:
            now = time.monotonic()
            for n, q, p in list(queue):
                if len(flying) >= slots or (limit is not None and ran + len(flying) >= limit):
                    break
                key = _lock_of(name, q, p)
                if key in holding or retry.get(n, 0.0) > now:
                    continue
                queue.remove((n, q, p))
                holding.add(key)
                flying[task.remote(url, name, q, p, perception, max_steps, seed)] = (n, q, p), key
            if not flying:
                if not queue or (limit is not None and ran >= limit):
                    break
                time.sleep(1.0)     # what is left is held by another evaluation's process: look again
                continue
            [ref], _ = ray.wait(list(flying), num_returns=1)
            (n, q, p), key = flying.pop(ref)
            holding.discard(key)
            out = _ray_result(ray, ref)
            if isinstance(out, dict):
                ran += 1
                if progress is not None:
                    progress(n + 1, len(todo), q, p, out)
            elif out == HELD:
                queue.append((n, q, p))
                retry[n] = time.monotonic() + 1.0
        return ran
    finally:
        ray.shutdown()


def _ray_episode(url, name, q, p, perception, max_steps, seed):
    """A Ray task: try one episode (``_try``) on the database at ``url``, the driver's."""
    with _connect_to(url) as conn:
        return _try(conn, name, q, p, perception, max_steps, seed, lambda: True)


def _ray_result(ray, ref):
    """A task's result; what failed in it, as keqa says it where the task ran."""
    import psycopg

    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as err:
        if isinstance(err.cause, (KeqaError, psycopg.Error)):
            raise err.cause from None
        raise
    except ray.exceptions.RayError as err:
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise KeqaError(f"a Ray task was lost: {reason}",
                        hint="the episodes recorded stay: run the evaluation again to go on") from None


def score(conn, name: str) -> dict:
    rows = conn.execute(
        """SELECT e.policy, q.subset, q.qtype, e.answer, q.answer, e.path_m, e.moves, e.frames, e.stop_reason,
                  e.wall_s, e.decisions, e.room_id
             FROM keqa.episodes e JOIN keqa.dataset_questions q USING (question_id)
            WHERE e.evaluation = %s ORDER BY e.episode_id""", (name,)).fetchall()
    conn.commit()
    if not rows:
        raise BadInput(f"no episodes recorded under {name!r}", hint="keqa eval explore --name NAME runs them")
    by = defaultdict(list)
    for r in rows:
        by[r[0]].append(r)
    # each policy on the (room, subset) pairs the full scan has too, where it was run: the rows compare
    reference = {(r[11], r[1]) for r in by.get("full", [])}
    out = {"evaluation": name, "policies": {}}
    for policy, v in by.items():
        v = [r for r in v if not reference or (r[11], r[1]) in reference]
        if not v:
            continue
        right = [same(r[3], r[4]) for r in v]
        per_type = defaultdict(list)
        for r, ok in zip(v, right):
            per_type[r[2]].append(ok)
        decisions = [d for r in v for d in (r[10] or [])[1:]]    # the first decision is the look-around
        out["policies"][policy] = {
            "episodes": len(v), "rooms": len({r[11] for r in v}), "accuracy": 100.0 * sum(right) / len(v),
            "accuracy_ci": list(wilson(sum(right), len(v))),
            "by_type": {t: 100.0 * sum(x) / len(x) for t, x in sorted(per_type.items())},
            "by_subset": {s: 100.0 * sum(ok for r, ok in zip(v, right) if r[1] == s) / max(1, sum(r[1] == s for r in v))
                          for s in sorted({r[1] for r in v})},
            "path_m": statistics.fmean(r[5] for r in v), "moves": statistics.fmean(r[6] for r in v),
            "frames": statistics.fmean(r[7] for r in v), "stop_reasons": dict(Counter(r[8] for r in v)),
            "episode_wall_s_median": statistics.median(r[9] for r in v),
            "decision_s_median": statistics.median(decisions) if decisions else None}
    # and all of them on the pairs every policy has: one table whose rows compare
    common = set.intersection(*({(r[11], r[1]) for r in v} for v in by.values()))
    out["common"] = {"pairs": len(common), "rooms": sorted({k[0] for k in common}), "policies": {}}
    on = {policy: {(r[11], r[1]): r for r in v if (r[11], r[1]) in common} for policy, v in by.items()}
    keys = sorted(common)
    for policy, rows in on.items():
        if not rows:
            continue
        right = sum(same(rows[k][3], rows[k][4]) for k in keys)
        out["common"]["policies"][policy] = {
            "accuracy": 100.0 * right / len(keys), "accuracy_ci": list(wilson(right, len(keys))),
            "path_m": statistics.fmean(rows[k][5] for k in keys), "frames": statistics.fmean(rows[k][7] for k in keys),
            "path_vs_full": path_ratio([rows[k][5] for k in keys], [on["full"][k][5] for k in keys])
            if "full" in on and on["full"] else {"ratio": None, "ci": [None, None]}}
    return out


COLUMNS = ("policy", "rooms", "questions", "existence", "counting", "comparing", "enumerating", "all", "all 95% CI",
           "path m", "path / full scan (95% CI)", "frames", "stop reasons", "episode s (median)", "decision s (median)")


def _number(v, digits: int = 1) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


def table_rows(report: dict) -> list[list[str]]:
    """The score as rows of COLUMNS: every policy on the questions all of them finished (so rows compare)."""
    rows = []
    common = report["common"]["policies"]
    for policy, r in report["policies"].items():
        c = common.get(policy, {})
        ratio = c.get("path_vs_full", {})
        rows.append([policy, str(r["rooms"]), str(r["episodes"]),
                     *[_number(r["by_type"].get(t)) for t in COLUMNS[3:7]], _number(r["accuracy"]),
                     "–".join(_number(x) for x in r["accuracy_ci"]), _number(r["path_m"], 2),
                     "–" if ratio.get("ratio") is None else
                     f"{ratio['ratio']:.2f} ({ratio['ci'][0]:.2f}–{ratio['ci'][1]:.2f})",
                     _number(r["frames"], 0), ", ".join(f"{k} {v}" for k, v in r["stop_reasons"].items()),
                     _number(r["episode_wall_s_median"]), _number(r["decision_s_median"], 2)])
    return rows


def markdown(report: dict) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(row) + " |" for row in table_rows(report)]
    return "\n".join(lines) + "\n"


def csv_text(report: dict) -> str:
    out = io.StringIO()
    writer = csv.writer(out)
    writer.writerow(COLUMNS)
    writer.writerows(table_rows(report))
    return out.getvalue()
