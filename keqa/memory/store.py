"""Runs and their voxels in PostgreSQL (migrations 0003, 0009, 0011, 0018 and 0022).

Transactions: create_run, claim, write_frame, set_status and fold each own one, and refuse a
connection with a transaction open (the caller commits or rolls back first); get_run leaves the
connection as it found it.

One frame is one transaction: its row in keqa.memory_steps (the run's progress) and its row in
keqa.memory_frames, which holds the frame's observations (aggregated in numpy first, so every key
occurs once) as arrays, sent as binary PostgreSQL arrays straight from numpy's buffers. That is a
few milliseconds; upserting the frame's ~9,000 voxel and label rows one by one took ~100.

Every ``FOLD_EVERY`` steps make a batch, and its frames are folded into keqa.memory_voxels and
keqa.memory_voxel_labels: summed per voxel and per (voxel, category) by
keqa.memory_frame_voxels_through / memory_frame_labels_through (up to the batch's last step), added
by one INSERT ... ON CONFLICT DO UPDATE per table, and deleted. The frames of one viewpoint
overlap, so a fold of 12 writes about half the voxel rows and 40% of the label rows its frames
hold. A fold takes up to a second, so a scan hands it to a ``Folder``, which folds on a connection
and thread of its own while the next batch is fused; without one, the step that ends a batch folds
it in its own transaction. Either way a batch is folded after the one before it and holds exactly
its own frames. A run set done is folded too (set_status). Readers (objects, export, counts) read
the views keqa.memory_voxels_fused / memory_voxel_labels_fused: the folded rows with the pending
frames added in, the same sums a fold stores, so what they see does not depend on when frames were
folded.
Folds happen at fixed steps and never on reading (a scan waits for its Folder before it reads), so
a resumed run folds exactly where an uninterrupted one does and its memory is the same row for row
(float score sums included).

Claims: a process writing a run holds an advisory lock on it (migration 0018), taken by create_run
and claim and let go when the run is set done or interrupted (or its connection closes). A second
process resuming the run is refused; a run marked running that no process holds shows as
interrupted (keqa.memory_run_states), and a run whose progress a rollback dropped as lost.

Agents (migration 0022): several agents may write one run, each its own steps numbered from 0
(``agent`` is in the key of steps, frames, segments and plans; today's single agent is agent 0).
Each agent's frames make batches of their own, and a fold takes the run's fold lock (a transaction
advisory lock, keqa.memory_run_fold_lock) first, so writers of one run, in one process or several,
fold one after the other: no count is lost and no two folds deadlock on voxel rows.

A run killed at any point leaves the memory of the frames whose step rows exist, and nothing of
the frame it was writing, nor of a fold not committed yet: claim folds the batches left.
"""

from __future__ import annotations

import json
import queue
import threading
from dataclasses import dataclass

import numpy as np
import psycopg
from psycopg.adapt import Dumper
from psycopg.pq import Format

from keqa.errors import BadInput, KeqaError
from keqa.perception import categories
from keqa.perception.fusion import FrameVoxels, Pose

# Pending frames are folded into the voxel tables at every FOLD_EVERY-th step (a viewpoint's
# look-around is 12 frames), and when the run is done.
FOLD_EVERY = 12


@dataclass
class Run:
    run_id: int
    room_id: str
    settings: dict
    status: str
    steps: int            # frames fused so far (all agents)
    claimed: bool = False  # this connection holds the run's lock
    lost: str | None = None  # why its progress cannot be trusted to resume from (keqa.memory_run_states)

    @property
    def voxel(self) -> float:
        return float(self.settings["voxel"])


def _own_transaction(conn, what: str) -> None:
    """Writers here own their transaction: a caller with one open ends it first (commit or roll back),
    so that nothing of the caller's is committed by accident."""
    if conn.info.transaction_status != psycopg.pq.TransactionStatus.IDLE:
        raise KeqaError(f"{what} runs in a transaction of its own, and the connection has one open",
                        hint="commit or roll back first")


def create_run(conn, room: str, settings: dict, agents: int = 1) -> Run:
    _own_transaction(conn, "create_run")
    with conn.transaction():
        if conn.execute("SELECT 1 FROM keqa.scene_rooms WHERE room_id = %s", (room,)).fetchone() is None:
            raise BadInput(f"no room {room!r} in the database", hint="keqa scenes load, or see keqa scenes stats")
        run_id = conn.execute(
            "INSERT INTO keqa.memory_runs (room_id, agents, settings) VALUES (%s, %s, %s) RETURNING run_id",
            (room, agents, json.dumps(settings))).fetchone()[0]
        conn.execute("SELECT keqa.memory_run_try_lock(%s)", (run_id,))     # a new id: nobody else holds it
    return Run(run_id, room, settings, "running", 0, claimed=True)


