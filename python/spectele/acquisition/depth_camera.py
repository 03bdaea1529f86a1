"""A depth camera stand-in with the character of the Ensenso N35, the
structured-light stereo camera of the paper's cell.

Depth comes from ray casting against the MuJoCo scene (``mj_multiRay``), then
the sensor's flaws are applied: a working range, depth noise that grows with
the square of the distance (stereo triangulation), holes where the surface is
seen at grazing angles, and holes where only one of the two stereo views sees
the surface (the second view sits one baseline along the camera's x axis).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..errors import OutOfRangeError

FloatArray = NDArray[np.float64]

#: Slack for the stereo visibility test: a surface hit this much in front of the
#: point from the second view counts as occluding it.
STEREO_OCCLUSION_SLACK = 0.002


@dataclass(frozen=True)
class DepthCameraModel:
    """Intrinsics and error model (defaults: an N35 binned to 320 x 256 pixels).

    The optical frame follows OpenCV: z forward along the optical axis, x right, y down.
    """

    width: int = 320
    height: int = 256
    fov_x_deg: float = 58.0
    min_range: float = 0.27
    max_range: float = 1.4
    baseline: float = 0.10
    noise_at_zero: float = 0.0001
    noise_per_square_metre: float = 0.0008
    max_incidence_deg: float = 78.0

    def __post_init__(self) -> None:
        if self.width < 1 or self.height < 1:
            raise OutOfRangeError(
                f"image size must be at least 1 x 1, got {self.width} x {self.height}"
            )
        if not 1.0 <= self.fov_x_deg <= 170.0:
            raise OutOfRangeError(f"fov_x_deg must be in [1, 170], got {self.fov_x_deg}")
        if not 0.0 < self.min_range < self.max_range:
            raise OutOfRangeError(
                f"need 0 < min_range < max_range, got {self.min_range} and {self.max_range}"
            )

    @property
    def focal_px(self) -> float:
        return float(0.5 * self.width / np.tan(0.5 * np.radians(self.fov_x_deg)))

    @property
    def fov_y_deg(self) -> float:
        """Vertical field of view (degrees), from the image size and fov_x_deg."""
        return float(np.degrees(2 * np.arctan(0.5 * self.height / self.focal_px)))

    def rays_camera(self) -> FloatArray:
        """Unit directions of the pixel centres in the optical frame, ``(H * W, 3)``, row-major."""
        f = self.focal_px
        u = (np.arange(self.width) + 0.5 - 0.5 * self.width) / f
        v = (np.arange(self.height) + 0.5 - 0.5 * self.height) / f
        uu, vv = np.meshgrid(u, v)
        rays = np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1)
        normed: FloatArray = rays / np.linalg.norm(rays, axis=1, keepdims=True)
        return normed

    def depth_sigma(self, depth: FloatArray) -> FloatArray:
        """Standard deviation of the depth error at ``depth`` metres."""
        sigma: FloatArray = self.noise_at_zero + self.noise_per_square_metre * depth**2
        return sigma


def camera_optics(
    field_of_view_deg: tuple[float, float] | None = None, stereo_baseline: float | None = None
) -> tuple[tuple[float, float], float]:
    """The tangents of half the (horizontal, vertical) field of view and the
    stereo baseline (m; 0: one view) of the cameras a scan was taken with, as
    the visibility models take them; each defaults to the cell's depth camera."""
    camera = DepthCameraModel()
    if field_of_view_deg is None:
        field_of_view_deg = camera.fov_x_deg, camera.fov_y_deg
    fov = np.radians(np.asarray(field_of_view_deg, dtype=np.float64))
    if fov.shape != (2,) or not (
        np.isfinite(fov).all() and (0 < fov).all() and (fov < np.pi).all()
    ):
        raise OutOfRangeError(
            "field_of_view_deg must be (horizontal, vertical) angles in (0, 180) degrees, "
            f"got {field_of_view_deg}"
        )
    baseline = camera.baseline if stereo_baseline is None else stereo_baseline
    if not (np.isfinite(baseline) and baseline >= 0):
        raise OutOfRangeError(
            f"stereo_baseline must be a length >= 0 (m; 0: single view), got {stereo_baseline}"
        )
    return (float(np.tan(fov[0] / 2)), float(np.tan(fov[1] / 2))), float(baseline)


