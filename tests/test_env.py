"""The simulator (keqa/env): the camera contract, rendering real rooms, the Controller API."""

from __future__ import annotations

import numpy as np
import pytest

from keqa.env import camera
from keqa.env.o3d import open3d


def _box_scene(low, high):
    o3d = open3d()
    mesh = o3d.geometry.TriangleMesh.create_box(*(np.subtract(high, low)))
    mesh.translate(low)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    return scene


def _depth(scene, intr, c2w):
    o3d = open3d()
    origins, directions = camera.rays(intr, c2w)
    r = np.concatenate([origins, directions], axis=-1).astype(np.float32)
    return scene.cast_rays(o3d.core.Tensor(r))["t_hit"].numpy()


@pytest.mark.parametrize("yaw,horizon", [(0, 0), (90, 30), (225, -20), (30, 60)])
def test_back_project_inverts_rendering(yaw, horizon):
    low, high = np.array([-0.4, 0.0, -0.3]), np.array([0.5, 0.8, 0.6])
    scene = _box_scene(low, high)
    intr = camera.Intrinsics(160, 120, 90)
    _, _, forward = camera.camera_axes(yaw, horizon)
    position = (low + high) / 2 - 2.5 * forward  # looking at the box from 2.5 m
    c2w = camera.camera_to_world(position, yaw, horizon)
    depth = _depth(scene, intr, c2w)
    assert np.isfinite(depth).sum() > 100
    points = camera.back_project(depth, intr, c2w)
    # every point on the surface: inside the box, and on one of its faces
    assert ((points >= low - 1e-4) & (points <= high + 1e-4)).all()
    on_face = np.minimum(np.abs(points - low), np.abs(points - high)).min(axis=1)
    assert on_face.max() < 1e-4
    # and projecting them back lands on their own pixel centres, at their depth
    uv, z = camera.project(points, intr, c2w)
    rows, cols = np.nonzero(np.isfinite(depth))
    assert np.allclose(uv, np.stack([cols + 0.5, rows + 0.5], axis=-1), atol=1e-3)
    assert np.allclose(z, depth[rows, cols], atol=1e-4)


def test_camera_conventions():
    # yaw 90 faces +x; positive horizon looks down; image row 0 is the top
    _, _, forward = camera.camera_axes(90, 0)
    assert np.allclose(forward, [1, 0, 0])
    _, _, forward = camera.camera_axes(0, 30)
    assert forward[1] < 0 and forward[2] > 0
    intr = camera.Intrinsics(300, 300, 90)
    assert intr.fx == pytest.approx(150.0) and intr.cx == 150.0
    c2w = camera.camera_to_world([0, 1.5, 0], 0, 0)
    uv, z = camera.project(np.array([[0.0, 2.5, 1.0], [1.0, 1.5, 1.0]]), intr, c2w)
    assert uv[0, 1] == pytest.approx(0.0) and z[0] == pytest.approx(1.0)  # 45° up: the top edge
    assert uv[1, 0] == pytest.approx(300.0)                               # 45° right: the right edge
