"""Rendering a room by raycasting (open3d's RaycastingScene): RGB, depth, instances, categories.

Every object is one geometry of the scene, so a ray's geometry id is the object it hit. The
scene is built once per room and state of its openable receptacles, and cached. Rays go through
every other pixel; a 2x2 block whose corner rays hit one face of one object is filled from that
face's plane, and the other pixels get rays of their own (``render(exact=True)``: a ray each).
Everything here is a flat face, so the fill is what the rays would give, except where an object
under two pixels across hides inside a block (99.99% of pixels agree with exact rendering).

Objects are their boxes. Openable receptacles (Fridge, Cabinet, Drawer, Microwave, Box ...) as
AI2-THOR has them: closed, a solid box that hides what is inside; open, a hollow shell (five
faces of the box, zero-thickness walls) whose open face is the one toward the room's centre (the
door side of furniture standing against a wall), or the top for drawers and lids. A drawer, open,
slides out of its cabinet by most of its depth, with what it holds. Doors are not drawn swung
open. Containers that cannot close (sinks, bowls) are open at the top, and furniture holding
other objects inside its box (a side table's shelves) on the side toward the room (room.py).

Shading (all vectorised numpy, no per-pixel Python): Lambert from the hit normals under one
point light below the ceiling and an ambient term, both varied per room and ``lighting_seed``;
a base colour per category, varied per instance; a procedural texture (fine grain from a hash of
the hit point's 1.5 cm cell, and soft stripes whose direction and period vary per instance).
"""

from __future__ import annotations

import colorsys
import hashlib
from dataclasses import dataclass
import numpy as np

from keqa.env import camera
from keqa.env.o3d import open3d
from keqa.env.room import Room, RoomObject

DRAWER_PULL = 0.8     # an open drawer comes out by this fraction of its depth
GRAIN_CELL = 0.015    # metres: the texture's grain
# Colours that make a room read as a room; other categories get one from their name's hash.
BASE_COLOURS = {
    "Floor": (0.55, 0.42, 0.30), "Wall": (0.86, 0.84, 0.80), "Ceiling": (0.95, 0.95, 0.94),
    "CounterTop": (0.62, 0.60, 0.58), "Cabinet": (0.70, 0.55, 0.38), "Drawer": (0.68, 0.53, 0.37),
    "Fridge": (0.85, 0.86, 0.88), "Window": (0.65, 0.80, 0.92), "Bed": (0.78, 0.74, 0.70),
}


def _unit_hash(*parts: str) -> np.ndarray:
    """Eight numbers in [0, 1) fixed by the parts (stable across processes, unlike hash())."""
    digest = hashlib.sha256("/".join(parts).encode()).digest()
    return np.frombuffer(digest[:16], dtype=np.uint16) / 65536.0


def category_colour(category: str) -> tuple[int, int, int]:
    """The semantic segmentation colour of a category (stable, from its name)."""
    h = _unit_hash("semantic", category)
    return tuple(int(c * 255) for c in colorsys.hsv_to_rgb(h[0], 0.45 + 0.5 * h[1], 0.45 + 0.5 * h[2]))


def instance_colours(object_ids: list[str]) -> list[tuple[int, int, int]]:
    """One distinct colour per object (from its id's hash; a clash moves to the next free one)."""
    seen, out = set(), []
    for object_id in object_ids:
        value = int.from_bytes(hashlib.sha256(f"instance/{object_id}".encode()).digest()[:3], "big")
        while value in seen or value == 0:
            value = (value + 0x9E3779) % (1 << 24)
        seen.add(value)
        out.append((value >> 16, (value >> 8) & 255, value & 255))
    return out


