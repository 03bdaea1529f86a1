"""The spectral core: functions on the sphere, their correlation over SO(3),
and the translation search on R^3 (the paper's sections "Point cloud
representations" and "Fourier transforms on R^3 and SO(3)").

Conventions (fixed; other code relies on them):

* Sphere grid of bandwidth ``B`` (a power of two): ``theta_j = pi (2j+1) / 4B``,
  ``phi_k = pi k / B``, ``0 <= j, k < 2B``; grids are arrays ``[j, k]``.
* Harmonics are orthonormal with the Condon-Shortley phase; coefficient
  ``f_l^m`` sits at index ``l (l + 1) + m`` of a length ``B^2`` array.
* SO(3) grid (SOFT): ``alpha_k = gamma_k = 2 pi k / 2B``, ``beta_j = theta_j``;
  correlations are arrays ``[alpha, beta, gamma]`` and
  ``R = Rz(alpha) Ry(beta) Rz(gamma)``.
* ``so3_correlation(f, g)[R] = int f(x) conj(g(R^-1 x)) dx``: if ``f`` is ``g``
  rotated by ``R0`` (``f(x) = g(R0^-1 x)``) the maximum is at ``R0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from ._validate import check_finite, complex_array, real_array, vectors
from .errors import BandwidthError, ShapeError

__all__ = [
    "Begi",
    "RotationPeaks",
    "begi",
    "egi",
    "euler_zyz_to_matrix",
    "matrix_to_euler_zyz",
    "quadrature_weights",
    "rotation_peaks",
    "s2_grid",
    "sh_coefficients",
    "sh_synthesis",
    "so3_correlation",
    "so3_grid",
    "wigner_d",
]

FloatArray = NDArray[np.float64]


def s2_grid(bandwidth: int) -> tuple[FloatArray, FloatArray]:
    """The colatitudes ``theta_j`` and longitudes ``phi_k`` (each ``2B`` values)."""
    _check_bandwidth(bandwidth)
    j = np.arange(2 * bandwidth)
    return np.pi * (2 * j + 1) / (4 * bandwidth), np.pi * j / bandwidth


def so3_grid(bandwidth: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The Euler angles ``alpha_k``, ``beta_j``, ``gamma_k`` of the SO(3) grid."""
    _check_bandwidth(bandwidth)
    k = np.arange(2 * bandwidth)
    alpha = 2 * np.pi * k / (2 * bandwidth)
    return alpha, np.pi * (2 * k + 1) / (4 * bandwidth), alpha.copy()


def quadrature_weights(bandwidth: int) -> FloatArray:
    """Driscoll-Healy weights ``w_j``: ``int f dS = (pi / B) sum_jk w_j f[j, k]``
    exactly for products of two functions band-limited to ``B``."""
    theta, _ = s2_grid(bandwidth)
    odd = 2 * np.arange(bandwidth) + 1
    series = (np.sin(np.outer(theta, odd)) / odd).sum(axis=1)
    weights: FloatArray = (2.0 / bandwidth) * np.sin(theta) * series
    return weights


def sh_coefficients(grid: ArrayLike) -> NDArray[np.complex128]:
    """Harmonic coefficients ``f_l^m`` (length ``B^2``) of a real ``(2B, 2B)`` grid.

    Exact for functions band-limited to degrees ``l < B``.
    """
    array = real_array(grid, "grid", 2, "(2B, 2B)")
    return _core.sh_coefficients(array)


def sh_synthesis(coefficients: ArrayLike) -> FloatArray:
    """The real ``(2B, 2B)`` grid of ``sum f_l^m Y_l^m``; inverse of :func:`sh_coefficients`.

    The coefficients must describe a real function (``f_l^-m = (-1)^m conj(f_l^m)``).
    """
    c = complex_array(coefficients, "coefficients", "(B^2,)")
    return _core.sh_synthesis(c)


def so3_correlation(f_lm: ArrayLike, g_lm: ArrayLike) -> FloatArray:
    """``C(R) = int f(x) conj(g(R^-1 x)) dx`` on the ``(2B)^3`` SO(3) grid ``[alpha, beta, gamma]``.

    ``f_lm`` and ``g_lm`` are coefficients of real functions of the same bandwidth
    (as :func:`sh_coefficients` returns); the correlation is then real.
    """
    f = complex_array(f_lm, "f_lm", "(B^2,)")
    g = complex_array(g_lm, "g_lm", "(B^2,)")
    return _core.so3_correlation(f, g)


def wigner_d(l: int, beta: float) -> FloatArray:  # noqa: E741 (l is the degree)
    """The Wigner small-d matrix ``d^l_{m m'}(beta)``, indexed ``[m + l, m' + l]``.

    Convention: ``D^l_{m m'}(a, b, c) = exp(-i m a) d^l_{m m'}(b) exp(-i m' c)``.
    """
    return _core.wigner_d(_non_negative_int(l, "l"), float(beta))


def euler_zyz_to_matrix(alpha: ArrayLike, beta: ArrayLike, gamma: ArrayLike) -> FloatArray:
    """``Rz(alpha) Ry(beta) Rz(gamma)``; the angles broadcast, the result has shape ``(..., 3, 3)``."""
    angles = [np.asarray(x, dtype=np.float64) for x in (alpha, beta, gamma)]
    for x in angles:
        check_finite(x, "Euler angles")
    a, b, c = np.broadcast_arrays(*angles)
    sa, ca, sb, cb, sg, cg = np.sin(a), np.cos(a), np.sin(b), np.cos(b), np.sin(c), np.cos(c)
    rows = [
        [ca * cb * cg - sa * sg, -ca * cb * sg - sa * cg, ca * sb],
        [sa * cb * cg + ca * sg, -sa * cb * sg + ca * cg, sa * sb],
        [-sb * cg, sb * sg, cb],
    ]
    matrix: FloatArray = np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)
    return matrix