def get_run(conn, run_id: int | str) -> Run:
    try:
        run_id = int(run_id)
    except (TypeError, ValueError):
        raise BadInput(f"a run id is a number, not {run_id!r}") from None
    with conn.transaction():     # a read: leaves the connection as it found it
        row = conn.execute(
            """SELECT r.room_id, r.settings, t.status,
                      (SELECT count(*) FROM keqa.memory_steps s WHERE s.room_id = r.room_id AND s.run_id = r.run_id),
                      t.lost
                 FROM keqa.memory_runs r JOIN keqa.memory_run_states t USING (room_id, run_id)
                WHERE r.run_id = %s""", (run_id,)).fetchone()
    if row is None:
        raise BadInput(f"no memory run {run_id}", hint="keqa memory list shows the runs")
    return Run(run_id, row[0], row[1], row[2], int(row[3]), lost=row[4])


def _busy(run_id: int) -> KeqaError:
    return KeqaError(f"run {run_id} is being resumed by another process",
                     hint="wait for it to stop; keqa memory list shows it running until then")


def claim(conn, run_id: int | str, room: str | None = None, finished: bool = False) -> Run:
    """Take run ``run_id`` to continue it: its lock, then (held) the checks that it may be resumed,
    the batches a killed process left unfolded folded, and status running. Refused, nothing held,
    when another process holds it, it is finished (unless ``finished``: a done run taken further, for
    another question), lost its progress, or is no run in ``room``."""
    run = get_run(conn, run_id)
    _own_transaction(conn, "claim")
    if not conn.execute("SELECT keqa.memory_run_try_lock(%s)", (run.run_id,)).fetchone()[0]:
        conn.rollback()
        raise _busy(run.run_id)
    run.claimed = True
    try:
        conn.commit()
        run = get_run(conn, run.run_id)        # as it is now that nobody else may change it
        run.claimed = True
        if room is not None and room != run.room_id:
            raise KeqaError(f"run {run.run_id} is a run in {run.room_id}, not in {room}")
        if run.status == "done" and not finished:
            raise KeqaError(f"run {run.run_id} is finished already", hint=f"keqa memory show {run.run_id}")
        if run.lost:
            raise KeqaError(f"run {run.run_id} cannot be resumed: {run.lost}",
                            hint=f"its progress was dropped (a rollback?); scan again: keqa scan --scene {run.room_id}")
        with conn.transaction():
            _fold_batches(conn, run, whole=False)
            conn.execute("UPDATE keqa.memory_runs SET status = 'running' WHERE room_id = %s AND run_id = %s",
                         (run.room_id, run.run_id))
        run.status = "running"
    except BaseException:
        release(conn, run)
        raise
    return run


def set_status(conn, run: Run, status: str) -> None:
    """Mark the run; a run marked done has its pending frames folded, in the same transaction. A run
    marked done or interrupted is let go (its lock)."""
    _own_transaction(conn, "set_status")
    with conn.transaction():
        if status == "done":
            _fold_batches(conn, run, whole=True)
        conn.execute("UPDATE keqa.memory_runs SET status = %s WHERE room_id = %s AND run_id = %s",
                     (status, run.room_id, run.run_id))
    run.status = status
    if status != "running":
        release(conn, run)


def release(conn, run: Run) -> None:
    """Let go of a run this connection claimed (a closed connection lets go of its runs too)."""
    if run.claimed and not conn.closed:
        if conn.info.transaction_status == psycopg.pq.TransactionStatus.INERROR:
            conn.rollback()     # what failed is the caller's to report, not this
        conn.execute("SELECT keqa.memory_run_unlock(%s)", (run.run_id,))
        conn.commit()
        run.claimed = False


# A frame's observations go into keqa.memory_frames as one row of arrays, sent as binary
# PostgreSQL arrays straight from numpy's buffers (no Python object per element).
_ARRAY_TYPES = {np.dtype(np.int64): (20, 1016), np.dtype(np.int16): (21, 1005), np.dtype(np.float32): (700, 1021)}


class _Array:
    """A 1-d numpy array to send as a binary PostgreSQL array of its type."""

    def __init__(self, values: np.ndarray):
        self.values = values