def _base_colour(obj: RoomObject) -> np.ndarray:
    h = _unit_hash("base", obj.category)
    if obj.category in BASE_COLOURS:
        rgb = BASE_COLOURS[obj.category]
    else:
        rgb = colorsys.hsv_to_rgb(h[0], 0.25 + 0.5 * h[1], 0.45 + 0.45 * h[2])
    hue, sat, val = colorsys.rgb_to_hsv(*rgb)
    j = _unit_hash("instance", obj.object_id)   # instances of a category differ a little
    hue = (hue + 0.06 * (j[0] - 0.5)) % 1.0
    sat = float(np.clip(sat * (0.8 + 0.4 * j[1]), 0, 1))
    val = float(np.clip(val * (0.85 + 0.3 * j[2]), 0, 1))
    return np.array(colorsys.hsv_to_rgb(hue, sat, val), dtype=np.float32)


# Faces of a box given as geometry.corners order (corner k has bits (x, y, z) = (k>>2, k>>1, k) & 1):
# (axis, side) -> its four corners in a cycle.
def _face(axis: int, side: int) -> list[int]:
    others = [a for a in range(3) if a != axis]
    cycle = [(0, 0), (0, 1), (1, 1), (1, 0)]
    out = []
    for b, c in cycle:
        bits = [0, 0, 0]
        bits[axis], bits[others[0]], bits[others[1]] = side, b, c
        out.append(bits[0] * 4 + bits[1] * 2 + bits[2])
    return out


FACES = {(axis, side): _face(axis, side) for axis in range(3) for side in (0, 1)}


def box_triangles(corners: np.ndarray, skip: tuple[int, int] | None = None) -> np.ndarray:
    """(n, 3) corner indices of the triangles of a box's faces, leaving out face ``skip``."""
    tris = []
    for key, (a, b, c, d) in FACES.items():
        if key != skip:
            tris += [(a, b, c), (a, c, d)]
    return np.array(tris, dtype=np.int32)


def box_mesh(corners: np.ndarray, skip: tuple[int, int] | None = None,
             holes: list[tuple[float, float, float, float, bool]] = ()) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, triangles) of a box's faces, leaving out face ``skip``, with ``holes`` (room.py's
    RoomObject.holes) cut out of its top face, and out of its bottom face where ``through``.

    A face with holes is the grid cells between the holes' edges that no hole covers, each two
    consecutive triangles (the renderer reads a face as a pair of triangles)."""
    if not holes:
        return corners, box_triangles(corners, skip)
    origin, ex, ez = corners[0], corners[4] - corners[0], corners[1] - corners[0]
    up = corners[2] - corners[0]
    top = (1, 1) if up[1] > 0 else (1, 0)
    vertices, triangles = [corners], []
    for key, (a, b, c, d) in FACES.items():
        if key == skip:
            continue
        cut = [h for h in holes if key == top or (key[0] == 1 and h[4])]
        if not cut:
            triangles += [(a, b, c), (a, c, d)]
            continue
        us = np.unique(np.clip([0.0, 1.0] + [x for h in cut for x in (h[0], h[2])], 0.0, 1.0))
        vs = np.unique(np.clip([0.0, 1.0] + [x for h in cut for x in (h[1], h[3])], 0.0, 1.0))
        base = origin + (up if key[1] == 1 else 0.0)
        for u0, u1 in zip(us[:-1], us[1:]):
            for v0, v1 in zip(vs[:-1], vs[1:]):
                cu, cv = (u0 + u1) / 2, (v0 + v1) / 2
                if any(h[0] < cu < h[2] and h[1] < cv < h[3] for h in cut):
                    continue
                n = sum(len(v) for v in vertices)
                vertices.append(np.array([base + u0 * ex + v0 * ez, base + u0 * ex + v1 * ez,
                                          base + u1 * ex + v1 * ez, base + u1 * ex + v0 * ez]))
                triangles += [(n, n + 1, n + 2), (n, n + 2, n + 3)]
    return np.concatenate(vertices), np.array(triangles, dtype=np.int32)


def _outward(corners: np.ndarray, key: tuple[int, int]) -> np.ndarray:
    face = corners[FACES[key]].mean(axis=0)
    return face - corners.mean(axis=0)


def open_face(obj: RoomObject, room: Room) -> tuple[int, int]:
    """Which face of a hollow object is open: its top, or the side facing the room's centre."""
    corners = obj.box_corners()
    if obj.opening == "top":
        return max(FACES, key=lambda k: _outward(corners, k)[1])
    centre = np.array([room.extent[:, 0].mean(), 0.0, room.extent[:, 1].mean()])
    towards = centre - corners.mean(axis=0)
    towards[1] = 0.0

    def score(k):
        n = _outward(corners, k)
        n[1] = 0.0
        return float(n @ towards) / (np.linalg.norm(n) + 1e-9)
    return max(FACES, key=score)