def depth_map_pixel(points: FloatArray, camera_positions: FloatArray, spacing: float) -> float:
    """The angle (rad) of a depth-map pixel 1.5 ``spacing`` wide at the scene's
    median range from the nearest camera: fine enough to resolve a scan of
    that point spacing, coarse enough that the gaps between its points do not
    read as holes."""
    ranges = np.linalg.norm(points[:, None, :] - camera_positions[None], axis=2).min(axis=1)
    return 1.5 * spacing / float(np.median(ranges))


@dataclass(frozen=True)
class DepthFrame:
    """What one capture saw: points in the world frame and the geom each came from."""

    points_world: FloatArray
    geom_ids: NDArray[np.int32]
    T_world_camera: FloatArray


def _cast(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    origin: FloatArray,
    directions: FloatArray,
    cutoff: float,
    exclude_body: int,
    geom_groups: NDArray[np.uint8] | None,
) -> tuple[FloatArray, NDArray[np.int32], FloatArray]:
    n = len(directions)
    geom_ids = np.empty(n, dtype=np.int32)
    dist = np.empty(n)
    normals = np.empty(3 * n)
    mujoco.mj_multiRay(
        model,
        data,
        np.ascontiguousarray(origin, dtype=np.float64),
        np.ascontiguousarray(directions.ravel()),
        geom_groups,
        1,
        exclude_body,
        geom_ids,
        dist,
        normals,
        n,
        cutoff,
    )
    return dist, geom_ids, normals.reshape(n, 3)


def capture(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    T_world_camera: FloatArray,
    camera: DepthCameraModel,
    rng: np.random.Generator,
    exclude_body: int = -1,
    visible_groups: tuple[int, ...] | None = None,
) -> DepthFrame:
    """One depth capture from ``T_world_camera`` of the model's current state (after
    ``mj_forward``). ``exclude_body`` is the body the camera is mounted in, whose
    geoms (the housing around the lens) the rays must not hit; ``visible_groups``
    are the geom groups the camera sees (all when None)."""
    groups = None
    if visible_groups is not None:
        groups = np.zeros(6, dtype=np.uint8)
        groups[list(visible_groups)] = 1
    rotation, origin = T_world_camera[:3, :3], T_world_camera[:3, 3]
    rays_cam = camera.rays_camera()
    rays = rays_cam @ rotation.T
    cutoff = camera.max_range / rays_cam[:, 2].min()
    dist, geom_ids, normals = _cast(model, data, origin, rays, cutoff, exclude_body, groups)
    depth = dist * rays_cam[:, 2]
    hit = (geom_ids >= 0) & (depth >= camera.min_range) & (depth <= camera.max_range)
    # Grazing incidence: the projected pattern smears out and no depth is found.
    cos_limit = np.cos(np.radians(camera.max_incidence_deg))
    hit &= np.abs(np.einsum("ij,ij->i", normals, rays)) >= cos_limit
    points = origin + rays[hit] * dist[hit, None]
    ids, surface_normals = geom_ids[hit], normals[hit]

    if len(points) == 0:
        return DepthFrame(points, ids, T_world_camera.copy())
    # Stereo: the second view must see the same surface, unoccluded and not grazing.
    second = origin + camera.baseline * rotation[:, 0]
    to_points = points - second
    reach = np.linalg.norm(to_points, axis=1)
    directions = to_points / reach[:, None]
    dist2, ids2, _ = _cast(
        model, data, second, directions, float(reach.max()) + 1.0, exclude_body, groups
    )
    seen_twice = (ids2 >= 0) & (dist2 >= reach - STEREO_OCCLUSION_SLACK)
    seen_twice &= np.abs(np.einsum("ij,ij->i", surface_normals, directions)) >= cos_limit
    points, ids = points[seen_twice], ids[seen_twice]

    # Depth noise along each ray, growing with the square of the distance.
    offsets = points - origin
    ranges = np.linalg.norm(offsets, axis=1)
    depth_here = offsets @ rotation[:, 2]
    noisy_ranges = ranges * (
        1 + rng.normal(size=len(ranges)) * camera.depth_sigma(depth_here) / depth_here
    )
    points = origin + offsets / ranges[:, None] * noisy_ranges[:, None]
    return DepthFrame(points, ids, T_world_camera.copy())
