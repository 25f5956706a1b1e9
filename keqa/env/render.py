"""Rendering a room by raycasting (open3d's RaycastingScene): RGB, depth, instances, categories.

Every object is one geometry of the scene, so a ray's geometry id is the object it hit. The
scene is built once per room and state of its openable receptacles, and cached. Rays go first
through every 4th pixel of every 4th row; a block between four rays that hit one face of one
object is filled from that face's plane, unless the on-screen corner of a face lies in it or a
face thin on screen crosses it; the other blocks get rays through every other pixel, and their
2x2 blocks the same test, down to rays through single pixels (``render(exact=True)``: a ray
each). Everything here is a flat face, so a fill is what the rays would give, except where
something narrower than a block hides inside one (99.99% of pixels agree with exact rendering).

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
DRAWER_CLEARANCE = 0.01   # metres it stops short of what is in its way
GRAIN_CELL = 0.015    # metres: the texture's grain
CAST_THREADS = 1      # open3d's cast_rays threads: one (a step's casts are small; the process is one core's)
ADAPTIVE_LEVELS = 2   # adaptive casting: rays through every 4th pixel of every 4th row first, then refined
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
    shift = 2.0 * n * DRAWER_PULL   # the face is half the box's depth from its centre
    # It stops short of what stands in its way (a table in front of the counter): a drawer never
    # slides into another object's box. Boxes it starts in (its cabinet, the counter's slab above
    # it) and what it holds do not stop it.
    axis = int(np.argmax(np.abs(shift)))
    lateral = [a for a in range(3) if a != axis]
    box = obj.box
    held = {o.object_id for o in drawer_contents(obj, room)}
    room_for = abs(shift[axis])
    for other in room.objects:
        if other.structural or other.object_id == obj.object_id or other.object_id in held:
            continue
        b = other.box
        if ((b[0] < box[1] - 1e-3) & (b[1] > box[0] + 1e-3)).all():       # it starts inside that box
            continue
        if not all(b[0, a] < box[1, a] - 1e-3 and b[1, a] > box[0, a] + 1e-3 for a in lateral):
            continue
        gap = b[0, axis] - box[1, axis] if shift[axis] > 0 else box[0, axis] - b[1, axis]
        if gap >= -1e-3:
            room_for = min(room_for, max(0.0, gap - DRAWER_CLEARANCE))
    return shift * (room_for / abs(shift[axis]))


def drawer_contents(obj: RoomObject, room: Room) -> list[RoomObject]:
    """What a drawer holds and takes along when it opens: the objects the scene graph puts in it
    (recursively) whose centre lies inside its box. The scene graph's parents come from resting
    contact, so a cabinet standing on a drawer's top is its 'child' too; that one stays put."""
    low, high = obj.box
    return [o for o in room.children(obj.object_id)
            if ((o.box.mean(axis=0) > low) & (o.box.mean(axis=0) < high)).all()]


