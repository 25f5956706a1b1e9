"""``keqa env``: look at the simulator: render a view of a room, count where an agent can stand."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import typer

from keqa.env import ENVS, make_controller
from keqa.errors import BadInput
from keqa.paths import writable_dir

app = typer.Typer(help="The embodied simulator: rooms rendered from an agent's camera (ai2thor's API).",
                  no_args_is_help=True)


MIN_GRID, MAX_GRID = 0.05, 2.0   # metres: finer grids take minutes to flood, coarser reach nothing


def parse_pose(text: str) -> tuple[float, float, float, float]:
    """'x,z,yaw,horizon' (metres, degrees) -> four floats."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise BadInput(f"--pose {text!r} is not x,z,yaw,horizon",
                       hint="e.g. --pose -2.5,-1.5,90,30 (metres; yaw 0 faces +z, 90 faces +x; horizon >0 looks down)")
    return tuple(values)


def depth_colours(depth: np.ndarray) -> np.ndarray:
    """Depth as an (H, W, 3) uint8 image: near is bright yellow, far dark blue; 0 (no hit) black."""
    valid = depth > 0
    far = float(depth[valid].max()) if valid.any() else 1.0
    t = np.clip(depth / max(far, 1e-6), 0.0, 1.0)
    stops = np.array([[255, 240, 80], [230, 90, 40], [120, 30, 110], [20, 20, 80]], dtype=float)
    pos = t * (len(stops) - 1)
    k = np.minimum(pos.astype(int), len(stops) - 2)
    f = (pos - k)[..., None]
    out = stops[k] * (1 - f) + stops[k + 1] * f
    out[~valid] = 0
    return out.astype(np.uint8)


@app.command()
def render(
    scene: str = typer.Option(..., "--scene", "-s", help="Room id, e.g. FloorPlan28_v3 (loaded by keqa scenes load)."),
    pose: str = typer.Option(None, "--pose", "-p",
                             help="x,z,yaw,horizon: metres and degrees (yaw 0 faces +z, 90 faces +x; horizon "
                                  "positive looks down, -30..60). Default: the room's agent start."),
    width: int = typer.Option(300, "--width", min=1, max=4096, help="Image width in pixels."),
    height: int = typer.Option(300, "--height", min=1, max=4096, help="Image height in pixels."),
    fov: float = typer.Option(90.0, "--fov", help="Vertical field of view, degrees (ai2thor's fieldOfView)."),
    out: Path = typer.Option(Path("."), "--out", "-o", help="Folder to write the images into (made if missing)."),
    env: str = typer.Option("keqa", "--env", help=f"Simulator: {' or '.join(ENVS)} (needs ai2thor with its build)."),
) -> None:
    """Render one view of a room: rgb.png, depth.png (colour-mapped) and depth.npy (metres),
    instances.png and semantic.png (segmentation colours as ai2thor's)."""
    from PIL import Image

    chosen = parse_pose(pose) if pose is not None else None
    if not (math.isfinite(fov) and 1 <= fov <= 179):
        raise BadInput(f"--fov {fov:g} is no field of view", hint="degrees between 1 and 179 (ai2thor's default 90)")
    writable_dir(out, "--out")
    controller = make_controller(env, scene=scene, width=width, height=height, fieldOfView=fov)
    try:
        event = controller.last_event
        if chosen is not None:
            x, z, yaw, horizon = chosen
            y = event.metadata["agent"]["position"]["y"]
            event = controller.step(action="Teleport", position={"x": x, "y": y, "z": z},
                                    rotation={"x": 0, "y": yaw, "z": 0}, horizon=horizon)
        out.mkdir(parents=True, exist_ok=True)
        written = {
            "rgb.png": event.frame,
            "depth.png": depth_colours(event.depth_frame),
            "instances.png": event.instance_segmentation_frame,
            "semantic.png": event.semantic_segmentation_frame,
        }
        for name, image in written.items():
            Image.fromarray(image).save(out / name)
        np.save(out / "depth.npy", event.depth_frame)
        agent = event.metadata["agent"]
        p = agent["position"]
        typer.echo(f"{scene}: agent at x {p['x']:.2f}, z {p['z']:.2f}, yaw {agent['rotation']['y']:g}°, "
                   f"horizon {agent['cameraHorizon']:g}°; {width}x{height}, fov {fov:g}°")
        visible = [o["objectId"] for o in event.metadata["objects"] if o["visible"]]
        in_view = len(event.instance_masks)
        typer.echo(f"{in_view} objects in view, {len(visible)} visible within 1.5 m"
                   + (f": {', '.join(visible)}" if visible else ""))
        for name in [*written, "depth.npy"]:
            typer.echo(f"wrote {out / name}")
    finally:
        controller.stop()


@app.command()
def reachable(
    scene: str = typer.Option(..., "--scene", "-s", help="Room id, e.g. FloorPlan28_v3."),
    grid: float = typer.Option(0.25, "--grid", help="Grid size in metres (ai2thor's gridSize)."),
) -> None:
    """Count the grid points an agent can reach from the room's start (GetReachablePositions)."""
    if not (math.isfinite(grid) and MIN_GRID <= grid <= MAX_GRID):
        raise BadInput(f"--grid {grid:g} is out of range", hint=f"a grid size in metres from {MIN_GRID} to {MAX_GRID} "
                       "(ai2thor's default 0.25)")
    controller = make_controller("keqa", scene=scene, gridSize=grid, width=16, height=16)
    try:
        event = controller.step(action="GetReachablePositions")
        points = event.metadata["actionReturn"]
        start = event.metadata["agent"]["position"]
        xs, zs = [q["x"] for q in points], [q["z"] for q in points]
        typer.echo(f"{scene}: {len(points)} reachable positions on the {grid:g} m grid from the start "
                   f"(x {start['x']:.2f}, z {start['z']:.2f}); x {min(xs):.2f}..{max(xs):.2f}, "
                   f"z {min(zs):.2f}..{max(zs):.2f}")
    finally:
        controller.stop()