def drawn_open(obj: RoomObject, open_ids: frozenset[str]) -> bool:
    """Whether the object is drawn hollow now: always for containers, while open for openables."""
    return obj.opening is not None and (not obj.openable or obj.object_id in open_ids)


def drawer_shift(obj: RoomObject, room: Room) -> np.ndarray:
    """How far an open drawer slides out: along its horizontal side toward the room's centre."""
    corners = obj.box_corners()
    centre = np.array([room.extent[:, 0].mean(), 0.0, room.extent[:, 1].mean()])
    towards = centre - corners.mean(axis=0)
    sides = [k for k in FACES if k[0] != 1]
    best = max(sides, key=lambda k: float(_outward(corners, k) @ towards) / np.linalg.norm(_outward(corners, k)))
    n = _outward(corners, best)
    return 2.0 * n * DRAWER_PULL   # the face is half the box's depth from its centre


def object_shifts(room: Room, open_ids: frozenset[str]) -> dict[str, np.ndarray]:
    """Where open drawers and what they hold have moved to."""
    shifts = {}
    for object_id in open_ids:
        obj = room.object(object_id)
        if obj.category == "Drawer":
            d = drawer_shift(obj, room)
            for o in [obj, *room.children(object_id)]:
                shifts[o.object_id] = d
    return shifts


class Frame:
    """One rendered view: depth and object index at once, RGB shaded on first use (perception
    from ground-truth segmentation needs only the first two).

    ``object_index`` is -1 where a ray hit nothing (never, in a closed room); depth is 0 there.
    """

    def __init__(self, shade, depth: np.ndarray, object_index: np.ndarray):
        self._shade = shade
        self._rgb = None
        self.depth = depth                  # (H, W) float32, metres along the optical axis
        self.object_index = object_index    # (H, W) int32 into Room.objects

    @property
    def rgb(self) -> np.ndarray:
        """(H, W, 3) uint8."""
        if self._rgb is None:
            self._rgb, self._shade = self._shade(), None
        return self._rgb


