"""A top-down picture of one episode: what memory holds, the regions its question made relevant, the
cells the agent saw, and the path it walked on the reachable grid, with a legend and object labels."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from keqa.errors import BadInput

PX = 80                       # pixels per metre
SEEN = (205, 225, 245)        # cells memory observed
RELEVANT = (255, 200, 60)     # relevant cells still unobserved at the end
RELEVANT_SEEN = (250, 235, 170)
PATH = (220, 0, 0)
AGENT_PATHS = (PATH, (0, 90, 220), (150, 40, 170), (200, 120, 0), (0, 150, 150))   # agent 0, 1, ...
REACHABLE = (170, 170, 170)
LABEL_AREA = 0.12           # square metres: objects with a smaller footprint go unlabelled


def draw_episode(conn, episode_id: int, file: Path) -> tuple[int, int]:
    from PIL import Image, ImageDraw

    from keqa import agent
    from keqa.answer import plan_triplets
    from keqa.env import make_controller
    from keqa.memory import export, store
    from keqa.planner import regions

    row = conn.execute("SELECT room_id, run_id, plan_sql, policy, question, stop_reason, path_m, frames "
                       "FROM keqa.episodes WHERE episode_id = %s", (episode_id,)).fetchone()
    conn.commit()
    if row is None:
        raise BadInput(f"no episode {episode_id}", hint="keqa ask --explore --json says its episode")
    room, run_id, plan_sql, policy, question, stop, path_m, frames = row
    if run_id is None:
        raise BadInput(f"episode {episode_id}'s memory run is gone")
    run = store.get_run(conn, run_id)
    conn.commit()
    controller = make_controller(scene=room, width=run.settings["width"], height=run.settings["height"],
                                 fieldOfView=run.settings["fov"])
    try:
        reach = controller.step(action="GetReachablePositions")
        grid = agent.Grid(reach.metadata["actionReturn"])
        start = reach.metadata["agent"]["position"]
    finally:
        controller.stop()
    bounds = regions.Bounds.of(grid.xz, grid.y)
    r = None
    if plan_sql:
        r = regions.compute(conn, room, run_id, run.voxel, regions.triplets_json(plan_triplets(conn, plan_sql, room)),
                            bounds)
        conn.rollback()
    keys, cats = export.occupied_voxels(conn, run)
    boxes = conn.execute(
        """SELECT category, cube_ll_coord(box, 1), cube_ll_coord(box, 3), cube_ur_coord(box, 1), cube_ur_coord(box, 3)
             FROM keqa.perceived_objects p JOIN keqa.object_categories c USING (category)
            WHERE room_id = %s AND run_id = %s AND NOT c.structural ORDER BY object_id""", (room, run_id)).fetchall()
    plans = planned_by_agent(conn, run)
    agent_paths = conn.execute("SELECT agent_paths_m FROM keqa.episodes WHERE episode_id = %s",
                               (episode_id,)).fetchone()[0] or [path_m]
    conn.commit()

    lo, hi = bounds.lo[[0, 2]], bounds.hi[[0, 2]]
    legend_h = 104
    size = (np.ceil((hi - lo) * PX).astype(int) + 1)
    to_px = lambda x, z: ((x - lo[0]) * PX, (hi[1] - z) * PX)  # noqa: E731
    image = np.full((size[1], size[0], 3), 255, dtype=np.uint8)
    c = int(regions.CELL * PX)
    if r is not None:       # per column of cells: most of its relevant cells unobserved, some relevant, seen
        n_relevant = r.relevant.sum(axis=1)
        todo = (n_relevant > 0) & (r.todo.sum(axis=1) > 0.5 * n_relevant)
        seen, relevant = r.observed.any(axis=1), n_relevant > 0
        for (i, k), colour in [*((ik, SEEN) for ik in np.argwhere(seen)),
                               *((ik, RELEVANT_SEEN) for ik in np.argwhere(relevant & ~todo)),
                               *((ik, RELEVANT) for ik in np.argwhere(todo))]:
            u, v = to_px(bounds.lo[0] + i * regions.CELL, bounds.lo[2] + (k + 1) * regions.CELL)
            image[int(v):int(v) + c, int(u):int(u) + c] = colour
    for x, z in grid.xz:
        u, v = to_px(x, z)
        image[int(v) - 1:int(v) + 2, int(u) - 1:int(u) + 2] = REACHABLE
    structural = {c for (c,) in conn.execute("SELECT category FROM keqa.object_categories WHERE structural")}
    conn.commit()
    keep = np.array([cat is not None and cat not in structural for cat in cats], dtype=bool)
    keys, cats = keys[keep] if len(keys) else keys, [cat for cat, k in zip(cats, keep) if k]
    if len(keys):      # objects' voxels (not floor, walls, ceiling), each column its highest
        labelled = np.array([cat is not None for cat in cats])
        order = np.lexsort((keys[:, 1], labelled))
        colours = export._colours([cats[i] for i in order])
        s = max(1, int(round(run.voxel * PX)))
        for (i, _, k), colour in zip(keys[order], colours):
            u, v = to_px(i * run.voxel, (k + 1) * run.voxel)
            if 0 <= v < size[1]:
                image[int(v):int(v) + s, int(u):int(u) + s] = colour
    img = Image.fromarray(image)
    draw = ImageDraw.Draw(img)
    for category, x0, z0, x1, z1 in boxes:
        (u0, v0), (u1, v1) = to_px(x0, z1), to_px(x1, z0)
        draw.rectangle([u0, v0, u1, v1], outline=(0, 0, 0))
    for category, x0, z0, x1, z1 in boxes:
        if (x1 - x0) * (z1 - z0) < LABEL_AREA:
            continue
        u, v = to_px((x0 + x1) / 2, (z0 + z1) / 2)
        draw.text((u - 3 * len(category), v - 5), category, fill=(0, 0, 0))
    # each agent's path as walked: grid moves between its steps' positions, in order
    for a, (nodes, stops) in walks(grid, grid.nearest(start["x"], start["z"]), plans,
                                   run.settings.get("agents", 1)).items():
        colour = AGENT_PATHS[a % len(AGENT_PATHS)]
        line = [to_px(*grid.xz[n]) for n in nodes]
        if len(line) > 1:
            draw.line(line, fill=colour, width=2)
        for node, opened in dict.fromkeys(stops):
            u, v = to_px(*grid.xz[node])
            draw.ellipse([u - 3, v - 3, u + 3, v + 3], fill=(0, 120, 0) if opened else colour)
        u, v = line[0]
        draw.rectangle([u - 4, v - 4, u + 4, v + 4], outline=colour, width=2)
    # legend, below the map
    import textwrap

    lines = textwrap.wrap(f"{room}, {policy}: {question}", width=max(20, size[0] // 6))
    lines.append(f"{path_m:.2f} m walked, {frames} frames, stopped: {stop}")
    canvas = Image.new("RGB", (size[0], size[1] + legend_h + 14 * (len(lines) - 2)), (255, 255, 255))
    canvas.paste(img, (0, 0))
    img, draw = canvas, ImageDraw.Draw(canvas)
    y = size[1] + 4
    for n, text in enumerate(lines):
        draw.text((4, y + 14 * n), text, fill=(0, 0, 0))
    y += 14 * (len(lines) - 2)
    walkers = [(PATH, "path walked, views")] if len(agent_paths) == 1 else [
        (AGENT_PATHS[a % len(AGENT_PATHS)], f"agent {a}: {m:.2f} m, views") for a, m in enumerate(agent_paths)]
    items = [(SEEN, "cells memory observed"), (RELEVANT, "relevant, mostly unobserved"),
             (RELEVANT_SEEN, "relevant, mostly observed"), (REACHABLE, "reachable grid"), *walkers,
             ((0, 120, 0), "opened there"), ((0, 0, 0), "perceived boxes, labels")]
    rows = (len(items) + 1) // 2
    if rows > 4:           # more agents than the legend's four rows hold
        canvas = Image.new("RGB", (img.size[0], img.size[1] + 16 * (rows - 4)), (255, 255, 255))
        canvas.paste(img, (0, 0))
        img, draw = canvas, ImageDraw.Draw(canvas)
    for n, (colour, text) in enumerate(items):
        x0, y0 = 4 + (n % 2) * (size[0] // 2), y + 32 + (n // 2) * 16
        draw.rectangle([x0, y0, x0 + 10, y0 + 10], fill=colour, outline=(0, 0, 0))
        draw.text((x0 + 14, y0), text, fill=(0, 0, 0))
    file = Path(file)
    if file.suffix.lower() != ".png":
        raise BadInput(f"{file} is no .png file")
    img.save(file)
    return img.size


def planned_by_agent(conn, run) -> dict[int, list]:
    """{agent: its planned steps in order} of a memory run."""
    from keqa.agent import step_of

    out: dict[int, list] = {}
    for a, step in conn.execute("SELECT agent, step FROM keqa.memory_plans WHERE room_id = %s AND run_id = %s "
                                "ORDER BY agent, seq", (run.room_id, run.run_id)):
        out.setdefault(a, []).append(step_of(step))
    return out


def walks(grid, first: int, plans: dict[int, list], agents: int = 1) -> dict[int, tuple[list[int], list]]:
    """{agent: (the grid nodes it walked, [(node, opened) where it took a step])}: each agent from its
    start (the first agent at ``first``, the others where keqa.agent.spread_starts put them) through
    its steps' positions along shortest grid paths."""
    from keqa import agent

    starts = agent.spread_starts(grid, first, agents) if agents > 1 else [first]
    out = {}
    for a, steps in sorted(plans.items()):
        here = starts[a]
        nodes, stops = [here], []
        for step in steps:
            if isinstance(step, agent.Close):
                continue
            there = grid.node(step.x, step.z)
            nodes += grid.path(here, there)
            here = there
            stops.append((there, isinstance(step, agent.Open)))
        out[a] = (nodes, stops)
    return out
