"""A run's memory as files: a coloured point cloud of its occupied voxels (PLY, via open3d) and a
top-down PNG with the perceived boxes and the agent's path."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from keqa.errors import BadInput
from keqa.memory.store import Run, path

PIXELS_PER_METRE = 100

# Each occupied voxel once, with the category of its highest score (or none).
_OCCUPIED = """
    SELECT DISTINCT ON (v.i, v.j, v.k) v.i, v.j, v.k, l.category
      FROM keqa.memory_voxels_occupied v
      LEFT JOIN keqa.memory_voxel_labels_fused l USING (room_id, run_id, i, j, k)
     WHERE v.room_id = %s AND v.run_id = %s
     ORDER BY v.i, v.j, v.k, l.score DESC NULLS LAST, l.category"""
UNLABELLED = (225, 225, 225)


def occupied_voxels(conn, run: Run) -> tuple[np.ndarray, list[str | None]]:
    rows = conn.execute(_OCCUPIED, (run.room_id, run.run_id)).fetchall()
    keys = np.array([r[:3] for r in rows], dtype=np.int64).reshape(-1, 3)
    return keys, [r[3] for r in rows]


def _colours(categories: list[str | None]) -> np.ndarray:
    from keqa.env.render import category_colour   # the simulator's semantic colours

    cache: dict = {}
    return np.array([cache.setdefault(c, category_colour(c) if c else UNLABELLED) for c in categories],
                    dtype=np.uint8).reshape(-1, 3)


def _writable(file: Path, suffix: str) -> Path:
    file = Path(file)
    if file.suffix.lower() != suffix:
        raise BadInput(f"{file} should end in {suffix}")
    if not file.parent.exists():
        raise BadInput(f"folder {file.parent} does not exist")
    return file


def export_ply(conn, run: Run, file: Path) -> int:
    """Write the voxel centres, coloured by category; the number of points."""
    from keqa.env.o3d import open3d

    file = _writable(file, ".ply")
    keys, cats = occupied_voxels(conn, run)
    o3d = open3d()
    cloud = o3d.geometry.PointCloud()
    cloud.points = o3d.utility.Vector3dVector((keys + 0.5) * run.voxel)
    cloud.colors = o3d.utility.Vector3dVector(_colours(cats) / 255.0)
    if not o3d.io.write_point_cloud(str(file), cloud):
        raise BadInput(f"open3d could not write {file}")
    return len(keys)


def export_topdown(conn, run: Run, file: Path) -> tuple[int, int]:
    """A top-down image (x right, z up): each column's highest occupied voxel in its category's
    colour, the perceived boxes' outlines and the agent's path; the image size."""
    from PIL import Image, ImageDraw

    file = _writable(file, ".png")
    keys, cats = occupied_voxels(conn, run)
    boxes = conn.execute(
        """SELECT category, cube_ll_coord(box, 1), cube_ll_coord(box, 3), cube_ur_coord(box, 1), cube_ur_coord(box, 3)
             FROM keqa.perceived_objects p JOIN keqa.object_categories c USING (category)
            WHERE room_id = %s AND run_id = %s AND NOT c.structural ORDER BY object_id""",
        (run.room_id, run.run_id)).fetchall()
    steps = path(conn, run)
    xz = [((k[0] + 0.5) * run.voxel, (k[2] + 0.5) * run.voxel) for k in keys] + [(s[2], s[3]) for s in steps]
    if not xz:
        raise BadInput(f"run {run.run_id} has no memory yet")
    pts = np.array(xz)
    lo, hi = pts.min(axis=0) - 0.2, pts.max(axis=0) + 0.2
    size = np.ceil((hi - lo) * PIXELS_PER_METRE).astype(int) + 1
    to_px = lambda x, z: ((x - lo[0]) * PIXELS_PER_METRE, (hi[1] - z) * PIXELS_PER_METRE)  # noqa: E731
    image = np.full((size[1], size[0], 3), 255, dtype=np.uint8)
    if len(keys):
        # Walls and ceiling (unlabelled) first, then labelled voxels from low to high, so each
        # column shows its highest object.
        labelled = np.array([c is not None for c in cats])
        order = np.lexsort((keys[:, 1], labelled))
        colours = _colours([cats[i] for i in order])
        s = max(1, int(round(run.voxel * PIXELS_PER_METRE)))
        for (i, _, k), colour in zip(keys[order], colours):
            u, v = to_px(i * run.voxel, (k + 1) * run.voxel)
            image[int(v):int(v) + s, int(u):int(u) + s] = colour
    img = Image.fromarray(image)
    draw = ImageDraw.Draw(img)
    for _, x0, z0, x1, z1 in boxes:
        (u0, v0), (u1, v1) = to_px(x0, z1), to_px(x1, z0)
        draw.rectangle([u0, v0, u1, v1], outline=(0, 0, 0))
    if steps:
        line = [to_px(s[2], s[3]) for s in steps]
        if len(line) > 1:
            draw.line(line, fill=(220, 0, 0), width=2)
        for u, v in dict.fromkeys(line):
            draw.ellipse([u - 3, v - 3, u + 3, v + 3], fill=(220, 0, 0))
    img.save(file)
    return img.size