def _binary_array(values: np.ndarray) -> bytes:
    element_oid, _ = _ARRAY_TYPES[values.dtype]
    items = np.empty(len(values), dtype=[("length", ">i4"), ("value", values.dtype.newbyteorder(">"))])
    items["length"] = values.dtype.itemsize
    items["value"] = values
    # ndim, has-nulls, element type, then the one dimension's length and lower bound
    return np.array([1, 0, element_oid, len(values), 1], dtype=">i4").tobytes() + items.tobytes()


class _ArrayDumper(Dumper):
    format = Format.BINARY

    def get_key(self, obj, format):
        return (_Array, obj.values.dtype)

    def upgrade(self, obj, format):
        return _TYPED_DUMPERS[obj.values.dtype](_Array)

    def dump(self, obj):    # never called: upgrade() picks the dumper of the array's type
        raise NotImplementedError


def _typed_dumper(dtype) -> type:
    class TypedDumper(Dumper):
        format = Format.BINARY
        oid = _ARRAY_TYPES[dtype][1]

        def dump(self, obj):
            return _binary_array(obj.values)

    return TypedDumper


_TYPED_DUMPERS = {dtype: _typed_dumper(dtype) for dtype in _ARRAY_TYPES}

_STEP = """
    INSERT INTO keqa.memory_steps (room_id, run_id, step, agent, x, y, z, yaw, horizon, voxels)
    VALUES (%(room)s, %(run)s, %(step)s, %(agent)s, %(x)s, %(y)s, %(z)s, %(yaw)s, %(horizon)s, %(n)s)"""

_FRAME = """
    INSERT INTO keqa.memory_frames (room_id, run_id, agent, step, voxel_key, occupied, label_key, category, categories,
                                    score, x0, y0, z0, x1, y1, z1, seam)
    VALUES (%(room)s, %(run)s, %(agent)s, %(step)s, %(voxel_key)b, %(occupied)b, %(label_key)b, %(category)b, %(categories)s,
            %(score)b, %(x0)b, %(y0)b, %(z0)b, %(x1)b, %(y1)b, %(z1)b, %(seam)b)"""

_SEGMENTS = """
    INSERT INTO keqa.memory_segments (room_id, run_id, agent, step, voxel_key, segment, category, categories)
    VALUES (%(room)s, %(run)s, %(agent)s, %(step)s, %(voxel_key)b, %(segment)b, %(category)b, %(categories)s)"""

# A fold: the sums of one agent's pending frames up to its batch's last step (migrations 0018, 0022)
# added to the voxel tables, in key order, and the frames deleted.
_FOLD_VOXELS = """
    INSERT INTO keqa.memory_voxels AS v (room_id, run_id, key, i, j, k, seen, occupied)
    SELECT room_id, run_id, key, i, j, k, seen, occupied FROM keqa.memory_agent_frame_voxels_through(%(agent)s, %(last)s)
     WHERE room_id = %(room)s AND run_id = %(run)s ORDER BY key
    ON CONFLICT (run_id, key) DO UPDATE SET seen = v.seen + EXCLUDED.seen, occupied = v.occupied + EXCLUDED.occupied"""

_FOLD_LABELS = """
    INSERT INTO keqa.memory_voxel_labels AS l
           (room_id, run_id, key, i, j, k, category, score, observations, x0, y0, z0, x1, y1, z1, seams)
    SELECT room_id, run_id, key, i, j, k, category, score, observations, x0, y0, z0, x1, y1, z1, seams
      FROM keqa.memory_agent_frame_labels_through(%(agent)s, %(last)s) WHERE room_id = %(room)s AND run_id = %(run)s
     ORDER BY key, category
    ON CONFLICT (run_id, key, category) DO UPDATE SET
           score = l.score + EXCLUDED.score, observations = l.observations + EXCLUDED.observations,
           seams = l.seams + EXCLUDED.seams,
           x0 = least(l.x0, EXCLUDED.x0), y0 = least(l.y0, EXCLUDED.y0), z0 = least(l.z0, EXCLUDED.z0),
           x1 = greatest(l.x1, EXCLUDED.x1), y1 = greatest(l.y1, EXCLUDED.y1), z1 = greatest(l.z1, EXCLUDED.z1)"""


