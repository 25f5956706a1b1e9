"""Benchmark of memory fusion: the time to fuse one 300x300 frame into PostgreSQL memory, and the
throughput of a full scan.

    python bench/bench_fusion.py [--room FloorPlan28_v3] [--frames 60] [--voxel 0.05] [--inline-folds] [--scan] [--json]

The frames are the first ``--frames`` shots of the room's full-scan plan (keqa.memory.scan),
rendered by keqa's simulator and labelled by gt perception, fused into a new run of the keqa
database in order, as a scan does. Per frame: perception, back-projection and numpy aggregation
(``numpy``), the writes and the commit (``db``, one transaction: the step row and the frame's row
of arrays; every ``store.FOLD_EVERY``-th frame hands its batch to the scan's store.Folder, which
folds it into the voxel tables on a connection of its own while the next frames are fused, as a
scan does; ``--inline-folds`` folds in the frame's transaction instead), and both (``fuse``):
median, p99 and mean; the wait for the last folds after the last frame (``fold_wait_ms``); CPU
seconds per frame of this process and of its PostgreSQL backends (the frames' and the folder's,
where the server is local), which a busy machine inflates less than wall time; rows per frame. Rendering is not counted
(bench/bench_env.py measures it). ``--scan`` then times a whole scan of the room (render + fuse +
objects + relations): frames per second. Benchmark runs are deleted afterwards. One BLAS thread, as
a scan runs. The machine's load average is printed beside the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np
from threadpoolctl import threadpool_limits

from keqa.db import connect
from keqa.env import make_controller
from keqa import agent
from keqa.memory import scan as scanning, store
from keqa.perception import make_perception
from keqa.perception.fusion import DEFAULT_FREE_LATTICE, DEFAULT_FREE_STRIDE, Pose, frame_voxels
from latency import summary  # bench/latency.py, beside this script


def _backend_cpu(conn) -> float | None:
    """CPU seconds of the connection's server process, where it runs on this machine."""
    return _backend_cpu_of(conn.info.backend_pid)


def _backend_cpu_of(pid: int | None) -> float | None:
    if pid is None:
        return 0.0      # a folder that folded nothing
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def fuse_frames(conn, room: str, frames: int, voxel: float, inline_folds: bool = False) -> dict:
    controller = make_controller(scene=room, width=scanning.WIDTH, height=scanning.HEIGHT, fieldOfView=scanning.FOV)
    steps = agent.FullScanPolicy().look_around(agent.reachable_grid(controller))[:frames]
    taken = list(agent.take(controller, steps))          # rendered first: only fusion is timed
    events, moves = [e for e, _ in taken], [m for _, m in taken]
    controller.stop()
    sense = make_perception("gt")
    conn.commit()
    run = store.create_run(conn, room, {"kind": "bench", "voxel": voxel})
    numpy_ms, db_ms, rows = [], [], []
    cpu = {"client": 0.0, "backend": 0.0}
    b_start = _backend_cpu(conn)
    folder = None if inline_folds else store.Folder(conn)
    fold_wait_ms = 0.0
    try:
        for step, (moved, event) in enumerate(zip(moves, events)):
            t0, c0 = time.perf_counter(), time.process_time()
            fv = frame_voxels(event, sense.perceive(event), voxel, DEFAULT_FREE_STRIDE, DEFAULT_FREE_LATTICE,
                              moved=moved)
            t1 = time.perf_counter()
            store.write_frame(conn, run, step, Pose.of(event), fv, folder=folder)
            t2 = time.perf_counter()
            cpu["client"] += time.process_time() - c0
            numpy_ms.append(1000 * (t1 - t0))
            db_ms.append(1000 * (t2 - t1))
            rows.append((len(fv.voxel_key), int(fv.occupied.sum()), len(fv.label_key)))
        if folder is not None:
            t0 = time.perf_counter()
            folder.wait()
            fold_wait_ms = 1000 * (time.perf_counter() - t0)
            folder_cpu = _backend_cpu_of(folder.backend_pid)
        b_end = _backend_cpu(conn)
        if folder is not None and b_end is not None and folder_cpu is not None:
            b_end += folder_cpu
    finally:
        if folder is not None:
            folder.close()
        conn.execute("DELETE FROM keqa.memory_runs WHERE run_id = %s", (run.run_id,))
        conn.commit()
    r = np.array(rows)
    n = len(events)
    with_mean = lambda ms: summary(ms) | {"mean_ms": round(statistics.fmean(ms), 3)}  # noqa: E731
    cpu_ms = {"client": round(1000 * cpu["client"] / n, 1)}
    if b_start is not None and b_end is not None:
        cpu_ms["backend"] = round(1000 * (b_end - b_start) / n, 1)
    return {"room": room, "frames": n, "size": f"{scanning.WIDTH}x{scanning.HEIGHT}", "voxel": voxel,
            "fold_every": store.FOLD_EVERY, "folds": "inline" if inline_folds else "store.Folder",
            "fold_wait_ms": round(fold_wait_ms, 1),
            "numpy": with_mean(numpy_ms), "db": with_mean(db_ms),
            "fuse": with_mean([a + b for a, b in zip(numpy_ms, db_ms)]), "cpu_ms_per_frame": cpu_ms,
            "rows_per_frame": {"voxels": int(np.median(r[:, 0])), "of_them_occupied": int(np.median(r[:, 1])),
                               "labels": int(np.median(r[:, 2]))}}


