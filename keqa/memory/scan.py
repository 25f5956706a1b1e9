"""A full scan of a room: keqa.agent's episode loop with the full-scan policy, every frame fused into
the run's memory, then objects and relations built.

The plan (keqa.agent.FullScanPolicy): of the reachable positions (GetReachablePositions), the one
nearest the centre of each ``spacing`` cell; at each, a look around (yaws 0, 90, 180, 270 at horizons
0, 30 and 60: 12 frames). Then, from the memory those frames gave, each perceived object of an
openable receptacle category within reach of a viewpoint is opened by pointing at it (ai2thor's
``OpenObject(x=, y=)``), looked into (facing it, at the horizon of its centre and 60 degrees down,
from the viewpoint and from the reachable position nearest it) and closed. The agent walks between
viewpoints on the reachable grid.

Resuming: the steps the policy decided are stored (keqa.memory_plans); a resumed scan takes the ones
not taken yet, so its memory is the memory of an uninterrupted run.
"""

from __future__ import annotations

from keqa import agent
from keqa.errors import KeqaError
from keqa.memory import store
from keqa.perception.fusion import DEFAULT_VOXEL

SPACING = agent.SPACING
WIDTH, HEIGHT, FOV = agent.WIDTH, agent.HEIGHT, agent.FOV


def scan(conn, room: str | None = None, perception: str = "gt", voxel: float = DEFAULT_VOXEL,
         resume: int | None = None, max_steps: int | None = None, spacing: float = SPACING,
         progress=None, before_commit=None, perception_flags: dict | None = None) -> tuple[store.Run, dict]:
    """Scan ``room`` into a new run (or continue run ``resume``); the run and what was built.

    ``perception_flags``: keyword arguments of the perception mode (noisy's miss=0.2, learned's
    threshold=0.3); a resumed run perceives with the flags it was started with.
    ``max_steps`` stops once the run holds that many frames (status 'interrupted', resumable).
    ``progress(done, total)`` is called after each frame (total: None, the plan grows as memory does);
    ``before_commit`` see store.write_frame.
    """
    if resume is None and room is None:
        raise KeqaError("a scan needs --scene ROOM, or --resume RUN")
    if resume is not None:
        run = store.get_run(conn, resume)
        if run.settings.get("kind") != "full_scan":
            raise KeqaError(f"run {run.run_id} is no full scan")
        spacing = float(run.settings.get("policy_settings", {}).get("spacing", spacing))
        conn.commit()
    episode = agent.explore(conn, room, agent.FullScanPolicy(spacing), perception=perception, voxel=voxel,
                            max_steps=max_steps, resume=resume, perception_flags=perception_flags,
                            progress=progress, before_commit=before_commit, kind="full_scan")
    return episode.run, episode.built | {"steps": episode.run.steps, "total": planned_frames(conn, episode.run),
                                         "path_m": episode.path_m, "moves": episode.moves}


def planned_frames(conn, run: store.Run) -> int:
    """Frames the run's policy has decided so far."""
    n = conn.execute("SELECT count(*) FROM keqa.memory_plans WHERE room_id = %s AND run_id = %s AND step ? 'look'",
                     (run.room_id, run.run_id)).fetchone()[0]
    conn.commit()
    return int(n)
