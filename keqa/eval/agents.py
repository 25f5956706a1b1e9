"""``keqa eval agents``: several agents in one room, one memory (the paper's multi-agent protocol).

Per test room (stratified by room type, as ``keqa eval explore`` takes them), the room's first
question of a subset is explored for by 1, 2, ... agents together (keqa.agent.explore(agents=N)),
each count a new memory run (one agent's episode, where another evaluation recorded it with the same
settings, is that one: keqa.answer.explore_and_answer's ``reuse_episode``); the episode's path is the
longest agent's (they move at the same time) and the row keeps every agent's. Episodes are rows of
keqa.episodes under the evaluation's name as they finish, one per (question, policy, agents): a
stopped evaluation goes on with those not recorded, a finished one re-scores (``--score-only``).

Scoring reads the rows. Per number of agents N, on the rooms with both N agents and one recorded:
the accuracy (95% Wilson interval), its difference from one agent's, the mean longest path, and the
speed-up: one agent's mean path over N agents' mean longest path, with a 95% bootstrap interval
over rooms.
"""

from __future__ import annotations

import statistics

import numpy as np

from keqa.agent import MAX_AGENTS
from keqa.answer import POLICY_NAMES, Programs, explore_and_answer, same
from keqa.errors import BadInput
from keqa.eval.explore import _number, claimed, episode_line, episode_printer, run_rooms, take_one, wilson
from keqa.eval.memory import test_rooms
from keqa.eval.turns import _speed_up, room_questions

SETTINGS = (1, 2, 3, 4, 5)


def parse_agents(text: str) -> list[int]:
    """"1,2,3,4,5" → [1, 2, 3, 4, 5]; each 1 to MAX_AGENTS, one agent always among them (the reference)."""
    try:
        counts = sorted({int(v) for v in text.split(",") if v.strip()})
    except ValueError:
        raise BadInput(f"--agents is a list of agent counts like 1,2,5, not {text!r}") from None
    if not counts or not all(1 <= n <= MAX_AGENTS for n in counts):
        raise BadInput(f"--agents counts are 1 to {MAX_AGENTS}, not {text!r}")
    return counts if 1 in counts else [1, *counts]


def _recorded(conn, name: str, question_id: str, policy: str) -> set[int]:
    rows = conn.execute("SELECT agents FROM keqa.episodes WHERE evaluation = %s AND question_id = %s AND policy = %s",
                        (name, question_id, policy)).fetchall()
    conn.commit()
    return {r[0] for r in rows}


def run(conn, name: str, rooms: int = 20, agents: tuple[int, ...] = SETTINGS, subset: str = "keqa",
        policy: str = "mcts", perception: str = "gt", max_steps: int | None = None, seed: int = 0, progress=None,
        limit: int | None = None, workers: int | None = None) -> int:
    """Record the episodes not recorded yet (at most ``limit``), ``workers`` processes side by side (each
    room run by one of them); how many it ran."""
    if policy not in POLICY_NAMES or policy == "full":
        raise BadInput(f"several agents explore with a planner, not {policy!r}", hint="--policy mcts, greedy or frontier")
    args = (name, rooms, agents, subset, policy, perception, max_steps, seed)
    return run_rooms(conn, _rooms, args, workers, limit, progress)


def line(room: str, n: int, out: dict) -> str:
    return f"{room} with {n} agent{'s' if n > 1 else ''}: {episode_line(out)}"


def _rooms(conn, name, rooms, agents, subset, policy, perception, max_steps, seed, progress, limit=None) -> int:
    """The rooms no other process holds, each claimed while its episodes run. ``progress``: a callback,
    or True (a worker process: print each episode's line)."""
    progress = episode_printer(progress, line)
    ran = 0
    for room in test_rooms(conn, rooms):
        qs = room_questions(conn, room, subset, 1)
        if not qs:
            continue
        q = qs[0]
        with claimed(conn, f"{name}/{room}") as mine:
            if not mine:
                continue
            done = _recorded(conn, name, q[0], policy)
            for n in agents:
                if n in done:
                    continue
                if not take_one(limit, ran):
                    return ran
                out = explore_and_answer(conn, room, q[1], Programs(q[2], q[3]), policy=policy, perception=perception,
                                         max_steps=max_steps, seed=seed, evaluation=name, question_id=q[0], agents=n,
                                         reuse_episode=n == 1)
                ran += 1
                if progress is not None:
                    progress(room, n, out)
    return ran


def score(conn, name: str, seed: int = 0) -> dict:
    rows = conn.execute(
        """SELECT e.room_id, e.agents, e.answer, q.answer, e.path_m, e.frames, e.policy, e.agent_paths_m
             FROM keqa.episodes e JOIN keqa.dataset_questions q USING (question_id)
            WHERE e.evaluation = %s ORDER BY e.episode_id""", (name,)).fetchall()
    conn.commit()
    if not rows:
        raise BadInput(f"no episodes recorded under {name!r}", hint="keqa eval agents --name NAME runs them")
    by = {(r[0], r[1]): r for r in rows}
    one = {room: r for (room, n), r in by.items() if n == 1}
    out = {"evaluation": name, "policy": sorted({r[6] for r in rows}), "rooms": len(one), "settings": {}}
    for n in sorted({r[1] for r in rows}):
        rooms = sorted(room for room in one if (room, n) in by)
        if not rooms:
            continue
        mine, ref = [by[(room, n)] for room in rooms], [one[room] for room in rooms]
        right = [same(r[2], r[3]) for r in mine]
        right_one = [same(r[2], r[3]) for r in ref]
        paths = np.array([r[4] for r in mine])
        out["settings"][n] = {
            "rooms": len(rooms), "accuracy": 100.0 * sum(right) / len(right),
            "accuracy_ci": list(wilson(sum(right), len(right))),
            "accuracy_vs_one": 100.0 * (sum(right) - sum(right_one)) / len(right),
            "longest_path_m": float(paths.mean()),
            "mean_agent_path_m": statistics.fmean(statistics.fmean(r[7] or [r[4]]) for r in mine),
            "frames": statistics.fmean(r[5] for r in mine),
            **_speed_up(np.array([r[4] for r in ref]), paths, seed)}
    return out


COLUMNS = ("agents", "rooms", "accuracy", "95% CI", "vs 1 agent", "longest path (m)", "mean agent path (m)",
           "frames", "speed-up (95% CI)")


def markdown(report: dict) -> str:
    n = _number
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for k, s in report["settings"].items():
        lines.append(f"| {k} | {s['rooms']} | {n(s['accuracy'])} | {n(s['accuracy_ci'][0])}–{n(s['accuracy_ci'][1])} | "
                     f"{s['accuracy_vs_one']:+.1f} | {n(s['longest_path_m'], 2)} | {n(s['mean_agent_path_m'], 2)} | "
                     f"{n(s['frames'], 0)} | {n(s['speed_up'], 2)} "
                     f"({n(s['speed_up_ci'][0], 2)}–{n(s['speed_up_ci'][1], 2)}) |")
    return "\n".join(lines) + "\n"