def matrix_to_euler_zyz(rotation: ArrayLike) -> tuple[float, float, float]:
    """ZYZ angles ``(alpha, beta, gamma)`` of a rotation matrix; ``alpha, gamma`` in
    ``[0, 2 pi)``, ``beta`` in ``[0, pi]``; ``gamma = 0`` where ``beta`` is 0 or pi."""
    r = real_array(rotation, "rotation", 2, "(3, 3)")
    if r.shape != (3, 3):
        raise ShapeError(f"rotation must have shape (3, 3), got shape {r.shape}")
    beta = float(np.arctan2(np.hypot(r[0, 2], r[1, 2]), r[2, 2]))
    if np.sin(beta) > 1e-12:
        alpha = float(np.arctan2(r[1, 2], r[0, 2]))
        gamma = float(np.arctan2(r[2, 1], -r[2, 0]))
    elif r[2, 2] > 0:
        alpha, gamma = float(np.arctan2(r[1, 0], r[0, 0])), 0.0
    else:
        alpha, gamma = float(np.arctan2(-r[1, 0], -r[0, 0])), 0.0
    two_pi = 2 * np.pi
    return alpha % two_pi, beta, gamma % two_pi


def egi(normals: ArrayLike, bandwidth: int) -> FloatArray:
    """The Extended Gaussian Image of ``(N, 3)`` normals as a ``(2B, 2B)`` density.

    Each normal counts in the cell of its nearest grid node; counts are divided by
    the cell's solid angle and by ``N``, so the image integrates to one over the
    sphere (a uniformly sampled sphere gives ``1 / 4 pi`` everywhere).
    """
    return _core.egi(vectors(normals, "normals"), _non_negative_int(bandwidth, "bandwidth"))


@dataclass(frozen=True)
class Begi:
    """A Binary EGI with its point-set map ``P_jk`` (eq. begi_representation)."""

    occupancy: FloatArray
    """``(2B, 2B)``: 1 where a cell holds a normal, else 0."""
    cell_start: NDArray[np.int64]
    """``(4 B^2 + 1,)``: the points of cell ``c = j 2B + k`` are
    ``point_indices[cell_start[c]:cell_start[c + 1]]``."""
    point_indices: NDArray[np.int64]
    """``(N,)``: point indices grouped by cell."""

    @property
    def bandwidth(self) -> int:
        return int(self.occupancy.shape[0] // 2)

    def cell_points(self, j: int, k: int) -> NDArray[np.int64]:
        """Indices of the points whose normals fall in cell ``(j, k)``."""
        n = self.occupancy.shape[0]
        if not (0 <= j < n and 0 <= k < n):
            raise ShapeError(f"cell ({j}, {k}) is outside the {n} x {n} grid")
        c = j * n + k
        return self.point_indices[self.cell_start[c] : self.cell_start[c + 1]]


def begi(normals: ArrayLike, bandwidth: int) -> Begi:
    """The BEGI of ``(N, 3)`` normals and the map from each cell to its points."""
    occupancy, start, indices = _core.begi(
        vectors(normals, "normals"), _non_negative_int(bandwidth, "bandwidth")
    )
    return Begi(occupancy, start, indices)


@dataclass(frozen=True)
class RotationPeaks:
    """Rotation candidates, best first."""

    rotations: FloatArray
    """``(K, 3, 3)`` rotation matrices."""
    euler_zyz: FloatArray
    """``(K, 3)`` angles ``(alpha, beta, gamma)`` of ``rotations``."""
    values: FloatArray
    """``(K,)`` correlation value at each peak's grid point."""
    grid_indices: NDArray[np.int64]
    """``(K, 3)`` indices ``[alpha, beta, gamma]`` of each peak's grid point."""

    def __len__(self) -> int:
        return int(self.values.shape[0])


def rotation_peaks(
    correlation: ArrayLike,
    threshold: float = -np.inf,
    max_peaks: int = 100,
    min_separation: float = 0.0,
    refine: bool = True,
) -> RotationPeaks:
    """Local maxima of a ``(2B, 2B, 2B)`` SO(3) correlation above ``threshold``, best first.

    Neighbourhoods wrap in alpha and gamma and cross the poles of beta. Peaks
    closer than ``min_separation`` radians to a better one are dropped; with
    ``refine`` each is moved below the grid spacing by parabolic interpolation.
    """
    c = real_array(correlation, "correlation", 3, "(2B, 2B, 2B)")
    if np.isnan(threshold):
        raise ShapeError("threshold must be a number, got NaN")
    rotations, euler, values, indices = _core.rotation_peaks(
        c, float(threshold), _non_negative_int(max_peaks, "max_peaks"), float(min_separation),
        bool(refine),
    )
    return RotationPeaks(rotations, euler, values, indices)


def _non_negative_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ShapeError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


def _check_bandwidth(bandwidth: Any) -> None:
    b = _non_negative_int(bandwidth, "bandwidth")
    if b < 2 or b > 128 or b & (b - 1):
        raise BandwidthError(f"bandwidth must be a power of two between 2 and 128, got {b}")
