"""One way to answer a question, for every caller (keqa ask, keqa eval, the demo): the programs (written
by the model, or given), the plan program's triplets, an exploring episode where asked for, the answer
program run on the graph, and one rule to compare answers.

An episode is recorded in keqa.episodes as it finishes (migration 0015): question, programs, policy,
settings, answer, stop reason, frames, path, wall time. Evaluations score those rows (record, then
score), so a stopped evaluation resumes and a finished one re-scores without rerunning.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass

from keqa.errors import BadInput, KeqaError

POLICY_NAMES = ("mcts", "greedy", "frontier", "full")


def same(a, b) -> bool:
    """Whether two answers agree: yes/no and numbers as they are; a list of (category, count) in any
    order (the dataset's Enumerating answers are sets)."""
    if isinstance(a, list) and isinstance(b, list):
        key = lambda x: json.dumps(x, sort_keys=True)  # noqa: E731
        return sorted(a, key=key) == sorted(b, key=key)
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    return a == b


@dataclass
class Programs:
    answer_sql: str
    plan_sql: str | None


def programs_for(conn, question: str, beam: int | None = None) -> Programs:
    from contextlib import nullcontext

    from keqa.synth.synthesizer import BEAM, Synthesizer, read

    p = read(Synthesizer.load("pointer", beam=beam or BEAM), question, lambda: nullcontext(conn))
    return Programs(p.answer_sql, p.plan_sql)


def plan_triplets(conn, plan_sql: str, room: str) -> list[dict]:
    """The plan program's (object, relation, object) rows, run by the safe executor."""
    from keqa.synth import executor

    rows = executor.run_plan(conn, plan_sql, room)
    conn.commit()
    return rows


def answer_on(conn, answer_sql: str, room: str, graph: str = "gt", run: int | None = None):
    from keqa.synth import executor

    return executor.run_answer(conn, answer_sql, room, graph, run)


def make_policy(name: str, triplets: list[dict]):
    from keqa import agent

    if name == "full":
        return agent.FullScanPolicy()
    from keqa.planner.policies import POLICIES

    if name not in POLICIES:
        raise BadInput(f"unknown policy {name!r}", hint="policies: " + ", ".join(POLICY_NAMES))
    return POLICIES[name](triplets)


def explore_and_answer(conn, room: str, question: str, programs: Programs, policy: str = "mcts",
                       perception: str = "gt", max_steps: int | None = None, seed: int = 0,
                       evaluation: str | None = None, question_id: str | None = None,
                       perception_flags: dict | None = None, reuse_scan: bool = False,
                       extend: int | None = None, agents: int = 1, reuse_episode: bool = False) -> dict:
    """Explore ``room`` for the question with ``policy``, answer on the memory, record the episode; its row.
    ``reuse_scan``: for the full scan, a finished full scan of the room with the same perception, within
    the budget, stands in (its wall time is then not measured: 0). ``extend``: explore the finished run
    ``extend`` further instead of a new one (the question after another, in the same room).
    ``agents``: how many agents explore the new run together (keqa.agent.explore); the episode's path
    is the longest agent's.
    ``reuse_episode``: one agent's episode of this question recorded by another evaluation with the same
    programs, policy, perception, seed and budget, on a run nothing explored further, stands in (a
    seeded episode is the same episode again): its run, path, frames and wall time, answered again."""
    from keqa import agent

    if policy not in POLICY_NAMES:
        raise BadInput(f"unknown policy {policy!r}", hint="policies: " + ", ".join(POLICY_NAMES))
    if programs.plan_sql is None and policy != "full":
        raise BadInput("the planners need the question's plan program")
    if agents != 1 and policy == "full":
        raise BadInput("the full scan is one agent's: several agents explore with a planner",
                       hint="--policy mcts, greedy or frontier")
    if extend is not None and policy == "full":
        raise BadInput("the full scan does not depend on the question: it takes no run further",
                       hint="--policy mcts, greedy or frontier")
    started = time.perf_counter()
    triplets = plan_triplets(conn, programs.plan_sql, room) if policy != "full" else []
    reused = (_finished_scan(conn, room, perception, perception_flags, max_steps)
              if policy == "full" and reuse_scan else None)
    again = (_recorded_episode(conn, room, question_id, programs, policy, perception, perception_flags, seed,
                               max_steps)
             if reuse_episode and agents == 1 and extend is None and question_id is not None else None)
    if again is not None:
        episode, wall_then, _ = again
    elif reused is not None:
        # the full scan does not depend on the question: a finished one of the room is the same episode
        moves = _scan_moves(conn, reused)
        episode = agent.Episode(reused, "scanned", reused.steps, moves, moves * agent.GRID, 0.0, [], {})
    else:
        episode = agent.explore(conn, room, make_policy(policy, triplets), perception=perception,
                                max_steps=max_steps, seed=seed, perception_flags=perception_flags, extend=extend,
                                agents=agents)
    error, answer = None, None
    try:
        answer = answer_on(conn, programs.answer_sql, room, "memory", episode.run.run_id)
    except KeqaError as err:
        error = str(err)
    conn.rollback()
    wall = time.perf_counter() - started if again is None else wall_then
    settings = {"perception": perception, "flags": perception_flags or {}, "seed": seed, "max_steps": max_steps,
                "voxel": episode.run.voxel, "policy": episode.run.settings.get("policy_settings", {}),
                "triplets": len(triplets), "reused_run": reused is not None, "extended_run": extend}
    if again is not None:
        settings["reused_episode"] = again[2]
    with conn.transaction():
        episode_id = conn.execute(
            """INSERT INTO keqa.episodes (evaluation, room_id, run_id, question_id, question, answer_sql, plan_sql,
                   policy, settings, answer, error, stop_reason, frames, moves, path_m, wall_s, decisions, agents,
                   agent_paths_m, agent_moves)
               VALUES (%s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s, %s)
               RETURNING episode_id""",
            (evaluation, room, episode.run.run_id, question_id, question, programs.answer_sql, programs.plan_sql,
             policy, json.dumps(settings), None if answer is None else json.dumps(answer), error,
             episode.stop_reason, episode.frames, episode.moves, episode.path_m, wall, episode.decisions,
             len(episode.agent_paths_m), episode.agent_paths_m, episode.agent_moves or [episode.moves])
        ).fetchone()[0]
    return {"episode": episode_id, "run": episode.run.run_id, "answer": answer, "error": error,
            "stop_reason": episode.stop_reason, "frames": episode.frames, "moves": episode.moves,
            "path_m": episode.path_m, "wall_s": round(wall, 2), "decision_s": episode.decisions,
            "agents": len(episode.agent_paths_m), "agent_paths_m": episode.agent_paths_m,
            "objects": episode.built.get("objects")}


# an episode (alias e) that explored its run itself, not one that took a finished full scan's
RAN_ITS_RUN = "NOT coalesce((e.settings->>'reused_run')::boolean, false)"


def _recorded_episode(conn, room: str, question_id: str, programs: Programs, policy: str, perception: str,
                      flags: dict | None, seed: int, max_steps: int | None):
    """(Episode, wall seconds, episode id) of the first recorded one-agent episode of the question with these
    programs and settings, itself run (not reused), on a finished run that holds exactly its frames; or None."""
    from keqa import agent
    from keqa.memory import store

    row = conn.execute(
        """SELECT e.episode_id, e.run_id, e.stop_reason, e.frames, e.moves, e.path_m, e.wall_s, e.decisions
             FROM keqa.episodes e JOIN keqa.memory_runs r USING (room_id, run_id)
            WHERE e.room_id = %s AND e.question_id = %s AND e.policy = %s AND e.agents = 1
              AND e.answer_sql = %s AND e.plan_sql IS NOT DISTINCT FROM %s
              AND e.settings->>'perception' = %s AND coalesce(e.settings->'flags', '{}') = %s::jsonb
              AND (e.settings->'seed')::bigint = %s
              AND e.settings->'max_steps' = coalesce(to_jsonb(%s::integer), 'null'::jsonb)
              AND NOT (e.settings ? 'reused_episode') AND """ + RAN_ITS_RUN + """
              AND e.settings->'extended_run' = 'null'::jsonb
              AND r.status = 'done' AND e.frames = (SELECT count(*) FROM keqa.memory_steps s
                                                     WHERE s.room_id = r.room_id AND s.run_id = r.run_id)
            ORDER BY e.episode_id LIMIT 1""",
        (room, question_id, policy, programs.answer_sql, programs.plan_sql, perception, json.dumps(flags or {}),
         seed, max_steps)).fetchone()
    conn.commit()
    if row is None:
        return None
    episode_id, run_id, stop_reason, frames, moves, path_m, wall_s, decisions = row
    run = store.get_run(conn, run_id)
    return agent.Episode(run, stop_reason, frames, moves, path_m, 0.0, list(decisions), {}), wall_s, episode_id


def _scan_moves(conn, run) -> int:
    """Grid moves of a finished full scan: as the episode that scanned it walked them, else (a run of
    ``keqa scan``) from its steps."""
    from keqa import agent

    row = conn.execute(
        """SELECT e.moves FROM keqa.episodes e WHERE e.room_id = %s AND e.run_id = %s AND e.stop_reason = 'scanned'
              AND """ + RAN_ITS_RUN + " ORDER BY e.episode_id LIMIT 1",
        (run.room_id, run.run_id)).fetchone()
    conn.commit()
    return row[0] if row is not None else agent.walked(conn, run)


def _finished_scan(conn, room: str, perception: str, flags: dict | None, max_steps: int | None):
    """The newest finished full scan of the room with this perception, within ``max_steps`` frames; or None."""
    from keqa.memory import store

    row = conn.execute(
        """SELECT r.run_id FROM keqa.memory_runs r WHERE r.room_id = %s AND r.status = 'done'
              AND (r.settings->>'kind' = 'full_scan'       -- keqa scan's, or an episode's that scanned it all
                   OR r.settings->>'kind' = 'full' AND EXISTS (SELECT 1 FROM keqa.episodes e
                       WHERE e.room_id = r.room_id AND e.run_id = r.run_id AND e.stop_reason = 'scanned'))
              AND r.settings->'perception'->>'mode' = %s
              AND coalesce(r.settings->'perception'->'flags', '{}') = %s::jsonb
              AND EXISTS (SELECT 1 FROM keqa.memory_plans p WHERE p.room_id = r.room_id AND p.run_id = r.run_id)
              AND (%s::integer IS NULL OR (SELECT count(*) FROM keqa.memory_steps s
                                            WHERE s.room_id = r.room_id AND s.run_id = r.run_id) <= %s)
            ORDER BY r.run_id DESC LIMIT 1""",
        (room, perception, json.dumps(flags or {}), max_steps, max_steps)).fetchone()
    conn.commit()
    return None if row is None else store.get_run(conn, row[0])
