"""Benchmark of the simulator: steps per second with rendering, and the render alone.

    python bench/bench_env.py [--steps 500] [--size 300] [--seed 0] [--json]

On a few rooms (a kitchen, a living room, a bedroom, a bathroom; loaded by `keqa scenes load`),
one process on one core: a seeded random walk of ai2thor actions (moves, turns, looking up and
down), each step's RGB frame, depth and instance segmentation taken from the event, as an
agent loop reads them. Twice: as the Controller runs (it keeps recent views, so a view seen
again, after four turns or a step back, is not rendered again), cold (every step rendered,
adaptively: rays through every 4th pixel of every 4th row, blocks on one face filled from its
plane, the rest refined to 2x2 blocks and single pixels), and cold with a ray through every pixel.
Then the render alone: raycasting, and raycasting with shading, at a fixed pose (median wall
time, and mean CPU time). Steps per CPU-second (process time) say what one core would give where
the machine is shared and wall time is not. ai2thor itself does about 13 actions/s per thread.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")        # one core: no BLAS or OpenMP threads
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import random  # noqa: E402
import time  # noqa: E402

from keqa.env import camera  # noqa: E402
from keqa.env.controller import Controller  # noqa: E402
from latency import summary  # noqa: E402  (bench/latency.py, beside this script)

ROOMS = ["FloorPlan28_v3", "FloorPlan201_v1", "FloorPlan301_v0", "FloorPlan401_v0"]
ACTIONS = ["MoveAhead", "MoveAhead", "MoveBack", "MoveLeft", "MoveRight", "RotateLeft", "RotateRight",
           "LookUp", "LookDown"]


def walk(room: str, steps: int, size: int, seed: int, frame_cache: int, exact: bool) -> dict:
    c = Controller(scene=room, width=size, height=size, frame_cache=frame_cache, exact_rays=exact)
    rng = random.Random(seed)
    ms, failed = [], 0
    cpu = time.process_time()
    for _ in range(steps):
        action = rng.choice(ACTIONS)
        t = time.perf_counter()
        e = c.step(action=action)
        e.frame, e.depth_frame, e.instance_segmentation_frame
        ms.append((time.perf_counter() - t) * 1000)
        failed += not e.metadata["lastActionSuccess"]
    cpu = time.process_time() - cpu
    c.stop()
    return {"ms": ms, "failed": failed, "cpu_s": cpu}


def render_alone(room: str, size: int, repeats: int = 100) -> dict:
    c = Controller(scene=room, width=size, height=size, frame_cache=0)
    agent = c.agents[0]
    c2w = agent.camera_to_world(c.camera_height)
    intr = camera.Intrinsics(size, size, 90.0)
    out = {}
    for exact in (False, True):
        cast, full, cast_cpu, shade_cpu = [], [], 0.0, 0.0
        for _ in range(repeats):
            t, p = time.perf_counter(), time.process_time()
            view = c.renderer.render(intr, c2w, c.open_ids, exact=exact)
            cast.append((time.perf_counter() - t) * 1000)
            cast_cpu += time.process_time() - p
            view.rgb
            full.append((time.perf_counter() - t) * 1000)
            shade_cpu += time.process_time() - p
        out["exact" if exact else "adaptive"] = {"raycast": summary(cast), "raycast_and_shade": summary(full),
                                                 "raycast_cpu_ms": round(1000 * cast_cpu / repeats, 2),
                                                 "raycast_and_shade_cpu_ms": round(1000 * shade_cpu / repeats, 2)}
    c.stop()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500, help="steps of the random walk per room")
    parser.add_argument("--size", type=int, default=300, help="image width and height")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    for room in ROOMS:   # warm-up: each room's data, geometry and scenes built once
        Controller(scene=room, width=args.size, height=args.size).step(action="RotateLeft")

    out = {"size": args.size, "steps_per_room": args.steps, "rooms": ROOMS}
    for name, cache, exact in (("walk", 32, False), ("walk_cold", 0, False), ("walk_cold_exact", 0, True)):
        ms, failed, cpu = [], 0, 0.0
        for k, room in enumerate(ROOMS):
            r = walk(room, args.steps, args.size, args.seed + k, cache, exact)
            ms += r["ms"]
            failed += r["failed"]
            cpu += r["cpu_s"]
        out[name] = {"steps_per_s": round(1000 * len(ms) / sum(ms), 1),
                     "steps_per_cpu_s": round(len(ms) / cpu, 1), **summary(ms), "refused_moves": failed}
    out["render"] = {room: render_alone(room, args.size) for room in ROOMS}

    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"keqa simulator, {args.size}x{args.size}, RGB + depth + instance segmentation, one process, "
          f"{args.steps} random-walk steps in each of {', '.join(ROOMS)}")
    for name, label in (("walk", "as it runs (recent views kept)"), ("walk_cold", "cold (every step rendered)"),
                        ("walk_cold_exact", "cold, a ray through every pixel")):
        r = out[name]
        print(f"  {label:32s} {r['steps_per_s']:7.1f} steps/s ({r['steps_per_cpu_s']:.1f} per CPU-second)   "
              f"median {r['median_ms']:.2f} ms, p99 {r['p99_ms']:.2f} ms per step "
              f"({r['refused_moves']} moves refused by collisions)")
    for room, r in out["render"].items():
        for mode in ("adaptive", "exact"):
            print(f"  render alone, {room:16s} {mode:8s} raycast median {r[mode]['raycast']['median_ms']:.2f} ms "
                  f"({r[mode]['raycast_cpu_ms']:.2f} ms CPU), with shading "
                  f"{r[mode]['raycast_and_shade']['median_ms']:.2f} ms ({r[mode]['raycast_and_shade_cpu_ms']:.2f} ms CPU)")


if __name__ == "__main__":
    main()