def object_shifts(room: Room, open_ids: frozenset[str]) -> dict[str, np.ndarray]:
    """Where open drawers and what they hold have moved to."""
    shifts = {}
    for object_id in open_ids:
        obj = room.object(object_id)
        if obj.category == "Drawer":
            d = drawer_shift(obj, room)
            for o in [obj, *drawer_contents(obj, room)]:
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
        # The shading's per-object tables as contiguous rows (a gather each per pixel): stripe
        # direction (3), stripe amplitude, base colour (3); the last column is a miss's (index -1).
        self._object_planes = np.ascontiguousarray(np.concatenate(
            [self.stripe_dir, self.stripe_amp[:, None], self.base], axis=1).T, dtype=np.float32)
        self._scenes: dict[frozenset[str], _Scene] = {}
        self._grids: dict[camera.Intrinsics, _Grid] = {}

    def scene(self, open_ids: frozenset[str]) -> "_Scene":
        """The room with these receptacles open, as a RaycastingScene (geometry id = object index)
        and its triangles' planes (for shading)."""
        if open_ids not in self._scenes:
            o3d = open3d()
            scene = o3d.t.geometry.RaycastingScene()
            shifts = object_shifts(self.room, open_ids)
            offsets, normals, planes, quads = [], [], [], []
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
                length = np.linalg.norm(n, axis=1, keepdims=True)
                # a flat box's side faces have no area (no ray hits them): a zero normal, not NaN
                n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
                offsets.append(sum(len(t) for t in normals))
                normals.append(n)
                planes.append(np.einsum("tc,tc->t", n, a))
                quads.append(np.stack([a[0::2], b[0::2], c[0::2], c[1::2]], axis=1))   # (a, b, c), (a, c, d)
            self._scenes[open_ids] = _Scene(scene, np.array(offsets + [0], dtype=np.int32),
                                            np.concatenate(normals), np.concatenate(planes),
                                            np.concatenate(quads))
        return self._scenes[open_ids]

    def render(self, intrinsics: camera.Intrinsics, cam_to_world: np.ndarray,
               open_ids: frozenset[str] = frozenset(), exact: bool = False) -> Frame:
        """One view. ``exact`` casts a ray through every pixel; by default (adaptive) rays go
        through every 4th pixel of every 4th row (ADAPTIVE_LEVELS), each 4x4 block whose four
        corner rays hit the same face of the same object is filled from that face's plane (the
        same numbers a ray would give) unless _guard says something could hide in it, the other
        blocks get rays through every other pixel, and so on down to single pixels. An object
        that fits between the corner rays of a 2x2 block on another face (a pencil end-on, under
        2 pixels) can be missed: against exact rendering 99.99% of pixels agree. RGB is shaded
        when the frame's ``rgb`` is first read."""
        grid = self._grids.get(intrinsics)
        if grid is None:
            grid = self._grids[intrinsics] = _Grid(intrinsics)
        scene = self.scene(open_ids)
        cam = np.asarray(cam_to_world[:3, 3], dtype=np.float64)
        rot = np.asarray(cam_to_world[:3, :3], dtype=np.float64)
        cast = self._cast_exact if exact else self._cast_adaptive
        depth, index, face = cast(scene, cam, rot, grid)
        return Frame(lambda: self._shade(scene, cam, rot, grid, depth, index, face), depth, index)

    @staticmethod
    def _cast(scene: "_Scene", cam, directions: np.ndarray):
        """(depth, object index, face) of rays from ``cam`` along (n, 3) float32 ``directions``;
        a miss has depth 0, index -1 and face -1."""
        rays = np.empty((len(directions), 6), dtype=np.float32)
        rays[:, :3], rays[:, 3:] = cam, directions
        hit = scene.raycasting.cast_rays(open3d().core.Tensor.from_numpy(rays), nthreads=CAST_THREADS)
        depth = hit["t_hit"].numpy()
        depth[depth == np.inf] = 0.0
        # open3d's invalid id, 2**32 - 1, read as int32 is -1: "no object" needs no extra pass
        index = hit["geometry_ids"].numpy().view(np.int32)
        # box_triangles: a face is two consecutive triangles (every geometry has an even count),
        # so the scene's triangle // 2 numbers its faces; a miss: offsets[-1] = 0, primitive -1 → -1
        face = np.take(scene.offsets, index)
        face += hit["primitive_ids"].numpy().view(np.int32)
        face >>= 1
        return depth, index, face

    def _cast_exact(self, scene, cam, rot, grid):
        depth, index, face = self._cast(scene, cam, grid.rays @ rot.T.astype(np.float32))
        shape = (grid.h, grid.w)
        return depth.reshape(shape), index.reshape(shape), face.reshape(shape)

    def _cast_adaptive(self, scene, cam, rot, grid):
        rot_t = rot.T.astype(np.float32)
        coarsest = grid.levels[-1]
        d, index, face = (a.reshape(coarsest.sh, coarsest.sw) for a in self._cast(scene, cam, coarsest.sub_rays @ rot_t))
        for level in reversed(grid.levels):
            guard = None if level.stride == 1 else _guard(scene, cam, rot, grid.intrinsics, level)
            d, index, face = self._refine(scene, cam, rot_t, level, d, index, face, guard)
        return d, index, face

    def _refine(self, scene, cam, rot_t, level: "_Level", d, index, face, guard=None):
        """From depth, index and face on every other point of every other row of ``level``'s
        grid (its sub-grid), the same on all of its points: a block between four sub-grid points
        that hit one face of one object is filled from that face (unless ``guard`` says it may
        hide something); other points get rays."""
        h, w, bh, bw = level.h, level.w, level.bh, level.bw
        top = face[:-1, :-1]
        same = (top == face[1:, :-1]) & (top == face[:-1, 1:]) & (top == face[1:, 1:]) & (top >= 0)
        if guard is not None:
            same &= ~guard
        out_depth = np.empty((h, w), dtype=np.float32)
        out_index = np.empty((h, w), dtype=np.int32)
        out_face = np.empty((h, w), dtype=np.int32)
        # Every point of block (i, j), points (2i..2i+1, 2j..2j+1), takes its corner ray's object
        # and face. Its depth: on a plane, 1 / depth is an affine function of the point's
        # camera-frame ray (x, y, 1) (the plane n.p = c: 1 / depth = n_cam . (x, y, 1) / (c - n.cam)),
        # so a point halfway between points on the face has the mean of their inverse depths.
        # Blocks not on one face are overwritten below by rays of their own.
        for a, out in ((index, out_index), (face, out_face)):
            corner = a[:-1, :-1]
            for r in (0, 1):
                for c in (0, 1):
                    out[r:bh:2, c:bw:2] = corner
            out[::2, ::2] = a
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = np.reciprocal(d)
            across = inv[:, :-1] + inv[:, 1:]            # pairs in a row
            down = inv[:-1] + inv[1:]                    # pairs in a column
            out_depth[0:bh:2, 1:bw:2] = np.float32(2.0) / across[:-1]
            out_depth[1:bh:2, 0:bw:2] = np.float32(2.0) / down[:, :-1]
            out_depth[1:bh:2, 1:bw:2] = np.float32(4.0) / (across[:-1] + across[1:])
        out_depth[::2, ::2] = d
        # Rays of their own: the three points of a block off one face that are not its corner,
        # and the points past the last block (the right and bottom edges) not on the sub-grid.
        bi, bj = np.nonzero(~same)
        corner = (2 * w) * bi + 2 * bj
        rest = np.concatenate([corner + 1, corner + w, corner + (w + 1), level.border])
        rd, ri, rf = self._cast(scene, cam, np.take(level.rays, rest, axis=0) @ rot_t)
        np.put(out_depth, rest, rd)
        np.put(out_index, rest, ri)
        np.put(out_face, rest, rf)
        return out_depth, out_index, out_face

    def _shade(self, scene: "_Scene", cam, rot, grid: "_Grid", depth, index, face) -> np.ndarray:
        """RGB of a view: numpy over whole frames in float32, no per-pixel Python. What depends on
        the face or the object only is worked out per face or object first, and each pixel reads
        it with one gather of a contiguous table; what depends on the pixel's camera-frame ray
        (x, y, 1) is an outer sum of a row and a column (its world direction is rot @ (x, y, 1))."""
        f32 = np.float32
        x, y = grid.x, grid.y[:, None]                   # (W,), (H, 1)
        r32, cam32 = rot.astype(f32), cam.astype(f32)
        # Gathers: intp indices and mode="wrap" are numpy's fast path; -1, a miss, reads the last
        # column of the object tables (black, no texture).
        ids = index.astype(np.intp)
        tables = self._object_planes
        tmp = np.empty_like(depth)
        # Lambert from the point light. Per face, n.(L - p) is constant (n.p is the plane's
        # offset), and its sign toward the camera too, so only the distance to the light is per pixel.
        towards = -np.sign(scene.face_planes - scene.face_normals @ cam)      # the side the camera sees
        numerator = np.maximum(towards * (scene.face_normals @ self.light_pos - scene.face_planes), 0.0).astype(f32)
        light = np.take(numerator, face.astype(np.intp), mode="wrap")   # a miss's -1: any face, its colour is 0
        to_light = (self.light_pos - cam).astype(f32)
        la, lb, lc = to_light @ r32                      # direction . to_light = x la + y lb + lc
        dist2 = x * la + (y * lb + lc)                   # |p - L|^2 for p = cam + depth * direction
        dist2 *= f32(-2.0)
        dist2 += np.multiply(depth, grid.ray_lengths_squared, out=tmp)
        dist2 *= depth
        dist2 += to_light @ to_light
        np.maximum(dist2, f32(1e-6), out=dist2)
        light /= np.sqrt(dist2, out=tmp)
        dist2 *= f32(0.15)
        dist2 += f32(1.0)
        light *= np.divide(f32(1.6), dist2, out=dist2)
        light += self.ambient
        # Texture: stripes that vary per instance, sin(p . s) at the hit point p, and grain from
        # a hash of p's 1.5 cm cell; p's components one at a time.
        stripes = np.empty_like(depth)
        grain = None
        for k, prime in enumerate((73856093, 19349663, 83492791)):
            p = x * r32[k, 0] + y * r32[k, 1]            # component k of the world direction
            p += r32[k, 2]
            p *= depth
            p += cam32[k]
            if k == 0:
                np.take(tables[0], ids, out=stripes, mode="wrap")
                stripes *= p
            else:
                stripes += np.multiply(np.take(tables[k], ids, out=tmp, mode="wrap"), p, out=tmp)
            p *= f32(1.0 / GRAIN_CELL)
            cell = np.floor(p, out=p).astype(np.int32)
            cell *= np.int32(prime)
            grain = cell if grain is None else np.bitwise_xor(grain, cell, out=grain)
        np.sin(stripes, out=stripes)
        stripes *= np.take(tables[3], ids, out=tmp, mode="wrap")
        grain &= 255
        stripes += np.multiply(grain.astype(f32), f32(0.08 / 255.0), out=tmp)
        stripes += f32(0.92)
        stripes *= light
        rgb = np.empty(depth.shape + (3,), dtype=np.uint8)
        for k in range(3):
            channel = np.take(tables[4 + k], ids, out=tmp, mode="wrap")
            channel *= stripes
            rgb[..., k] = np.minimum(channel, f32(255.0), out=channel)
        return rgb


