"""SO(3): ZYZ Euler angles, the SOFT grid, the fast correlation of two
functions on the sphere over all rotations, and its peaks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _core
from .._validate import check_finite, complex_array, real_array
from ..errors import ShapeError
from ._common import FloatArray, check_bandwidth, non_negative_int


def so3_grid(bandwidth: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The Euler angles ``alpha_k``, ``beta_j``, ``gamma_k`` of the SO(3) grid."""
    check_bandwidth(bandwidth)
    k = np.arange(2 * bandwidth)
    alpha = 2 * np.pi * k / (2 * bandwidth)
    return alpha, np.pi * (2 * k + 1) / (4 * bandwidth), alpha.copy()


def so3_correlation(f_lm: ArrayLike, g_lm: ArrayLike) -> FloatArray:
    """``C(R) = int f(x) conj(g(R^-1 x)) dx`` on the ``(2B)^3`` SO(3) grid ``[alpha, beta, gamma]``.

    ``f_lm`` and ``g_lm`` are coefficients of real functions of the same bandwidth
    (as :func:`sh_coefficients` returns); the correlation is then real.
    """
    f = complex_array(f_lm, "f_lm", "(B^2,)")
    g = complex_array(g_lm, "g_lm", "(B^2,)")
    return _core.so3_correlation(f, g)


def euler_zyz_to_matrix(alpha: ArrayLike, beta: ArrayLike, gamma: ArrayLike) -> FloatArray:
    """``Rz(alpha) Ry(beta) Rz(gamma)``; the angles broadcast, the result has shape
    ``(..., 3, 3)``."""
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
        c,
        float(threshold),
        non_negative_int(max_peaks, "max_peaks"),
        float(min_separation),
        bool(refine),
    )
    return RotationPeaks(rotations, euler, values, indices)
