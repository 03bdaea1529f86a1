"""Which points of a posed model the cameras could have seen.

For each camera the scene's points are binned into a depth map (nearest range
per pixel). A model point counts as visible to a camera when it is in the
camera's field of view (known when the camera's pose is given, else taken as
unlimited), faces it, is not hidden behind another part of the posed model
itself (a z-buffer of the model's own points, so the inside of a mug or the far
wall of a bowl does not count), and is not hidden behind a nearer scene
surface (another object lying on it). Only visible points are judged by the
score: a right pose has almost all of them explained by scene points, a wrong
pose or an absent object laid over other surfaces leaves many of them where
the cameras saw something else or saw through.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True)
class Frame:
    """One camera's depth map: origin, axes (columns x, y, forward), field of
    view (None: unlimited), pixel bounds (lo_u, lo_v, n_u, n_v) and depths."""

    origin: FloatArray
    axes: FloatArray
    tan_half_fov: tuple[float, float] | None
    bounds: NDArray[np.int64]
    depth: FloatArray


#: Model points seen more obliquely than this (cosine) are not judged: sensors
#: leave holes at grazing angles, which must not read as misses.
MIN_FACING_COS = 0.3


class DepthMaps:
    """Per-camera depth maps of a scene cloud, with pixels of ``pixel`` radians.

    ``cameras`` are positions (V, 3), or poses (V, 4, 4) ``T_world_camera`` of
    optical frames (z forward, x right, y down) whose field of view is
    ``tan_half_fov`` (the tangents of half the horizontal and vertical angles).
    """

    def __init__(
        self,
        points: FloatArray,
        cameras: FloatArray,
        pixel: float,
        tan_half_fov: tuple[float, float] | None = None,
    ) -> None:
        self.pixel = pixel
        centroid = points.mean(axis=0)
        self._frames: list[Frame] = []
        for camera in cameras:
            if camera.shape == (4, 4):
                origin, axes, fov = camera[:3, 3], camera[:3, :3], tan_half_fov
            else:
                origin, axes, fov = camera, self._axes_towards(camera, centroid), None
            (iu, iv), ranges, ahead = self._project(points, origin, axes)
            if fov is None:
                lo = np.array([iu[ahead].min(), iv[ahead].min()]) - 1
                shape = np.array([iu[ahead].max(), iv[ahead].max()]) - lo + 2
            else:
                half = np.ceil(np.asarray(fov) / pixel).astype(np.int64)
                lo, shape = -half, 2 * half
            u, v = iu - lo[0], iv - lo[1]
            ahead &= (u >= 0) & (u < shape[0]) & (v >= 0) & (v < shape[1])
            depth = np.full(int(shape[0] * shape[1]), np.inf)
            np.minimum.at(depth, u[ahead] * shape[1] + v[ahead], ranges[ahead])
            self._frames.append(Frame(origin, axes, fov, np.concatenate([lo, shape]), depth))

    @staticmethod
    def _axes_towards(camera: FloatArray, target: FloatArray) -> FloatArray:
        forward = target - camera
        forward /= np.linalg.norm(forward)
        helper = np.array([1.0, 0.0, 0.0]) if abs(forward[0]) < 0.9 else np.array([0, 1.0, 0])
        x = np.cross(helper, forward)
        x /= np.linalg.norm(x)
        return np.stack([x, np.cross(forward, x), forward], axis=1)

    def _project(
        self, points: FloatArray, camera: FloatArray, axes: FloatArray
    ) -> tuple[tuple[NDArray[np.int64], NDArray[np.int64]], FloatArray, BoolArray]:
        local = (points - camera) @ axes
        z = local[:, 2]
        ahead = z > 1e-6
        safe = np.where(ahead, z, 1.0)
        iu = np.floor(local[:, 0] / safe / self.pixel).astype(np.int64)
        iv = np.floor(local[:, 1] / safe / self.pixel).astype(np.int64)
        return (iu, iv), np.linalg.norm(points - camera, axis=1), ahead

    def _in_view(self, points: FloatArray, frame: Frame) -> BoolArray:
        local = (points - frame.origin) @ frame.axes
        z = local[:, 2]
        if frame.tan_half_fov is None:
            return z > 1e-6
        tx, ty = frame.tan_half_fov
        inside: BoolArray = (
            (z > 1e-6) & (np.abs(local[:, 0]) <= tx * z) & (np.abs(local[:, 1]) <= ty * z)
        )
        return inside

    def visible(self, points: FloatArray, normals: FloatArray, tolerance: float) -> BoolArray:
        """Which of the posed model's points (world frame) some camera could see
        (see the module documentation); ``tolerance`` is the depth slack (m)."""
        visible = np.zeros(len(points), dtype=bool)
        for frame in self._frames:
            to_camera = frame.origin - points
            distance = np.linalg.norm(to_camera, axis=1)
            facing = np.einsum("ij,ij->i", normals, to_camera) > MIN_FACING_COS * distance
            facing &= self._in_view(points, frame)
            (iu, iv), ranges, ahead = self._project(points, frame.origin, frame.axes)
            if not facing.any():
                continue
            # The model's own z-buffer over the pixels its facing points fall in.
            pixels, slot = np.unique(
                np.stack([iu[facing], iv[facing]], axis=1), axis=0, return_inverse=True
            )
            nearest = np.full(len(pixels), np.inf)
            np.minimum.at(nearest, slot.ravel(), ranges[facing])
            unhidden = np.zeros(len(points), dtype=bool)
            unhidden[facing] = ranges[facing] <= nearest[slot.ravel()] + tolerance
            lo_u, lo_v, n_u, n_v = frame.bounds
            u, v = iu - lo_u, iv - lo_v
            inside = ahead & (u >= 0) & (u < n_u) & (v >= 0) & (v < n_v)
            seen = np.full(len(points), np.inf)
            seen[inside] = frame.depth[u[inside] * n_v + v[inside]]
            visible |= unhidden & ~(seen < ranges - tolerance)
        return visible
