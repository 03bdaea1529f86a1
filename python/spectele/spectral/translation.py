"""R^3: voxel grids of point sets (eqs. voxel_index and voxel_value) and the
translation between two grids by phase correlation (eq. cross_power_spectrum)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _core
from .._validate import real_array, vectors
from ..errors import OutOfRangeError, ShapeError
from ._common import FloatArray, non_negative_int


@dataclass(frozen=True)
class VoxelGrid:
    """Occupancy of a regular grid: cell ``(i, j, k)`` covers
    ``origin + resolution * [i, i+1) x [j, j+1) x [k, k+1)``."""

    values: FloatArray
    """``(nx, ny, nz)``: 1 where at least one point falls, else 0."""
    origin: FloatArray
    """``(3,)`` corner of cell ``(0, 0, 0)``, metres."""
    resolution: float
    """Cell edge, metres."""
    dropped: int
    """Points that fell outside the grid."""

    @property
    def shape(self) -> tuple[int, int, int]:
        nx, ny, nz = self.values.shape
        return int(nx), int(ny), int(nz)


def voxel_grid_covering(
    points: ArrayLike, resolution: float, padding_voxels: int = 2
) -> tuple[FloatArray, tuple[int, int, int]]:
    """Origin and FFT-friendly shape of the smallest grid that holds ``points``
    with ``padding_voxels`` empty cells on every side."""
    origin, shape = _core.voxel_grid_covering(
        vectors(points, "points"),
        _resolution(resolution),
        non_negative_int(padding_voxels, "padding_voxels"),
    )
    return np.asarray(origin), (int(shape[0]), int(shape[1]), int(shape[2]))


def voxelize(
    points: ArrayLike,
    resolution: float,
    origin: ArrayLike | None = None,
    shape: tuple[int, int, int] | None = None,
    padding_voxels: int = 2,
) -> VoxelGrid:
    """The occupancy grid of ``(N, 3)`` points at ``resolution`` metres.

    Give ``origin`` and ``shape`` to place several clouds on one grid (as phase
    correlation needs); without them the grid covers the points (see
    :func:`voxel_grid_covering`).
    """
    p = vectors(points, "points")
    if (origin is None) != (shape is None):
        raise ShapeError("give both origin and shape, or neither")
    if origin is None or shape is None:
        grid_origin, grid_shape = voxel_grid_covering(p, resolution, padding_voxels)
    else:
        grid_origin = real_array(origin, "origin", 1, "(3,)")
        if grid_origin.shape != (3,):
            raise ShapeError(f"origin must have shape (3,), got shape {grid_origin.shape}")
        if len(shape) != 3:
            raise ShapeError(f"shape must hold three sizes, got {shape!r}")
        nx, ny, nz = (non_negative_int(s, "shape entry") for s in shape)
        grid_shape = (nx, ny, nz)
    ox, oy, oz = (float(x) for x in grid_origin)
    values, dropped = _core.voxelize(p, (ox, oy, oz), _resolution(resolution), grid_shape)
    return VoxelGrid(
        values, np.asarray(grid_origin, dtype=np.float64), float(resolution), int(dropped)
    )


@dataclass(frozen=True)
class TranslationPeak:
    """The best translation of a phase correlation."""

    shift_voxels: FloatArray
    """``(3,)`` shift that moves the second grid onto the first, sub-voxel refined."""
    translation: FloatArray
    """``(3,)`` the shift in metres (``shift_voxels * resolution``)."""
    delta_max: float
    """Height of the correlation peak: 1 for a pure shift, lower for partial overlap."""
    index: NDArray[np.int64]
    """``(3,)`` cyclic index of the peak cell."""


def phase_correlation(
    f: VoxelGrid | ArrayLike, g: VoxelGrid | ArrayLike, resolution: float | None = None
) -> TranslationPeak:
    """Translation ``t`` with ``f(x) ~ g(x - t)`` by phase correlation of two grids.

    ``f`` and ``g`` are :class:`VoxelGrid` s on the same grid, or plain 3-D arrays of
    one shape (then ``resolution`` converts voxels to metres; default 1).
    """
    f_values, f_res = _grid_values(f, "f", resolution)
    g_values, g_res = _grid_values(g, "g", resolution)
    if isinstance(f, VoxelGrid) and isinstance(g, VoxelGrid):
        if not (np.allclose(f.origin, g.origin) and f.resolution == g.resolution):
            raise ShapeError("f and g must lie on the same grid (equal origin and resolution)")
    if f_values.shape != g_values.shape:
        raise ShapeError(
            f"f and g must have the same shape, got {f_values.shape} and {g_values.shape}"
        )
    return _peak(_core.phase_correlation(f_values, g_values, f_res))


class PhaseCorrelator:
    """A scene grid transformed once and correlated against many model grids,
    as the pose search does for each rotation candidate."""

    def __init__(self, scene: VoxelGrid | ArrayLike, resolution: float | None = None) -> None:
        values, res = _grid_values(scene, "scene", resolution)
        self._native = _core.PhaseCorrelator(values, res)
        self.resolution = res

    @property
    def shape(self) -> tuple[int, int, int]:
        nx, ny, nz = self._native.shape
        return int(nx), int(ny), int(nz)

    def correlate(self, model: VoxelGrid | ArrayLike) -> TranslationPeak:
        """The translation that moves ``model`` (same grid as the scene) onto the scene."""
        values, _ = _grid_values(model, "model", self.resolution)
        if values.shape != self.shape:
            raise ShapeError(
                f"model grid must have the scene's shape {self.shape}, got {values.shape}"
            )
        return _peak(self._native.correlate(values))


def _grid_values(
    grid: VoxelGrid | ArrayLike, name: str, resolution: float | None
) -> tuple[FloatArray, float]:
    if isinstance(grid, VoxelGrid):
        return grid.values, grid.resolution
    return real_array(grid, name, 3, "(nx, ny, nz)"), _resolution(
        1.0 if resolution is None else resolution
    )


def _resolution(value: float) -> float:
    r = float(value)
    if not (np.isfinite(r) and r > 0):
        raise OutOfRangeError(f"resolution must be a finite length > 0 (metres), got {value!r}")
    return r


def _peak(
    raw: tuple[tuple[float, float, float], tuple[float, float, float], float, tuple[int, int, int]],
) -> TranslationPeak:
    shift, translation, delta_max, index = raw
    return TranslationPeak(
        np.asarray(shift),
        np.asarray(translation),
        float(delta_max),
        np.asarray(index, dtype=np.int64),
    )
