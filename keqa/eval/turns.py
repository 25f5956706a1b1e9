"""``keqa eval turns``: several questions in turn in one room (the paper's multi-turn protocol).

Per test room (stratified by room type, as ``keqa eval explore`` takes them), the room's first
``turns`` questions of a subset are asked one after another by the exploring agent: the first
explores a new memory run, each later one takes the run the question before it finished further
(``keqa ask --explore --run RUN``), so a question whose regions memory has observed already costs
little or nothing. Each episode is a row of keqa.episodes under the evaluation's name as it
finishes; a stopped evaluation goes on from the room's last recorded turn, with that turn's run.

Scoring reads the rows. For N questions in turn (1, 2, 3, 4, 5 and 10, as the paper, up to
``turns``), on the rooms with N turns recorded: the accuracy of the N answers, the mean path per
question (the first N episodes' paths over N), and the speed-up: the path of one question over the
mean path per question of N, with a 95% bootstrap interval over rooms.
"""

from __future__ import annotations

import math
import statistics
from collections import defaultdict

import numpy as np

from keqa.answer import POLICY_NAMES, Programs, explore_and_answer, same
from keqa.errors import BadInput
from keqa.eval.explore import claimed, episode_line, episode_printer, path_ratio, run_rooms, take_one, wilson
from keqa.eval.memory import test_rooms

SETTINGS = (1, 2, 3, 4, 5, 10)


def room_questions(conn, room: str, subset: str, turns: int) -> list[tuple]:
    """(question_id, question, answer_sql, plan_sql): the room's first ``turns`` questions of ``subset``."""
    rows = conn.execute("SELECT question_id, question, answer_sql, plan_sql FROM keqa.dataset_questions "
                        "WHERE room_id = %s AND subset = %s ORDER BY question_id LIMIT %s",
                        (room, subset, turns)).fetchall()
    conn.commit()
    return rows


def _recorded(conn, name: str, room: str) -> list[tuple]:
    rows = conn.execute("SELECT question_id, run_id FROM keqa.episodes WHERE evaluation = %s AND room_id = %s "
                        "ORDER BY episode_id", (name, room)).fetchall()
    conn.commit()
    return rows


def run(conn, name: str, rooms: int = 20, turns: int = 10, subset: str = "keqa", policy: str = "mcts",
        perception: str = "gt", max_steps: int | None = None, seed: int = 0, progress=None,
        limit: int | None = None, workers: int | None = None) -> int:
    """Record the turns not recorded yet (at most ``limit`` episodes), ``workers`` processes side by side
    (each room's turns run by one of them); how many it ran."""
    if policy not in POLICY_NAMES or policy == "full":
        raise BadInput(f"questions in turn need an exploring policy, not {policy!r}",
                       hint="--policy mcts, greedy or frontier")
    if turns < 1:
        raise BadInput("--turns is at least 1")
    args = (name, rooms, turns, subset, policy, perception, max_steps, seed)
    return run_rooms(conn, _rooms, args, workers, limit, progress)


def line(room: str, turn: int, total: int, out: dict) -> str:
    return f"{room} question {turn}/{total}: {episode_line(out)}"


def _rooms(conn, name, rooms, turns, subset, policy, perception, max_steps, seed, progress, limit=None) -> int:
    """The rooms no other process holds, each claimed while its turns run. ``progress``: a callback, or
    True (a worker process: print each episode's line)."""
    progress = episode_printer(progress, line)
    ran = 0
    for room in test_rooms(conn, rooms):
        with claimed(conn, f"{name}/{room}") as mine:
            if not mine:
                continue
            qs = room_questions(conn, room, subset, turns)
            done = _recorded(conn, name, room)
            if [d[0] for d in done] != [q[0] for q in qs[:len(done)]]:
                raise BadInput(f"evaluation {name!r} holds other questions for {room} than its first {turns}",
                               hint="give the evaluation another --name")
            run_id = done[-1][1] if done else None
            for t in range(len(done), len(qs)):
                if not take_one(limit, ran):
                    return ran
                q = qs[t]
                out = explore_and_answer(conn, room, q[1], Programs(q[2], q[3]), policy=policy,
                                         perception=perception, max_steps=max_steps, seed=seed, evaluation=name,
                                         question_id=q[0], extend=run_id)
                run_id = out["run"]
                ran += 1
                if progress is not None:
                    progress(room, t + 1, len(qs), out)
    return ran


def score(conn, name: str, seed: int = 0) -> dict:
    rows = conn.execute(
        """SELECT e.room_id, e.answer, q.answer, e.path_m, e.frames, e.policy
             FROM keqa.episodes e JOIN keqa.dataset_questions q USING (question_id)
            WHERE e.evaluation = %s ORDER BY e.episode_id""", (name,)).fetchall()
    conn.commit()
    if not rows:
        raise BadInput(f"no episodes recorded under {name!r}", hint="keqa eval turns --name NAME runs them")
    by_room: dict[str, list[tuple]] = defaultdict(list)
    for r in rows:
        by_room[r[0]].append(r)
    most = max(len(v) for v in by_room.values())
    out = {"evaluation": name, "policy": sorted({r[5] for r in rows}), "rooms": len(by_room), "settings": {}}
    for n in [s for s in SETTINGS if s <= most]:
        rooms = sorted(room for room, v in by_room.items() if len(v) >= n)
        right = [same(r[1], r[2]) for room in rooms for r in by_room[room][:n]]
        one = np.array([by_room[room][0][3] for room in rooms])
        per_question = np.array([statistics.fmean(r[3] for r in by_room[room][:n]) for room in rooms])
        out["settings"][n] = {
            "rooms": len(rooms), "episodes": len(right), "accuracy": 100.0 * sum(right) / len(right),
            "accuracy_ci": list(wilson(sum(right), len(right))),
            "path_per_question_m": float(per_question.mean()),
            "frames_per_question": statistics.fmean(r[4] for room in rooms for r in by_room[room][:n]),
            **_speed_up(one, per_question, seed)}
    return out


def _speed_up(one: np.ndarray, per_question: np.ndarray, seed: int) -> dict:
    """The path of one question over the mean path per question, and its 95% bootstrap interval (rooms
    resampled): the inverse of the path ratio and its interval."""
    r = path_ratio(per_question.tolist(), one.tolist(), seed)
    if not r["ratio"] or not r["ci"][0]:
        return {"speed_up": None, "speed_up_ci": [None, None]}
    return {"speed_up": 1.0 / r["ratio"], "speed_up_ci": [1.0 / r["ci"][1], 1.0 / r["ci"][0]]}


COLUMNS = ("questions in turn", "rooms", "answers", "accuracy", "95% CI", "path per question (m)",
           "frames per question", "speed-up (95% CI)")


def markdown(report: dict) -> str:
    def n(v, d=1):
        return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{d}f}"

    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for k, s in report["settings"].items():
        lines.append(f"| {k} | {s['rooms']} | {s['episodes']} | {n(s['accuracy'])} | "
                     f"{n(s['accuracy_ci'][0])}–{n(s['accuracy_ci'][1])} | {n(s['path_per_question_m'], 2)} | "
                     f"{n(s['frames_per_question'], 0)} | {n(s['speed_up'], 2)} "
                     f"({n(s['speed_up_ci'][0], 2)}–{n(s['speed_up_ci'][1], 2)}) |")
    return "\n".join(lines) + "\n"
