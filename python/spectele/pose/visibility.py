"""Free-space evidence against a pose: where the cameras looked through the
place a posed model's surface would be.

For each camera the scene's points are binned into a depth map (nearest range
per pixel). A model point that faces a camera is, for that camera, occluded
(the scene has something nearer), explained (the scene has a surface within a
tolerance) or contradicted (the scene is farther, or the pixel is empty: the
camera saw through it, e.g. to the cropped-away table). The contradiction rate
is the share of contradicted points among those not occluded; a right pose has
almost none, a wrong pose or an absent object laid over other surfaces has many.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: Model points seen more obliquely than this (cosine) are not judged: sensors
#: leave holes at grazing angles, which must not read as contradictions.
MIN_FACING_COS = 0.3


class DepthMaps:
    """Per-camera depth maps of a scene cloud, with pixels of ``pixel`` radians."""

    def __init__(self, points: FloatArray, cameras: FloatArray, pixel: float) -> None:
        self.pixel = pixel
        centroid = points.mean(axis=0)
        self._frames: list[tuple[FloatArray, FloatArray, NDArray[np.int64], FloatArray]] = []
        for camera in cameras:
            forward = centroid - camera
            forward /= np.linalg.norm(forward)
            helper = np.array([1.0, 0.0, 0.0]) if abs(forward[0]) < 0.9 else np.array([0, 1.0, 0])
            x = np.cross(helper, forward)
            x /= np.linalg.norm(x)
            axes = np.stack([x, np.cross(forward, x), forward], axis=1)
            (iu, iv), ranges, ahead = self._project(points, camera, axes)
            lo = np.array([iu[ahead].min(), iv[ahead].min()]) - 1
            shape = np.array([iu[ahead].max(), iv[ahead].max()]) - lo + 2
            depth = np.full(int(shape[0] * shape[1]), np.inf)
            flat = (iu[ahead] - lo[0]) * shape[1] + (iv[ahead] - lo[1])
            np.minimum.at(depth, flat, ranges[ahead])
            self._frames.append((camera, axes, np.concatenate([lo, shape]), depth))

    def _project(
        self, points: FloatArray, camera: FloatArray, axes: FloatArray
    ) -> tuple[tuple[NDArray[np.int64], NDArray[np.int64]], FloatArray, NDArray[np.bool_]]:
        local = (points - camera) @ axes
        z = local[:, 2]
        ahead = z > 1e-6
        safe = np.where(ahead, z, 1.0)
        iu = np.floor(local[:, 0] / safe / self.pixel).astype(np.int64)
        iv = np.floor(local[:, 1] / safe / self.pixel).astype(np.int64)
        return (iu, iv), np.linalg.norm(points - camera, axis=1), ahead

    def contradiction(self, points: FloatArray, normals: FloatArray, tolerance: float) -> float:
        """Share of the judged model points (world frame) that some camera saw through."""
        judged = np.zeros(len(points), dtype=bool)
        contradicted = np.zeros(len(points), dtype=bool)
        for camera, axes, bounds, depth in self._frames:
            to_camera = camera - points
            distance = np.linalg.norm(to_camera, axis=1)
            facing = np.einsum("ij,ij->i", normals, to_camera) > MIN_FACING_COS * distance
            (iu, iv), ranges, ahead = self._project(points, camera, axes)
            lo_u, lo_v, n_u, n_v = bounds
            u, v = iu - lo_u, iv - lo_v
            inside = ahead & (u >= 0) & (u < n_u) & (v >= 0) & (v < n_v)
            seen = np.full(len(points), np.inf)
            seen[inside] = depth[u[inside] * n_v + v[inside]]
            counted = facing & ~(seen < ranges - tolerance)
            judged |= counted
            contradicted |= counted & (seen > ranges + tolerance)
        total = int(judged.sum())
        return float(contradicted.sum() / total) if total else 0.0
