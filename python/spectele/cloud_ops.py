"""Operations on point clouds backed by the native kd-tree: PCA normals
oriented towards the cameras, voxel-grid downsampling and nearest-neighbour
distances between clouds.

All coordinates are float64 ``(N, 3)`` arrays in one frame (metres); view
indices are integer ``(N,)`` arrays naming, for each point, the camera
(row of ``viewpoints``) that saw it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from ._validate import real_array, vectors
from .errors import OutOfRangeError, ShapeError

FloatArray = NDArray[np.float64]
IndexArray = NDArray[np.int64]

#: Fewest neighbours that define a plane.
MIN_NEIGHBOURS = 3


def estimate_normals(
    points: ArrayLike, viewpoints: ArrayLike, view_index: ArrayLike, k: int = 16
) -> FloatArray:
    """Unit surface normals of ``points``, one per point.

    Each normal is the direction of least spread (smallest-eigenvalue
    eigenvector of the covariance) of the point's ``k`` nearest neighbours,
    the point itself included, signed so that it faces the camera that saw
    the point: ``dot(n_i, viewpoints[view_index[i]] - points[i]) > 0``.

    Args:
        points: ``(N, 3)`` coordinates, ``N >= k``.
        viewpoints: ``(V, 3)`` camera centres, or one ``(3,)`` centre.
        view_index: ``(N,)`` integers in ``[0, V)``; the camera of each point.
        k: neighbours per normal, ``3 <= k <= N``.

    Returns:
        ``(N, 3)`` float64 unit normals.

    Raises:
        ShapeError, EmptyInputError, NonFiniteError, OutOfRangeError: on bad input.
    """
    p = vectors(points, "points")
    v = _viewpoints(viewpoints)
    idx = _index_array(view_index, "view_index", p.shape[0])
    _check_view_range(idx, v.shape[0])
    neighbours = _int(k, "k")
    if neighbours < MIN_NEIGHBOURS or neighbours > p.shape[0]:
        raise OutOfRangeError(
            f"k must be between {MIN_NEIGHBOURS} and the number of points ({p.shape[0]}), "
            f"got {neighbours}"
        )
    return _core.estimate_normals(p, neighbours, v, idx)


def voxel_downsample(
    points: ArrayLike,
    voxel_size: float,
    normals: ArrayLike | None = None,
    view_index: ArrayLike | None = None,
) -> tuple[FloatArray, FloatArray | None, IndexArray | None]:
    """One point per occupied cube of edge ``voxel_size`` (grid anchored at the origin).

    Each occupied voxel yields the centroid of its points, the average of
    their normals renormalised to unit length (if ``normals`` is given; where
    opposite normals cancel, the normal of the point nearest the centroid) and
    the view index of the point nearest the centroid (if ``view_index`` is
    given). The output is sorted by integer voxel coordinates (x, then y,
    then z), so equal input gives equal output.

    Args:
        points: ``(N, 3)`` coordinates.
        voxel_size: cube edge, metres, finite and positive.
        normals: optional ``(N, 3)`` non-zero normals.
        view_index: optional ``(N,)`` non-negative integers.

    Returns:
        ``(points (M, 3), normals (M, 3) or None, view_index (M,) or None)``.

    Raises:
        ShapeError, EmptyInputError, NonFiniteError, NormalError, OutOfRangeError:
        on bad input.
    """
    p = vectors(points, "points")
    size = _positive(voxel_size, "voxel_size")
    n = None
    if normals is not None:
        n = vectors(normals, "normals")
        if n.shape != p.shape:
            raise ShapeError(f"normals must have the same shape as points {p.shape}, got {n.shape}")
    idx = None
    if view_index is not None:
        idx = _index_array(view_index, "view_index", p.shape[0])
        _check_view_range(idx, None)
    return _core.voxel_downsample(p, size, n, idx)


def nearest_distances(query: ArrayLike, reference: ArrayLike) -> FloatArray:
    """Euclidean distance from each ``query`` point to its nearest ``reference`` point.

    Builds a kd-tree over ``reference`` (O(N log N)) and queries it in
    parallel, e.g. to check that 99% of a cloud lies within 2 mm of a surface
    sampled densely: ``np.quantile(nearest_distances(cloud, surface), 0.99) < 2e-3``.

    Args:
        query: ``(M, 3)`` coordinates.
        reference: ``(N, 3)`` coordinates.

    Returns:
        ``(M,)`` float64 distances.

    Raises:
        ShapeError, EmptyInputError, NonFiniteError: on bad input.
    """
    return _core.nearest_distances(vectors(query, "query"), vectors(reference, "reference"))


def _viewpoints(value: ArrayLike) -> FloatArray:
    array = np.asarray(value)
    if array.ndim == 1:
        return vectors(real_array(array, "viewpoints", 1, "(3,)").reshape(1, -1), "viewpoints")
    return vectors(array, "viewpoints")


def _index_array(value: Any, name: str, length: int) -> IndexArray:
    """``value`` as a C-contiguous int64 array of shape ``(length,)``."""
    array = np.asarray(value)
    if array.ndim != 1 or array.shape[0] != length:
        raise ShapeError(f"{name} must have shape ({length},), got shape {array.shape}")
    if array.size and not np.issubdtype(array.dtype, np.integer):
        raise ShapeError(f"{name} must hold integers, got dtype {array.dtype}")
    return np.ascontiguousarray(array, dtype=np.int64)


def _check_view_range(index: IndexArray, count: int | None) -> None:
    bad = (
        np.flatnonzero(index < 0)
        if count is None
        else np.flatnonzero((index < 0) | (index >= count))
    )
    if bad.size:
        first = int(bad[0])
        accepted = "non-negative" if count is None else f"in [0, {count})"
        raise OutOfRangeError(
            f"view_index must be {accepted}, got {int(index[first])} at point {first}"
        )


def _int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ShapeError(f"{name} must be an integer, got {value!r}")
    return int(value)


def _positive(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ShapeError(f"{name} must be a number, got {value!r}")
    number = float(value)
    if not (math.isfinite(number) and number > 0.0):
        raise OutOfRangeError(f"{name} must be a finite number > 0, got {number}")
    return number


__all__ = ["estimate_normals", "nearest_distances", "voxel_downsample"]