def _guard(scene: "_Scene", cam, rot, intrinsics: camera.Intrinsics, level: "_Level") -> np.ndarray:
    """(blocks down, blocks across) bool: the blocks of ``level``'s sub-grid not to fill from
    their corners, because something could lie between the corner rays there: a block holding
    the on-screen corner of a face (and the blocks round it), every block under the bounding box
    of a face that is thin on screen (under a block across: a shelf's wall seen edge-on, a pen,
    the rim round a hole), and under the box round a face's sharp corner as far as it is thin.

    A block whose four corner rays hit one face F shows F throughout unless something nearer
    covers part of it and none of its corners; such a face either has a corner inside the block
    or crosses it as a strip narrower than the block. Faces reaching behind the camera are left
    out (an approximation, as is 2 area / diameter for a face's width)."""
    s = 2 * level.stride                                 # pixels between sub-grid points
    nbh, nbw = level.sh - 1, level.sw - 1
    if nbh < 1 or nbw < 1:
        return np.zeros((max(nbh, 0), max(nbw, 0)), dtype=bool)
    q = (scene.quads - cam) @ rot                        # (faces, 4, 3) in the camera frame
    z = q[..., 2]
    front = z > 1e-6
    with np.errstate(divide="ignore", invalid="ignore"):
        # screen position in blocks: sub-grid point (i, j) is pixel (i s, j s), centre + 0.5
        u = (q[..., 0] * (intrinsics.fx / s)) / z + (intrinsics.cx - 0.5) / s
        v = (q[..., 1] * (intrinsics.fy / s)) / z + (intrinsics.cy - 0.5) / s
    marks = np.zeros((nbh + 1) * (nbw + 1), dtype=np.int64)
    inside = front & (u >= 0) & (u < nbw) & (v >= 0) & (v < nbh)
    corner = v[inside].astype(np.int64) * nbw + u[inside].astype(np.int64)
    # thin faces: all corners in front; width estimated as 2 area / diameter (at most twice the
    # width), so under 2 blocks takes in every face under a block across
    whole = front.all(axis=1)
    fu, fv = u[whole], v[whole]
    du, dv = fu[:, 2] - fu[:, 0], fv[:, 2] - fv[:, 0]    # diagonals
    eu, ev = fu[:, 3] - fu[:, 1], fv[:, 3] - fv[:, 1]
    area = 0.5 * np.abs(du * ev - dv * eu)
    d2 = np.maximum(du * du + dv * dv, eu * eu + ev * ev)
    for a, b in ((0, 1), (1, 2), (2, 3), (3, 0)):
        d2 = np.maximum(d2, (fu[:, a] - fu[:, b]) ** 2 + (fv[:, a] - fv[:, b]) ** 2)
    thin = area * area < d2                              # 2 area / diameter < 2
    lo_u, hi_u = fu[thin].min(axis=1), fu[thin].max(axis=1)
    lo_v, hi_v = fv[thin].min(axis=1), fv[thin].max(axis=1)
    # sharp corners: a face is narrower than a block for 0.5 / tan(angle / 2) blocks from a
    # corner of that angle (a wall seen at a grazing angle); the box round that tip
    pu, pv = fu[~thin], fv[~thin]
    au, av = np.roll(pu, -1, axis=1) - pu, np.roll(pv, -1, axis=1) - pv     # to the next corner
    bu, bv = np.roll(pu, 1, axis=1) - pu, np.roll(pv, 1, axis=1) - pv       # to the previous one
    la, lb = np.hypot(au, av), np.hypot(bu, bv)
    with np.errstate(divide="ignore", invalid="ignore"):
        cos = np.clip((au * bu + av * bv) / (la * lb), -1.0, 1.0)
        reach = 0.5 * np.sqrt((1.0 + cos) / np.maximum(1.0 - cos, 1e-12))  # 0.5 / tan(angle / 2)
        ta, tb = np.minimum(reach / la, 1.0), np.minimum(reach / lb, 1.0)
    tip = (reach > 1.0) & (la > 0) & (lb > 0)
    tips = [pu[tip], pu[tip] + (ta * au)[tip], pu[tip] + (tb * bu)[tip]], \
           [pv[tip], pv[tip] + (ta * av)[tip], pv[tip] + (tb * bv)[tip]]
    lo_u = np.concatenate([lo_u, np.minimum.reduce(tips[0])])
    hi_u = np.concatenate([hi_u, np.maximum.reduce(tips[0])])
    lo_v = np.concatenate([lo_v, np.minimum.reduce(tips[1])])
    hi_v = np.concatenate([hi_v, np.maximum.reduce(tips[1])])
    on = (hi_u >= 0) & (lo_u < nbw) & (hi_v >= 0) & (lo_v < nbh)
    i0 = np.clip(lo_v[on], 0, nbh - 1).astype(np.int64)
    i1 = np.clip(hi_v[on], 0, nbh - 1).astype(np.int64) + 1
    j0 = np.clip(lo_u[on], 0, nbw - 1).astype(np.int64)
    j1 = np.clip(hi_u[on], 0, nbw - 1).astype(np.int64) + 1
    # each box as +1 -1 -1 +1 at its corners; two running sums fill it in
    box = np.concatenate([i0 * (nbw + 1) + j0, i1 * (nbw + 1) + j1, i0 * (nbw + 1) + j1, i1 * (nbw + 1) + j0])
    weight = np.repeat([1, 1, -1, -1], len(i0))
    marks += np.bincount(box, weights=weight, minlength=len(marks)).astype(np.int64)
    marks = np.cumsum(np.cumsum(marks.reshape(nbh + 1, nbw + 1), axis=0), axis=1)
    out = marks[:nbh, :nbw] > 0
    corners = np.zeros((nbh, nbw), dtype=bool)
    corners.ravel()[corner] = True
    # and the blocks round each: where boxes meet (a fridge standing 1 mm into the floor), the
    # on-screen corner is where an edge pierces the other box's face, near the box's corner
    corners[1:] |= corners[:-1]
    corners[:-1] |= corners[1:]
    corners[:, 1:] |= corners[:, :-1]
    corners[:, :-1] |= corners[:, 1:]
    return out | corners


