"""The depth camera stand-in on simple MuJoCo scenes with known geometry."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from spectele.acquisition.depth_camera import DepthCameraModel, capture
from spectele.errors import OutOfRangeError


def scene(*geoms: tuple[int, list[float], list[float]]) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = mujoco.MjSpec()
    for kind, size, pos in geoms:
        spec.worldbody.add_geom(type=kind, size=size, pos=pos)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def looking_down(height: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # optical z down, x along world x
    T[:3, 3] = [0, 0, height]
    return T


BOX = mujoco.mjtGeom.mjGEOM_BOX


def test_plane_at_known_depth_with_noise_growing_with_distance() -> None:
    model, data = scene((BOX, [2, 2, 0.01], [0, 0, -0.01]))
    camera = DepthCameraModel(width=64, height=48)
    spreads = []
    for height in (0.4, 1.2):
        frame = capture(model, data, looking_down(height), camera, np.random.default_rng(0))
        z = frame.points_world[:, 2]
        assert len(z) == 64 * 48  # a frontal plane in range has no holes
        assert abs(z.mean()) < 1e-3
        spreads.append(z.std())
        np.testing.assert_allclose(z.std(), camera.depth_sigma(np.array(height)), rtol=0.15)
    assert spreads[1] > 4 * spreads[0]


def test_out_of_range_surfaces_are_not_seen() -> None:
    model, data = scene((BOX, [2, 2, 0.01], [0, 0, -0.01]))
    camera = DepthCameraModel(width=32, height=24)
    for height in (0.1, 2.0):
        assert (
            len(
                capture(
                    model, data, looking_down(height), camera, np.random.default_rng(0)
                ).points_world
            )
            == 0
        )


def test_grazing_surfaces_leave_holes() -> None:
    # A floor seen almost edge-on: rays that meet it beyond the incidence limit
    # measure nothing, though the floor is within range there.
    model, data = scene((BOX, [20, 20, 0.01], [0, 0, -0.01]))
    pitch = np.radians(10.0)  # optical axis 10 degrees below the horizon
    z_axis = np.array([np.cos(pitch), 0.0, -np.sin(pitch)])
    x_axis = np.array([0.0, -1.0, 0.0])
    T = np.eye(4)
    T[:3, :3] = np.stack([x_axis, np.cross(z_axis, x_axis), z_axis], axis=1)
    T[:3, 3] = [0, 0, 0.3]
    camera = DepthCameraModel(width=64, height=48, max_range=50.0, max_incidence_deg=78)
    frame = capture(model, data, T, camera, np.random.default_rng(0))
    rays = camera.rays_camera() @ T[:3, :3].T
    down = -rays[:, 2]
    hits_floor = down > 0
    depth = np.where(hits_floor, 0.3 / np.maximum(down, 1e-12), np.inf) * camera.rays_camera()[:, 2]
    in_range = hits_floor & (depth >= camera.min_range) & (depth <= camera.max_range)
    incidence = np.degrees(np.arccos(np.clip(down, -1, 1)))
    assert len(frame.points_world) > 0
    assert (in_range & (incidence > 80)).sum() > 100  # grazing pixels that could be measured
    assert len(frame.points_world) <= (in_range & (incidence <= 78.5)).sum()
    seen = frame.points_world - T[:3, 3]
    seen_incidence = np.degrees(np.arccos(-seen[:, 2] / np.linalg.norm(seen, axis=1)))
    assert np.all(seen_incidence <= 78.5)


def test_regions_one_stereo_view_cannot_see_are_holes() -> None:
    # A block on a floor under the camera; the second view sits 0.1 m along +x
    # and cannot see the floor just beyond the block's -x face.
    floor = (BOX, [2, 2, 0.01], [0, 0, -0.01])
    block = (BOX, [0.05, 0.3, 0.1], [0, 0, 0.1])
    model, data = scene(floor, block)

    def floor_points(baseline: float) -> np.ndarray:
        camera = DepthCameraModel(width=200, height=160, baseline=baseline)
        points = capture(model, data, looking_down(0.8), camera, np.random.default_rng(0))
        p = points.points_world
        return p[(p[:, 2] < 0.01) & (np.abs(p[:, 1]) < 0.2)]

    def count(points: np.ndarray, lo: float, hi: float) -> int:
        return int(((points[:, 0] > lo) & (points[:, 0] < hi)).sum())

    stereo, mono = floor_points(0.1), floor_points(1e-6)
    # The main view alone sees floor on both sides beyond x = +-0.0667 m.
    assert count(mono, -0.095, -0.07) > 0 and count(mono, 0.07, 0.095) > 0
    assert count(stereo, -0.095, -0.07) == 0
    assert count(stereo, 0.07, 0.095) == count(mono, 0.07, 0.095)


def test_bad_camera_parameters() -> None:
    with pytest.raises(OutOfRangeError):
        DepthCameraModel(width=0)
    with pytest.raises(OutOfRangeError):
        DepthCameraModel(min_range=1.0, max_range=0.5)
