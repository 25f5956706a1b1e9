"""The camera contract: AI2-THOR's conventions, in numbers.

World: Unity's frame, x right, y up, z forward (left-handed), metres.
Agent: yaw in degrees about +y, 0 = facing +z, 90 = facing +x; horizon in degrees, positive =
looking down (ai2thor's cameraHorizon). The camera sits at the agent's position plus
(0, CAMERA_HEIGHT, 0), as ai2thor's standing agent's does.

Camera frame: OpenCV's, x right, y down, z along the optical axis, so the intrinsic matrix
works as usual: (u, v, 1) ~ K (x, y, z). Because the world is left-handed and this frame is
right-handed, the rotation part of ``camera_to_world`` has determinant -1 (a proper rotation
composed with the y flip); invert it with ``np.linalg.inv``, not by transposing into a
rotation library.

Images: row 0 at the top, column 0 at the left; pixel (row i, column j) covers
[j, j+1) x [i, i+1) in continuous image coordinates, so its centre is (j + 0.5, i + 0.5).
Depth: distance along the optical axis in metres (ai2thor's depth_frame), not along the ray.
Field of view: vertical, as ai2thor's ``fieldOfView``; pixels are square.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

CAMERA_HEIGHT = 0.675  # ai2thor's standing camera above the agent's position, metres
DEFAULT_FOV = 90.0


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera of ``width`` x ``height`` pixels and vertical field of view ``fov_deg``."""

    width: int
    height: int
    fov_deg: float = DEFAULT_FOV

    def __post_init__(self):
        if self.width < 1 or self.height < 1:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        if not 0.0 < self.fov_deg < 180.0:
            raise ValueError(f"field of view must be in (0, 180) degrees, got {self.fov_deg}")

    @property
    def fy(self) -> float:
        return (self.height / 2.0) / np.tan(np.radians(self.fov_deg) / 2.0)

    @property
    def fx(self) -> float:
        return self.fy  # square pixels: the horizontal FOV follows from the aspect ratio

    @property
    def cx(self) -> float:
        return self.width / 2.0

    @property
    def cy(self) -> float:
        return self.height / 2.0

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 intrinsic matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @cached_property
    def pixel_rays(self) -> np.ndarray:
        """(H, W, 3) camera-frame directions through the pixel centres, with z = 1.

        z = 1 makes a ray parameter equal to depth along the optical axis.
        """
        j = (np.arange(self.width) + 0.5 - self.cx) / self.fx
        i = (np.arange(self.height) + 0.5 - self.cy) / self.fy
        x, y = np.meshgrid(j, i)
        return np.stack([x, y, np.ones_like(x)], axis=-1)

    @lru_cache(maxsize=None)
    def pixel_rays_as(self, dtype) -> np.ndarray:
        return self.pixel_rays.astype(dtype)

    @cached_property
    def ray_lengths(self) -> np.ndarray:
        """(H, W) length of each pixel's ray per metre of depth: distance = depth * this."""
        return np.linalg.norm(self.pixel_rays, axis=-1)

    @cached_property
    def ray_lengths_squared(self) -> np.ndarray:
        return (self.ray_lengths ** 2).astype(np.float32)


def camera_position(agent_position, camera_height: float = CAMERA_HEIGHT) -> np.ndarray:
    """The camera's world position for an agent standing at ``agent_position``."""
    p = np.asarray(agent_position, dtype=float)
    return p + np.array([0.0, camera_height, 0.0])


def camera_axes(yaw_deg: float, horizon_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World directions (right, up, forward) of a camera with this yaw and horizon.

    Unity's Euler order: pitch (horizon) about the camera's x, then yaw about world y.
    """
    t, p = np.radians(yaw_deg), np.radians(horizon_deg)
    forward = np.array([np.sin(t) * np.cos(p), -np.sin(p), np.cos(t) * np.cos(p)])
    right = np.array([np.cos(t), 0.0, -np.sin(t)])
    up = np.array([np.sin(t) * np.sin(p), np.cos(p), np.cos(t) * np.sin(p)])
    return right, up, forward


def camera_to_world(position, yaw_deg: float, horizon_deg: float) -> np.ndarray:
    """4x4 map from the (OpenCV) camera frame to the world; ``position`` is the camera's."""
    right, up, forward = camera_axes(yaw_deg, horizon_deg)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = right, -up, forward  # camera y points down the image
    m[:3, 3] = np.asarray(position, dtype=float)
    return m


def rays(intrinsics: Intrinsics, cam_to_world: np.ndarray, dtype=np.float64) -> tuple[np.ndarray, np.ndarray]:
    """(origins, directions), each (H, W, 3) in the world, one ray per pixel centre.

    Directions are not unit length: their component along the optical axis is 1, so the hit
    distance a raycaster returns in units of the direction is the depth.
    """
    pixel_rays = intrinsics.pixel_rays if dtype == np.float64 else intrinsics.pixel_rays_as(dtype)
    directions = pixel_rays @ cam_to_world[:3, :3].T.astype(dtype)
    origins = np.broadcast_to(cam_to_world[:3, 3].astype(dtype), directions.shape)
    return origins, directions


def back_project(depth: np.ndarray, intrinsics: Intrinsics, cam_to_world: np.ndarray,
                 mask: np.ndarray | None = None) -> np.ndarray:
    """(N, 3) world points of the pixels with a finite positive depth (and ``mask`` true).

    The inverse of rendering: each pixel centre's ray, scaled by its depth. Points come in
    row-major pixel order, so ``depth[valid]`` indexes them alike.
    """
    depth = np.asarray(depth)
    if depth.shape != (intrinsics.height, intrinsics.width):
        raise ValueError(f"depth is {depth.shape}, the camera is "
                         f"{intrinsics.height}x{intrinsics.width}")
    valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        valid &= np.asarray(mask, dtype=bool)
    cam = intrinsics.pixel_rays[valid] * depth[valid][:, None]
    return cam @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]


def project(points: np.ndarray, intrinsics: Intrinsics,
            cam_to_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) → (pixel coordinates (N, 2) as (u = column, v = row), depth (N,)).

    Coordinates are continuous (a pixel's centre is at +0.5); a point is in the image when
    0 <= u < width, 0 <= v < height and depth > 0.
    """
    world_to_cam = np.linalg.inv(cam_to_world)
    cam = np.asarray(points, dtype=float) @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
    z = cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = np.stack([intrinsics.fx * cam[:, 0] / z + intrinsics.cx,
                       intrinsics.fy * cam[:, 1] / z + intrinsics.cy], axis=-1)
    return uv, z