def write_frame(conn: psycopg.Connection, run: Run, step: int, pose: Pose, fv: FrameVoxels,
                agent: int = 0, before_commit=None, folder: Folder | None = None) -> None:
    """Fuse one frame's voxels and record it as ``agent``'s step ``step``, in one transaction.

    The step that ends a batch (every ``FOLD_EVERY``-th of the agent's) has the agent's batch folded: by ``folder`` once
    the frame is committed, or, without one, in the frame's transaction.
    ``before_commit(step)``, if given, runs inside the transaction after the writes: an exception
    there (a Ctrl-C, a crash) leaves nothing of this frame.
    """
    base = {"room": run.room_id, "run": run.run_id, "agent": agent}
    names = categories()
    used, category = np.unique(fv.label_category, return_inverse=True)   # the frame's own categories
    conn.adapters.register_dumper(_Array, _ArrayDumper)
    _own_transaction(conn, "write_frame")
    with conn.transaction():
        # A frame is consistent without waiting for its WAL to reach disk: a server crash may lose
        # the last frames, never half of one (and their step rows go with them).
        conn.execute("SET LOCAL synchronous_commit = off")
        conn.execute(_STEP, base | {"step": step, "x": pose.x, "y": pose.y, "z": pose.z,
                                    "yaw": pose.yaw, "horizon": pose.horizon, "n": len(fv.voxel_key)})
        lo, hi = fv.label_lo, fv.label_hi
        column = lambda a: _Array(np.ascontiguousarray(a, dtype=np.float32))  # noqa: E731
        conn.execute(_FRAME, base | {
            "step": step, "voxel_key": _Array(fv.voxel_key), "occupied": _Array(fv.occupied.astype(np.int16)),
            "label_key": _Array(fv.label_key), "category": _Array(category.astype(np.int16).ravel()),
            "categories": [names[c] for c in used], "score": column(fv.label_score),
            "x0": column(lo[:, 0]), "y0": column(lo[:, 1]), "z0": column(lo[:, 2]),
            "x1": column(hi[:, 0]), "y1": column(hi[:, 1]), "z1": column(hi[:, 2]),
            "seam": _Array(fv.label_seam.astype(np.int16))})
        if fv.segment_key is not None:      # kept for the run's life: clustering reads them all
            seg_used, seg_category = np.unique(fv.segment_category, return_inverse=True)
            conn.execute(_SEGMENTS, base | {
                "step": step, "voxel_key": _Array(fv.segment_key), "segment": _Array(fv.segment.astype(np.int16)),
                "category": _Array(seg_category.astype(np.int16).ravel()), "categories": [names[c] for c in seg_used]})
        ends_batch = (step + 1) % FOLD_EVERY == 0
        if ends_batch and folder is None:
            _fold(conn, run.room_id, run.run_id, step, agent)
        if before_commit is not None:
            before_commit(step)
    run.steps += 1
    if ends_batch and folder is not None:
        folder.fold(run, step, agent)


def _fold(conn, room: str, run_id: int, last_step: int, agent: int = 0) -> None:
    """Fold ``agent``'s pending frames up to ``last_step`` (its batches before it are folded), after
    the folds of the run's other writers (the run's fold lock, held to the end of the transaction)."""
    key = {"room": room, "run": run_id, "last": last_step, "agent": agent}
    conn.execute("SELECT keqa.memory_run_fold_lock(%(run)s)", key)
    conn.execute("SET LOCAL work_mem = '64MB'")     # the frames' sums hashed in memory, not sorted on disk
    conn.execute(_FOLD_VOXELS, key)
    conn.execute(_FOLD_LABELS, key)
    conn.execute("DELETE FROM keqa.memory_frames WHERE room_id = %(room)s AND run_id = %(run)s AND agent = %(agent)s "
                 "AND step <= %(last)s", key)


