"""Functions on the sphere: the sampling grid and its quadrature, the
spherical harmonic transform, Wigner d, and (Binary) Extended Gaussian Images."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .. import _core
from .._validate import complex_array, real_array, vectors
from ..errors import ShapeError
from ._common import FloatArray, check_bandwidth, non_negative_int


def s2_grid(bandwidth: int) -> tuple[FloatArray, FloatArray]:
    """The colatitudes ``theta_j`` and longitudes ``phi_k`` (each ``2B`` values)."""
    check_bandwidth(bandwidth)
    j = np.arange(2 * bandwidth)
    return np.pi * (2 * j + 1) / (4 * bandwidth), np.pi * j / bandwidth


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


def wigner_d(l: int, beta: float) -> FloatArray:  # noqa: E741 (l is the degree)
    """The Wigner small-d matrix ``d^l_{m m'}(beta)``, indexed ``[m + l, m' + l]``.

    Convention: ``D^l_{m m'}(a, b, c) = exp(-i m a) d^l_{m m'}(b) exp(-i m' c)``.
    """
    return _core.wigner_d(non_negative_int(l, "l"), float(beta))


def wigner_d_grid(l: int, bandwidth: int) -> FloatArray:  # noqa: E741 (l is the degree)
    """``d^l_{m m'}(beta_j)`` on the grid's colatitudes: shape ``(2B, 2l+1, 2l+1)``,
    indexed ``[j, m + l, m' + l]``; ``l < B``. Read from the cached table of ``B``."""
    check_bandwidth(bandwidth)
    return _core.wigner_d_grid(non_negative_int(l, "l"), bandwidth)


def egi(normals: ArrayLike, bandwidth: int) -> FloatArray:
    """The Extended Gaussian Image of ``(N, 3)`` normals as a ``(2B, 2B)`` density.

    Each normal counts in the cell of its nearest grid node; counts are divided by
    the cell's solid angle and by ``N``, so the image integrates to one over the
    sphere (a uniformly sampled sphere gives ``1 / 4 pi`` everywhere).
    """
    return _core.egi(vectors(normals, "normals"), non_negative_int(bandwidth, "bandwidth"))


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
        vectors(normals, "normals"), non_negative_int(bandwidth, "bandwidth")
    )
    return Begi(occupancy, start, indices)