def full_scan(conn, room: str, voxel: float) -> dict:
    t0 = time.perf_counter()
    run, built = scanning.scan(conn, room, voxel=voxel)
    seconds = time.perf_counter() - t0
    conn.execute("DELETE FROM keqa.memory_runs WHERE run_id = %s", (run.run_id,))
    conn.commit()
    return {"frames": built["steps"], "seconds": round(seconds, 1), "frames_per_second": round(built["steps"] / seconds, 2),
            "objects": built["objects"], "relations": built["relations"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--room", default="FloorPlan28_v3")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--voxel", type=float, default=0.05)
    ap.add_argument("--inline-folds", action="store_true", help="fold in the frame's transaction (no store.Folder)")
    ap.add_argument("--scan", action="store_true", help="also time a full scan of the room")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    threadpool_limits(1, user_api="blas")
    with connect() as conn:
        report = {"load_average": os.getloadavg()[0]}
        report["fusion"] = fuse_frames(conn, args.room, args.frames, args.voxel, args.inline_folds)
        if args.scan:
            report["scan"] = full_scan(conn, args.room, args.voxel)
        report["load_average_after"] = os.getloadavg()[0]
    if args.json:
        print(json.dumps(report, indent=2))
        return
    f = report["fusion"]
    print(f"fusing one {f['size']} frame into PostgreSQL memory ({f['room']}, {f['frames']} frames of its scan, "
          f"{f['voxel']} m voxels; target 50 ms):")
    for key, label in (("numpy", "perception + back-projection + aggregation"),
                       ("db", f"writes + commit (a fold every {f['fold_every']} frames: {f['folds']})"),
                       ("fuse", "total")):
        print(f"  {label:<50} median {f[key]['median_ms']:7.1f} ms   p99 {f[key]['p99_ms']:7.1f} ms   "
              f"mean {f[key]['mean_ms']:7.1f} ms")
    if f["folds"] != "inline":
        print(f"  after the last frame, the wait for its folds: {f['fold_wait_ms']:.1f} ms")
    c = f["cpu_ms_per_frame"]
    print(f"  CPU per frame: {c['client']} ms here" + (f", {c['backend']} ms in the PostgreSQL backends" if "backend" in c else ""))
    rows = f["rows_per_frame"]
    print(f"  per frame (median): {rows['voxels']:,} voxels ({rows['of_them_occupied']:,} occupied, "
          f"the rest free space), {rows['labels']:,} labels")
    if "scan" in report:
        s = report["scan"]
        print(f"full scan: {s['frames']} frames in {s['seconds']} s ({s['frames_per_second']} frames/s), "
              f"{s['objects']} objects, {s['relations']} relations")
    print(f"load average (1 min) {report['load_average']:.2f} before, {report['load_average_after']:.2f} after")


if __name__ == "__main__":
    main()