class _Level:
    """One grid of adaptive casting: pixel rays (camera frame) through every ``stride``-th pixel
    of every ``stride``-th row; its sub-grid is every other point of every other row of it."""

    def __init__(self, pixel_rays: np.ndarray, stride: int):
        self.stride = stride
        rays = pixel_rays[::stride, ::stride]
        h, w = self.h, self.w = rays.shape[:2]
        self.rays = np.ascontiguousarray(rays).reshape(-1, 3)
        self.sh, self.sw = (h + 1) // 2, (w + 1) // 2
        self.sub_rays = np.ascontiguousarray(rays[::2, ::2]).reshape(-1, 3)
        self.bh, self.bw = 2 * (self.sh - 1), 2 * (self.sw - 1)
        past = np.zeros((h, w), dtype=bool)          # points past the last block, off the sub-grid
        past[self.bh:], past[:, self.bw:] = True, True
        past[::2, ::2] = False
        self.border = np.flatnonzero(past)


class _Grid:
    """Per image size: pixel rays in the camera frame, and the grids of adaptive casting, finest
    (the pixels) first."""

    def __init__(self, intrinsics: camera.Intrinsics, levels: int = None):
        levels = ADAPTIVE_LEVELS if levels is None else levels
        h, w = self.h, self.w = intrinsics.height, intrinsics.width
        self.x = ((np.arange(w) + 0.5 - intrinsics.cx) / intrinsics.fx).astype(np.float32)
        self.y = ((np.arange(h) + 0.5 - intrinsics.cy) / intrinsics.fy).astype(np.float32)
        pixel_rays = intrinsics.pixel_rays_as(np.float32)
        self.rays = pixel_rays.reshape(-1, 3)
        self.ray_lengths_squared = intrinsics.ray_lengths_squared
        self.intrinsics = intrinsics
        self.levels = [_Level(pixel_rays, 2 ** k) for k in range(levels)]


@dataclass
class _Scene:
    raycasting: object           # open3d.t.geometry.RaycastingScene
    offsets: np.ndarray          # (objects + 1,) first triangle of each geometry (index -1 → the last, 0)
    normals: np.ndarray          # (triangles, 3) unit normals
    planes: np.ndarray           # (triangles,) n . p of each triangle's plane
    quads: np.ndarray            # (faces, 4, 3) each face's corners in order round it (for _guard)

    def __post_init__(self):
        # A face is two consecutive triangles (box_triangles) of one plane: face k = triangles 2k, 2k + 1.
        self.face_normals = self.normals[0::2]
        self.face_planes = self.planes[0::2]
