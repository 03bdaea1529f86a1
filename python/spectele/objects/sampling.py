"""Reference point clouds and sizes of object models."""

from __future__ import annotations

import manifold3d as mf
import numpy as np

from ..errors import OutOfRangeError
from ..point_cloud import PointCloud
from .model import FloatArray, IndexArray, ObjectModel

#: Vertex pairs compared per block when searching for the diameter (bounds memory).
_PAIR_BLOCK = 1 << 22


def reference_cloud(obj: ObjectModel, n_points: int = 20000, seed: int = 0) -> PointCloud:
    """``n_points`` points uniformly on ``obj``'s surface, with outward face normals.

    Area-weighted over the triangles, in the object frame; the same ``seed`` gives
    the same cloud.
    """
    return sample_surface(obj.vertices, obj.faces, n_points, seed, what=f"object {obj.name!r}")


def sample_surface(
    vertices: FloatArray,
    faces: IndexArray,
    n_points: int = 20000,
    seed: int = 0,
    what: str = "mesh",
) -> PointCloud:
    """``n_points`` points uniformly on a closed triangle mesh, with outward face normals."""
    if isinstance(n_points, bool) or not isinstance(n_points, int | np.integer) or n_points < 1:
        raise OutOfRangeError(f"n_points must be a positive integer, got {n_points!r}")
    tri = vertices[faces]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    if not np.any(area > 0):
        raise OutOfRangeError(f"{what} has no surface area to sample")
    # A watertight mesh wound inside-out has negative signed volume: flip its normals.
    signed_volume = float(np.einsum("ij,ij->", tri[:, 0], cross)) / 6.0
    orientation = 1.0 if signed_volume >= 0 else -1.0
    rng = np.random.default_rng(seed)
    face = rng.choice(len(area), size=int(n_points), p=area / area.sum())
    u, v = rng.random(int(n_points)), rng.random(int(n_points))
    flip = u + v > 1.0  # fold the unit square onto the triangle
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    t = tri[face]
    points = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    positive = area[face] > 0
    normals = orientation * cross[face] / np.where(positive, 2.0 * area[face], 1.0)[:, None]
    return PointCloud(points, normals)


def diameter(obj: ObjectModel) -> float:
    """The largest distance between two points of ``obj`` (metres), over its convex hull."""
    hull = mf.Manifold.hull_points(np.ascontiguousarray(obj.vertices, dtype=np.float64))
    pts: FloatArray = (
        obj.vertices
        if hull.is_empty()
        else np.asarray(hull.to_mesh64().vert_properties, dtype=np.float64)[:, :3]
    )
    block = max(1, _PAIR_BLOCK // max(1, len(pts)))
    best = 0.0
    for start in range(0, len(pts), block):
        d = pts[start : start + block, None, :] - pts[None, :, :]
        best = max(best, float(np.einsum("ijk,ijk->ij", d, d).max()))
    return float(np.sqrt(best))


__all__ = ["diameter", "reference_cloud"]
