"""Runs and their voxels in PostgreSQL (migrations 0003 and 0009).

One frame is one transaction: its voxel upserts (one INSERT ... ON CONFLICT per table over
unnest()ed arrays: the frame is aggregated in numpy first, so every key occurs once) and its row in
keqa.memory_steps, which is the run's progress. A run killed at any point leaves the memory of the
frames whose step rows exist, and nothing of the frame it was writing.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import psycopg

from keqa.errors import BadInput
from keqa.perception import categories
from keqa.perception.fusion import FrameVoxels, Pose

# A voxel is occupied when at least this share of its observations hit a surface in it: free-space
# observations carve away what is no longer there (a door that was open when seen).
OCCUPANCY = 0.2


@dataclass
class Run:
    run_id: int
    room_id: str
    settings: dict
    status: str
    steps: int            # frames fused so far

    @property
    def voxel(self) -> float:
        return float(self.settings["voxel"])


def create_run(conn, room: str, settings: dict, agents: int = 1) -> Run:
    if conn.execute("SELECT 1 FROM keqa.scene_rooms WHERE room_id = %s", (room,)).fetchone() is None:
        raise BadInput(f"no room {room!r} in the database", hint="keqa scenes load, or see keqa scenes stats")
    run_id = conn.execute(
        "INSERT INTO keqa.memory_runs (room_id, agents, settings) VALUES (%s, %s, %s) RETURNING run_id",
        (room, agents, json.dumps(settings))).fetchone()[0]
    conn.commit()
    return Run(run_id, room, settings, "running", 0)


def get_run(conn, run_id: int | str) -> Run:
    try:
        run_id = int(run_id)
    except (TypeError, ValueError):
        raise BadInput(f"a run id is a number, not {run_id!r}") from None
    row = conn.execute(
        """SELECT r.room_id, r.settings, r.status,
                  (SELECT count(*) FROM keqa.memory_steps s WHERE s.room_id = r.room_id AND s.run_id = r.run_id)
             FROM keqa.memory_runs r WHERE r.run_id = %s""", (run_id,)).fetchone()
    if row is None:
        raise BadInput(f"no memory run {run_id}", hint="keqa memory list shows the runs")
    return Run(run_id, row[0], row[1], row[2], int(row[3]))


def set_status(conn, run: Run, status: str) -> None:
    conn.execute("UPDATE keqa.memory_runs SET status = %s WHERE room_id = %s AND run_id = %s",
                 (status, run.room_id, run.run_id))
    conn.commit()
    run.status = status


_VOXELS = """
    INSERT INTO keqa.memory_voxels AS v (room_id, run_id, i, j, k, seen, occupied)
    SELECT %(room)s, %(run)s, t.i, t.j, t.k, 1, t.o
      FROM unnest(%(i)s::int[], %(j)s::int[], %(k)s::int[], %(o)s::int[]) AS t(i, j, k, o)
    ON CONFLICT (room_id, run_id, i, j, k)
    DO UPDATE SET seen = v.seen + 1, occupied = v.occupied + EXCLUDED.occupied"""

_LABELS = """
    INSERT INTO keqa.memory_voxel_labels AS l
           (room_id, run_id, i, j, k, category, score, observations, x0, y0, z0, x1, y1, z1, seams)
    SELECT %(room)s, %(run)s, t.i, t.j, t.k, (%(names)s::text[])[t.c + 1], t.s, 1,
           t.x0, t.y0, t.z0, t.x1, t.y1, t.z1, t.seam
      FROM unnest(%(i)s::int[], %(j)s::int[], %(k)s::int[], %(c)s::int[], %(s)s::real[],
                  %(x0)s::real[], %(y0)s::real[], %(z0)s::real[], %(x1)s::real[], %(y1)s::real[], %(z1)s::real[],
                  %(seam)s::int[])
           AS t(i, j, k, c, s, x0, y0, z0, x1, y1, z1, seam)
    ON CONFLICT (room_id, run_id, i, j, k, category)
    DO UPDATE SET score = l.score + EXCLUDED.score, observations = l.observations + 1, seams = l.seams + EXCLUDED.seams,
                  x0 = least(l.x0, EXCLUDED.x0), y0 = least(l.y0, EXCLUDED.y0), z0 = least(l.z0, EXCLUDED.z0),
                  x1 = greatest(l.x1, EXCLUDED.x1), y1 = greatest(l.y1, EXCLUDED.y1),
                  z1 = greatest(l.z1, EXCLUDED.z1)"""

_STEP = """
    INSERT INTO keqa.memory_steps (room_id, run_id, step, agent, x, y, z, yaw, horizon, voxels)
    VALUES (%(room)s, %(run)s, %(step)s, %(agent)s, %(x)s, %(y)s, %(z)s, %(yaw)s, %(horizon)s, %(n)s)"""


def write_frame(conn: psycopg.Connection, run: Run, step: int, pose: Pose, fv: FrameVoxels,
                agent: int = 0, before_commit=None) -> None:
    """Fuse one frame's voxels and record it as step ``step``, in one transaction.

    ``before_commit(step)``, if given, runs inside the transaction after the writes: an exception
    there (a Ctrl-C, a crash) leaves nothing of this frame.
    """
    base = {"room": run.room_id, "run": run.run_id}
    conn.commit()   # end what the connection had open, so the block below is a transaction, not a savepoint
    with conn.transaction():
        # A frame is consistent without waiting for its WAL to reach disk: a server crash may lose
        # the last frames, never half of one (and their step rows go with them).
        conn.execute("SET LOCAL synchronous_commit = off")
        conn.execute(_VOXELS, base | {"i": fv.keys[:, 0].tolist(), "j": fv.keys[:, 1].tolist(),
                                      "k": fv.keys[:, 2].tolist(), "o": fv.occupied.tolist()})
        lo, hi = fv.label_lo, fv.label_hi
        conn.execute(_LABELS, base | {
            "names": list(categories()), "i": fv.label_keys[:, 0].tolist(), "j": fv.label_keys[:, 1].tolist(),
            "k": fv.label_keys[:, 2].tolist(), "c": fv.label_category.tolist(), "s": fv.label_score.tolist(),
            "x0": lo[:, 0].tolist(), "y0": lo[:, 1].tolist(), "z0": lo[:, 2].tolist(),
            "x1": hi[:, 0].tolist(), "y1": hi[:, 1].tolist(), "z1": hi[:, 2].tolist(),
            "seam": fv.label_seam.tolist()})
        conn.execute(_STEP, base | {"step": step, "agent": agent, "x": pose.x, "y": pose.y, "z": pose.z,
                                    "yaw": pose.yaw, "horizon": pose.horizon, "n": len(fv.keys)})
        if before_commit is not None:
            before_commit(step)
    run.steps = step + 1


def list_runs(conn) -> list[tuple]:
    return conn.execute(
        """SELECT r.run_id, r.room_id, r.status, r.started_at, r.settings,
                  (SELECT count(*) FROM keqa.memory_steps s WHERE s.room_id = r.room_id AND s.run_id = r.run_id),
                  (SELECT count(*) FROM keqa.perceived_objects p WHERE p.room_id = r.room_id AND p.run_id = r.run_id)
             FROM keqa.memory_runs r ORDER BY r.run_id""").fetchall()


def counts(conn, run: Run) -> dict:
    """What a run's memory holds."""
    key = (run.room_id, run.run_id)
    one = lambda sql: conn.execute(sql + " WHERE room_id = %s AND run_id = %s", key).fetchone()  # noqa: E731
    seen, occupied = conn.execute(
        "SELECT count(*), count(*) FILTER (WHERE occupied > 0 AND occupied >= %s * seen) FROM keqa.memory_voxels "
        "WHERE room_id = %s AND run_id = %s", (OCCUPANCY, *key)).fetchone()
    relations = dict(conn.execute(
        "SELECT relation, count(*) FROM keqa.perceived_relations WHERE room_id = %s AND run_id = %s "
        "GROUP BY 1 ORDER BY 1", key).fetchall())
    return {"run": run.run_id, "room": run.room_id, "status": run.status, "settings": run.settings,
            "steps": run.steps, "voxels_seen": seen, "voxels_occupied": occupied,
            "labelled_voxels": one("SELECT count(DISTINCT (i, j, k)) FROM keqa.memory_voxel_labels")[0],
            "objects": one("SELECT count(*) FROM keqa.perceived_objects")[0],
            "relations": relations}


def path(conn, run: Run) -> list[tuple]:
    """The agent's path: (step, agent, x, z, yaw, horizon) of every fused frame."""
    return conn.execute("SELECT step, agent, x, z, yaw, horizon FROM keqa.memory_steps "
                        "WHERE room_id = %s AND run_id = %s ORDER BY step", (run.room_id, run.run_id)).fetchall()
