"""Slow, independent reference maths for the tests: spherical harmonics by the
textbook associated-Legendre recurrence (not spectele's Wigner functions)."""

from __future__ import annotations

from math import factorial

import numpy as np
from numpy.typing import NDArray


def random_real_coefficients(bandwidth: int, rng: np.random.Generator) -> NDArray[np.complex128]:
    """Coefficients of a random real function band-limited to ``bandwidth``."""
    c = np.zeros(bandwidth * bandwidth, dtype=np.complex128)
    for l in range(bandwidth):  # noqa: E741
        c[l * (l + 1)] = rng.uniform(-1, 1)
        for m in range(1, l + 1):
            value = complex(rng.uniform(-1, 1), rng.uniform(-1, 1))
            c[l * (l + 1) + m] = value
            c[l * (l + 1) - m] = (-1) ** m * np.conj(value)
    return c


def evaluate(
    coefficients: NDArray[np.complex128], theta: NDArray[np.float64], phi: NDArray[np.float64]
) -> NDArray[np.float64]:
    """``sum_lm c_l^m Y_l^m(theta, phi)`` of a real function, at arrays of angles."""
    bandwidth = int(round(np.sqrt(coefficients.size)))
    x, s = np.cos(theta), np.sin(theta)
    total = np.zeros_like(theta)
    for m in range(bandwidth):
        pmm = np.ones_like(theta)
        for k in range(1, m + 1):
            pmm = pmm * (-(2 * k - 1)) * s
        p_prev, p = np.zeros_like(theta), pmm
        for l in range(m, bandwidth):  # noqa: E741
            if l == m + 1:
                p_prev, p = p, x * (2 * m + 1) * pmm
            elif l > m + 1:
                p_prev, p = p, ((2 * l - 1) * x * p - (l + m - 1) * p_prev) / (l - m)
            norm = np.sqrt((2 * l + 1) / (4 * np.pi) * factorial(l - m) / factorial(l + m))
            term = np.real(coefficients[l * (l + 1) + m] * norm * p * np.exp(1j * m * phi))
            total += term if m == 0 else 2 * term
    return total


def directions(theta: NDArray[np.float64], phi: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def angles(v: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    return np.arctan2(np.hypot(v[..., 0], v[..., 1]), v[..., 2]), np.arctan2(v[..., 1], v[..., 0])