def _fold_batches(conn, run: Run, whole: bool) -> None:
    """Fold each agent's pending frames a batch at a time, as the scan would have (a killed process
    may leave whole batches): its whole batches, and with ``whole`` the part of one after them too (a
    finished run)."""
    for agent, first, steps in conn.execute(
            "SELECT f.agent, min(f.step), (SELECT count(*) FROM keqa.memory_steps s WHERE s.room_id = f.room_id "
            "AND s.run_id = f.run_id AND s.agent = f.agent) FROM keqa.memory_frames f WHERE f.room_id = %s "
            "AND f.run_id = %s GROUP BY f.room_id, f.run_id, f.agent ORDER BY f.agent",
            (run.room_id, run.run_id)).fetchall():
        last_step = steps - 1 if whole else (steps // FOLD_EVERY) * FOLD_EVERY - 1
        if first > last_step:
            continue
        ends = list(range(first - first % FOLD_EVERY + FOLD_EVERY - 1, last_step + 1, FOLD_EVERY))
        for end in ends + ([last_step] if (last_step + 1) % FOLD_EVERY else []):
            _fold(conn, run.room_id, run.run_id, end, agent)


def fold(conn, run: Run) -> None:
    """Fold the run's pending frames into the voxel tables now, in one transaction. Readers need
    not (the *_fused views add the pending frames in); a finished run is folded by set_status."""
    _own_transaction(conn, "fold")
    with conn.transaction():
        _fold_batches(conn, run, whole=True)


class Folder:
    """Folds batches of frames on a connection and a thread of its own, in the order they came,
    while the frames after them are fused. ``wait()`` before reading memory (the memory a reader
    sees is then the one folds in the frames' transactions give) and ``close()`` at the end; a fold
    that failed is raised by the next of either, and the batches after it are left to claim."""

    def __init__(self, conn):
        self._conninfo = psycopg.conninfo.make_conninfo(conn.info.dsn, password=conn.info.password)
        self._batches: queue.Queue = queue.Queue()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self.backend_pid: int | None = None

    def fold(self, run: Run, last_step: int, agent: int = 0) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._work, name="keqa-folder", daemon=True)
            self._thread.start()
        self._batches.put((run.room_id, run.run_id, last_step, agent))

    def wait(self) -> None:
        self._batches.join()
        if self._error is not None:
            raise KeqaError(f"folding a batch of frames failed: {str(self._error).strip().splitlines()[0]}")

    def close(self) -> None:
        if self._thread is not None:
            self._batches.put(None)
            self._thread.join()
            self._thread = None
        self.wait()

    def _work(self) -> None:
        conn = None
        while (batch := self._batches.get()) is not None:
            try:
                if self._error is None:     # in order: none after one that failed
                    if conn is None:
                        conn = psycopg.connect(self._conninfo)
                        self.backend_pid = conn.info.backend_pid
                    with conn.transaction():
                        conn.execute("SET LOCAL synchronous_commit = off")   # as a frame's (write_frame)
                        _fold(conn, *batch)
            except BaseException as err:   # noqa: BLE001 (raised to the scan by wait)
                self._error = err
            finally:
                self._batches.task_done()
        self._batches.task_done()
        if conn is not None:
            conn.close()


def list_runs(conn) -> list[tuple]:
    return conn.execute(
        """SELECT r.run_id, r.room_id, t.status, r.started_at, r.settings,
                  (SELECT count(*) FROM keqa.memory_steps s WHERE s.room_id = r.room_id AND s.run_id = r.run_id),
                  (SELECT count(*) FROM keqa.perceived_objects p WHERE p.room_id = r.room_id AND p.run_id = r.run_id),
                  t.lost
             FROM keqa.memory_runs r JOIN keqa.memory_run_states t USING (room_id, run_id) ORDER BY r.run_id""").fetchall()


def counts(conn, run: Run) -> dict:
    """What a run's memory holds."""
    key = (run.room_id, run.run_id)
    one = lambda sql: conn.execute(sql + " WHERE room_id = %s AND run_id = %s", key).fetchone()  # noqa: E731
    seen, occupied = conn.execute(
        "SELECT count(*), count(*) FILTER (WHERE keqa.voxel_is_occupied(seen, occupied)) FROM keqa.memory_voxels_fused "
        "WHERE room_id = %s AND run_id = %s", key).fetchone()
    relations = dict(conn.execute(
        "SELECT relation, count(*) FROM keqa.perceived_relations WHERE room_id = %s AND run_id = %s "
        "GROUP BY 1 ORDER BY 1", key).fetchall())
    return {"run": run.run_id, "room": run.room_id, "status": run.status, "settings": run.settings,
            "steps": run.steps, "voxels_seen": seen, "voxels_occupied": occupied,
            "labelled_voxels": one("SELECT count(DISTINCT (i, j, k)) FROM keqa.memory_voxel_labels_fused")[0],
            "objects": one("SELECT count(*) FROM keqa.perceived_objects")[0],
            "relations": relations} | ({"lost": run.lost} if run.lost else {})


def path(conn, run: Run) -> list[tuple]:
    """The agents' paths: (step, agent, x, z, yaw, horizon) of every fused frame, by step and agent."""
    return conn.execute("SELECT step, agent, x, z, yaw, horizon FROM keqa.memory_steps "
                        "WHERE room_id = %s AND run_id = %s ORDER BY step, agent", (run.room_id, run.run_id)).fetchall()