class RoomRenderer:
    """Renders one room; the raycasting scene is cached per state of its openable receptacles."""

    def __init__(self, room: Room, lighting_seed: int = 0):
        self.room = room
        self.lighting_seed = lighting_seed
        objects = room.objects
        self.base = np.stack([_base_colour(o) for o in objects] + [np.zeros(3, np.float32)]).astype(np.float32)
        params = np.stack([_unit_hash("texture", o.object_id)[:4] for o in objects] + [np.zeros(4)])
        angle = params[:, 0] * np.pi
        self.stripe_dir = np.stack([np.cos(angle), params[:, 1] - 0.5, np.sin(angle)], axis=-1).astype(np.float32)
        self.stripe_dir *= (2 * np.pi / (0.04 + 0.25 * params[:, 2]))[:, None].astype(np.float32)
        self.stripe_amp = (0.03 + 0.07 * params[:, 3]).astype(np.float32)
        light = _unit_hash("light", room.room_id, str(lighting_seed))
        (x0, z0), (x1, z1) = room.extent
        self.light_pos = np.array([x0 + (x1 - x0) * (0.3 + 0.4 * light[0]), room.ceiling_y - 0.3,
                                   z0 + (z1 - z0) * (0.3 + 0.4 * light[1])], dtype=np.float32)
        warm = 0.08 * (light[2] - 0.5)
        self.light_colour = ((0.85 + 0.3 * light[3]) * np.array([1 + warm, 1.0, 1 - warm])).astype(np.float32)
        self.ambient = np.float32(0.25 + 0.15 * light[4])
        self.base *= self.light_colour * 255.0
        self._scenes: dict[frozenset[str], _Scene] = {}

    def scene(self, open_ids: frozenset[str]) -> "_Scene":
        """The room with these receptacles open, as a RaycastingScene (geometry id = object index)
        and its triangles' planes (for shading)."""
        if open_ids not in self._scenes:
            o3d = open3d()
            scene = o3d.t.geometry.RaycastingScene()
            shifts = object_shifts(self.room, open_ids)
            offsets, normals, planes = [], [], []
            for i, obj in enumerate(self.room.objects):
                corners = obj.box_corners() + shifts.get(obj.object_id, 0.0)
                skip = open_face(obj, self.room) if drawn_open(obj, open_ids) else None
                corners, triangles = box_mesh(corners, skip, obj.holes)
                mesh = o3d.t.geometry.TriangleMesh()
                mesh.vertex.positions = o3d.core.Tensor(corners.astype(np.float32))
                mesh.triangle.indices = o3d.core.Tensor(triangles)
                if scene.add_triangles(mesh) != i:
                    raise RuntimeError("open3d numbered geometries out of order")
                a, b, c = (corners[triangles[:, k]] for k in range(3))
                n = np.cross(b - a, c - a)
                n /= np.linalg.norm(n, axis=1, keepdims=True)
                offsets.append(sum(len(t) for t in normals))
                normals.append(n)
                planes.append(np.einsum("tc,tc->t", n, a))
            self._scenes[open_ids] = _Scene(scene, np.array(offsets + [0], dtype=np.int32),
                                            np.concatenate(normals), np.concatenate(planes))
        return self._scenes[open_ids]

    def render(self, intrinsics: camera.Intrinsics, cam_to_world: np.ndarray,
               open_ids: frozenset[str] = frozenset(), exact: bool = False) -> Frame:
        """One view. ``exact`` casts a ray through every pixel; by default (adaptive) rays go
        through every other pixel of every other row, and each 2x2 block whose four corner rays
        hit the same face of the same object is filled from that face's plane (the same numbers a
        ray would give); every other pixel gets its own ray. An object that fits between
        the corner rays of a block on another face (a pencil end-on, under 2 pixels) can be missed:
        against exact rendering 99.99% of pixels agree."""
        directions = camera.rays(intrinsics, cam_to_world, dtype=np.float32)[1]
        scene = self.scene(open_ids)
        cam = cam_to_world[:3, 3]
        cast = self._cast_exact if exact else self._cast_adaptive
        depth, index, triangle = cast(scene, cam, directions, intrinsics, cam_to_world)
        return Frame(lambda: self._shade(scene, cam, directions, intrinsics, depth, index, triangle), depth, index)

    @staticmethod
    def _cast(scene: "_Scene", cam, directions: np.ndarray):
        """(depth, object index, triangle) of rays from ``cam`` along (..., 3) ``directions``."""
        rays = np.empty(directions.shape[:-1] + (6,), dtype=np.float32)
        rays[..., :3], rays[..., 3:] = cam, directions
        hit = scene.raycasting.cast_rays(open3d().core.Tensor.from_numpy(rays))
        depth = hit["t_hit"].numpy()
        depth[~np.isfinite(depth)] = 0.0
        # open3d's invalid id, 2**32 - 1, read as int32 is -1: "no object" needs no extra pass
        index = hit["geometry_ids"].numpy().view(np.int32)
        triangle = np.take(scene.offsets, index) + hit["primitive_ids"].numpy().view(np.int32)
        return depth, index, triangle

    def _cast_exact(self, scene, cam, directions, intrinsics, cam_to_world):
        return self._cast(scene, cam, directions)

    def _cast_adaptive(self, scene, cam, directions, intrinsics, cam_to_world):
        h, w = intrinsics.height, intrinsics.width
        d, index, triangle = self._cast(scene, cam, np.ascontiguousarray(directions[::2, ::2]))
        face = triangle // 2                       # box_triangles: a face is two consecutive triangles
        same = ((face[:-1, :-1] == face[1:, :-1]) & (face[:-1, :-1] == face[:-1, 1:])
                & (face[:-1, :-1] == face[1:, 1:]) & (index[:-1, :-1] >= 0))
        bh, bw = 2 * same.shape[0], 2 * same.shape[1]  # pixels past the last block get rays of their own

        def up(a):                                 # a block's value on each of its 2x2 pixels
            return np.repeat(np.repeat(a, 2, axis=0), 2, axis=1)
        filled = np.zeros((h, w), dtype=bool)
        filled[:bh, :bw] = up(same)
        tri = up(triangle[:-1, :-1])
        # The plane n.p = c seen from the camera: depth = (c - n.cam) / (n_cam . (x, y, 1)) for the
        # pixel's camera-frame ray (x, y, 1), where n_cam is n in the camera frame.
        n_cam = (scene.normals @ cam_to_world[:3, :3]).astype(np.float32)
        offset = (scene.planes - scene.normals @ cam).astype(np.float32)
        x = ((np.arange(bw) + 0.5 - intrinsics.cx) / intrinsics.fx).astype(np.float32)
        y = ((np.arange(bh) + 0.5 - intrinsics.cy) / intrinsics.fy).astype(np.float32)
        n = np.take(n_cam, tri, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            plane_depth = np.take(offset, tri) / (n[..., 0] * x + n[..., 1] * y[:, None] + n[..., 2])
        depth = np.zeros((h, w), dtype=np.float32)
        out_index = np.full((h, w), -1, dtype=np.int32)
        out_tri = np.full((h, w), -1, dtype=np.int32)
        depth[:bh, :bw], out_index[:bh, :bw], out_tri[:bh, :bw] = plane_depth, up(index[:-1, :-1]), tri
        rest = ~filled
        depth[rest], out_index[rest], out_tri[rest] = self._cast(scene, cam, directions[rest])
        return depth, out_index, out_tri

    def _shade(self, scene: "_Scene", cam, directions, intrinsics, depth, index, triangle) -> np.ndarray:
        ids = index   # a miss (-1) takes the tables' last row: black, no texture
        # Lambert from the point light. Per triangle, n.(L - p) is constant (n.p is the plane's
        # offset), and its sign toward the camera too, so only the distance to the light is per pixel.
        towards = -np.sign(scene.planes - scene.normals @ cam)          # the face the camera sees
        numerator = np.maximum(towards * (scene.normals @ self.light_pos - scene.planes), 0.0).astype(np.float32)
        to_light = (self.light_pos - cam).astype(np.float32)
        dist2 = depth * (depth * intrinsics.ray_lengths_squared - 2.0 * (directions @ to_light)) + to_light @ to_light
        dist2 = np.maximum(dist2, 1e-6)
        lambert = np.take(numerator, triangle) / np.sqrt(dist2)    # a miss's -1 reads any triangle
        light = self.ambient + lambert * (1.6 / (1.0 + 0.15 * dist2))
        # Texture: grain from a hash of the hit point's cell, stripes that vary per instance.
        points = np.multiply(directions, depth[..., None])   # in place from here on: fewer temporaries
        points += cam.astype(np.float32)
        stripes = np.sin(np.einsum("hwc,hwc->hw", points, np.take(self.stripe_dir, ids, axis=0)))
        points *= np.float32(1.0 / GRAIN_CELL)
        cell = np.floor(points, out=points).astype(np.int32)
        grain = ((cell[..., 0] * 73856093) ^ (cell[..., 1] * 19349663) ^ (cell[..., 2] * 83492791)) & 255
        stripes *= np.take(self.stripe_amp, ids)
        stripes += grain * np.float32(0.08 / 255.0) + np.float32(0.92)
        stripes *= light
        rgb = np.take(self.base, ids, axis=0)
        rgb *= stripes[..., None]
        return np.minimum(rgb, 255.0, out=rgb).astype(np.uint8)


@dataclass
class _Scene:
    raycasting: object           # open3d.t.geometry.RaycastingScene
    offsets: np.ndarray          # (objects + 1,) first triangle of each geometry (index -1 → the last, 0)
    normals: np.ndarray          # (triangles, 3) unit normals
    planes: np.ndarray           # (triangles,) n . p of each triangle's plane
