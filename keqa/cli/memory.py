"""``keqa scan`` and ``keqa memory``: full scans into PostgreSQL memory, and what a run holds."""

from __future__ import annotations

import json
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from keqa.db import connect, migrate
from keqa.errors import BadInput
from keqa.paths import writable_file
from keqa.perception import MODES
from keqa.perception.base import parse_flags
from keqa.perception.fusion import DEFAULT_VOXEL, check_voxel

app = typer.Typer(help="A memory run: list, show, export as a point cloud or a top-down image.",
                  no_args_is_help=True)
console = Console()


def scan(
    scene: str = typer.Option(None, "--scene", help="The room to scan, e.g. FloorPlan28_v3."),
    perception: str = typer.Option("gt", "--perception", help=f"Perception mode: {', '.join(MODES)}."),
    flag: list[str] = typer.Option(None, "--perception-flag", metavar="KEY=VALUE",
                                   help="A flag of the perception mode (repeat for more): noisy's miss=0.2, "
                                        "false_label, erode, dilate, score_noise, confusion=random, seed; "
                                        "learned's threshold=0.3, checkpoint=PATH."),
    voxel: float = typer.Option(DEFAULT_VOXEL, "--voxel", help="Voxel size in metres."),
    resume: int = typer.Option(None, "--resume", help="Continue this interrupted run."),
    max_steps: int = typer.Option(None, "--max-steps", min=1,
                                  help="Stop once the run holds this many frames (resume it later)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
) -> None:
    """Scan a room: visit covering viewpoints, look around, look into openable receptacles, fuse
    every frame into a memory run, then build its objects and relations. Prints the run id."""
    from tqdm import tqdm

    from keqa.memory.scan import scan as run_scan

    if scene is None and resume is None:
        raise BadInput("a scan needs --scene ROOM, or --resume RUN", hint="e.g. keqa scan --scene FloorPlan28_v3")
    check_voxel(voxel)
    flags = parse_flags(flag)
    migrate.migrate()
    bar = None

    def progress(done, total):
        nonlocal bar
        if quiet:
            return
        if bar is None:
            bar = tqdm(total=total, initial=done - 1, desc="scan", unit="frame")
        bar.update(1)

    with connect() as conn:
        try:
            run, built = run_scan(conn, scene, perception=perception, voxel=voxel, resume=resume,
                                  max_steps=max_steps, progress=progress, perception_flags=flags)
        finally:
            if bar is not None:
                bar.close()
    if run.status == "done":
        console.print(f"run {run.run_id}: {run.room_id}, {built['steps']} frames, {built['objects']} objects, "
                      f"{built['relations']} relations")
    else:
        console.print(f"run {run.run_id}: {run.room_id}, stopped at {built['steps']} of {built['total']} frames; "
                      f"continue with keqa scan --resume {run.run_id}")
    print(run.run_id)


@app.command("list")
def list_runs(as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """Every memory run: room, status, frames, objects."""
    from keqa.memory import store

    with connect() as conn:
        rows = store.list_runs(conn)
    if as_json:
        print(json.dumps([{"run": r[0], "room": r[1], "status": r[2], "started_at": r[3].isoformat(),
                           "settings": r[4], "steps": r[5], "objects": r[6]} | ({"lost": r[7]} if r[7] else {})
                          for r in rows], indent=2))
        return
    table = Table(title="memory runs")
    for column in ("run", "room", "status", "started", "perception", "voxel", "frames", "objects"):
        table.add_column(column)
    for run_id, room, status, started, settings, steps, objects, _ in rows:
        table.add_row(str(run_id), room, status, started.strftime("%Y-%m-%d %H:%M"),
                      str(settings.get("perception", {}).get("mode", "")), str(settings.get("voxel", "")),
                      str(steps), str(objects))
    console.print(table)


@app.command()
def show(run: str = typer.Argument(..., help="A run id (keqa memory list)."),
         as_json: bool = typer.Option(False, "--json", help="Print JSON.")) -> None:
    """What a run's memory holds: frames, voxels seen and occupied, objects, relations."""
    from keqa.memory import store

    with connect() as conn:
        counts = store.counts(conn, store.get_run(conn, run))
    if as_json:
        print(json.dumps(counts, indent=2))
        return
    for key, value in counts.items():
        console.print(f"{key}: {value}")


@app.command()
def export(run: str = typer.Argument(..., help="A run id."),
           ply: Path = typer.Option(..., "--ply", help="Write the occupied voxels here, coloured by category.")) -> None:
    """The voxel reconstruction as a coloured point cloud (PLY, open3d)."""
    from keqa.memory import export as exporting, store

    writable_file(ply, "--ply")
    with connect() as conn:
        n = exporting.export_ply(conn, store.get_run(conn, run), ply)
    console.print(f"wrote {n:,} points to {ply}")


@app.command()
def topdown(run: str = typer.Argument(..., help="A run id."),
            png: Path = typer.Option(..., "--png", help="Write the image here.")) -> None:
    """A top-down image of the memory with the perceived boxes and the agent's path."""
    from keqa.memory import export as exporting, store

    writable_file(png, "--png")
    with connect() as conn:
        w, h = exporting.export_topdown(conn, store.get_run(conn, run), png)
    console.print(f"wrote {w}x{h} image to {png}")


@app.command()
def episode(episode_id: int = typer.Argument(..., help="An episode id (keqa ask --explore --json says it)."),
            png: Path = typer.Option(..., "--png", help="Write the image here.")) -> None:
    """A top-down image of one episode: memory, the question's regions, the cells seen, the path walked."""
    from keqa.planner.topdown import draw_episode

    with connect() as conn:
        w, h = draw_episode(conn, episode_id, png)
    console.print(f"wrote {w}x{h} image to {png}")
