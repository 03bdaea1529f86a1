"""The spectral demo: recover a known pose of an object from point clouds.

A mustard-bottle-like object is sampled twice, independently: once in its own
frame (the model) and once moved by a random pose with sensor-like noise (the
scene). The pose is then found from the clouds alone, by the two steps of the
paper's pose estimation:

1. rotation candidates: SO(3) correlation of the EGIs of scene and model,
   local maxima best first (eq. correlation_so3_simplified, rotation_candidates);
2. for each candidate, the translation by phase correlation of the voxel grids
   of the scene and the rotated model, ranked by the peak height delta_max
   (eqs. cross_power_spectrum, optimal_transform).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import spectral
from .point_cloud import PointCloud
from .shapes import mustard_bottle

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DemoResult:
    """Outcome of one demo run."""

    T_scene_model_true: FloatArray
    T_scene_model_estimated: FloatArray
    rotation_error_deg: float
    translation_error_mm: float
    candidates: int
    delta_max: float
    seconds: dict[str, float]


def random_pose(rng: np.random.Generator, max_offset: float = 0.15) -> FloatArray:
    """A uniformly random rotation and a translation within ``max_offset`` metres."""
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    T = np.eye(4)
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    T[:3, 3] = rng.uniform(-max_offset, max_offset, 3)
    return T


def estimate_pose(
    scene: PointCloud,
    model: PointCloud,
    bandwidth: int = 32,
    voxel_size: float = 0.004,
    candidates: int = 32,
) -> tuple[FloatArray, int, float, dict[str, float]]:
    """The paper's two-step search: returns ``T_scene_model``, the number of
    rotation candidates tried, the winning ``delta_max`` and stage timings."""
    seconds: dict[str, float] = {}
    start = time.perf_counter()
    f_lm = spectral.sh_coefficients(spectral.egi(scene.normals, bandwidth))
    g_lm = spectral.sh_coefficients(spectral.egi(model.normals, bandwidth))
    correlation = spectral.so3_correlation(f_lm, g_lm)
    peaks = spectral.rotation_peaks(correlation, max_peaks=candidates, min_separation=0.1)
    seconds["rotation candidates"] = time.perf_counter() - start

    start = time.perf_counter()
    # One grid for everything: each rotated model is centred on the scene's
    # centroid, so the grid must hold the scene and a model-sized ball there.
    centre = scene.points.mean(axis=0)
    radius = np.linalg.norm(model.points - model.points.mean(axis=0), axis=1).max()
    reach = np.maximum(np.abs(scene.points - centre).max(axis=0), radius)
    corners = np.array([centre - reach, centre + reach])
    origin, shape = spectral.voxel_grid_covering(corners, voxel_size, padding_voxels=4)
    scene_grid = spectral.voxelize(scene.points, voxel_size, origin=origin, shape=shape)
    correlator = spectral.PhaseCorrelator(scene_grid)
    best: tuple[float, FloatArray] = (-np.inf, np.eye(4))
    for rotation in peaks.rotations:
        # The rotated model is placed at the scene's centre, so that any shift is small.
        rotated = model.points @ rotation.T
        offset = centre - rotated.mean(axis=0)
        model_grid = spectral.voxelize(rotated + offset, voxel_size, origin=origin, shape=shape)
        peak = correlator.correlate(model_grid)
        if peak.delta_max > best[0]:
            T = np.eye(4)
            T[:3, :3] = rotation
            T[:3, 3] = offset + peak.translation
            best = (peak.delta_max, T)
    seconds["translation search"] = time.perf_counter() - start
    return best[1], len(peaks), float(best[0]), seconds


def run(
    seed: int = 0,
    points: int = 20000,
    noise: float = 0.0005,
    bandwidth: int = 64,
    voxel_size: float = 0.003,
) -> DemoResult:
    """Sample the object, move it by a random pose, recover the pose."""
    rng = np.random.default_rng(seed)
    shape = mustard_bottle()
    model = shape.sample(points, seed=seed)
    T_true = random_pose(rng)
    observed = shape.sample(points, seed=seed + 1).transformed(T_true)
    scene = PointCloud(
        observed.points + rng.normal(scale=noise, size=observed.points.shape), observed.normals
    )
    T_est, n_candidates, delta_max, seconds = estimate_pose(scene, model, bandwidth, voxel_size)
    R_err = T_est[:3, :3].T @ T_true[:3, :3]
    rotation_error = float(np.degrees(np.arccos(np.clip((np.trace(R_err) - 1) / 2, -1, 1))))
    translation_error = float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3]) * 1000)
    return DemoResult(
        T_true, T_est, rotation_error, translation_error, n_candidates, delta_max, seconds
    )


def report(result: DemoResult) -> str:
    """A short human-readable account of a demo run."""
    np.set_printoptions(precision=4, suppress=True)
    lines = [
        "spectele spectral demo: pose of a mustard-bottle-like object from its point cloud",
        f"true T_scene_model:\n{result.T_scene_model_true}",
        f"estimated T_scene_model:\n{result.T_scene_model_estimated}",
        f"rotation candidates tried: {result.candidates}, best delta_max {result.delta_max:.3f}",
        f"rotation error:    {result.rotation_error_deg:.2f} deg",
        f"translation error: {result.translation_error_mm:.2f} mm",
    ]
    lines += [f"time, {stage}: {1000 * s:.1f} ms" for stage, s in result.seconds.items()]
    return "\n".join(lines)
