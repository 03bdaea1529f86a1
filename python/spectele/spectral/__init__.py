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

from .so3 import (
    RotationPeaks,
    euler_zyz_to_matrix,
    matrix_to_euler_zyz,
    rotation_peaks,
    so3_correlation,
    so3_grid,
)
from .sphere import (
    Begi,
    begi,
    egi,
    quadrature_weights,
    s2_grid,
    sh_coefficients,
    sh_synthesis,
    wigner_d,
    wigner_d_grid,
)
from .translation import (
    PhaseCorrelator,
    TranslationPeak,
    VoxelGrid,
    phase_correlation,
    voxel_grid_covering,
    voxelize,
)

__all__ = [
    "Begi",
    "PhaseCorrelator",
    "RotationPeaks",
    "TranslationPeak",
    "VoxelGrid",
    "begi",
    "egi",
    "euler_zyz_to_matrix",
    "matrix_to_euler_zyz",
    "phase_correlation",
    "quadrature_weights",
    "rotation_peaks",
    "s2_grid",
    "sh_coefficients",
    "sh_synthesis",
    "so3_correlation",
    "so3_grid",
    "voxel_grid_covering",
    "voxelize",
    "wigner_d",
    "wigner_d_grid",
]
