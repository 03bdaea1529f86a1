"""SO(3) correlation, harmonic transform, Wigner d and Euler angles against slow
direct evaluations."""

from __future__ import annotations

import numpy as np
import pytest
import spectele as st
from spectele import spectral
from sph_reference import angles, directions, evaluate, random_real_coefficients


def grid_points(bandwidth: int) -> np.ndarray:
    theta, phi = spectral.s2_grid(bandwidth)
    return directions(*np.meshgrid(theta, phi, indexing="ij"))


def rotated_samples(coefficients: np.ndarray, bandwidth: int, rotation: np.ndarray) -> np.ndarray:
    """g(R^-1 x) on the grid, by evaluating g at the rotated directions."""
    x = grid_points(bandwidth)
    return evaluate(coefficients, *angles(x @ rotation))  # rows of x @ R are R^T x


@pytest.mark.parametrize("bandwidth", [4, 8])
def test_fast_correlation_equals_brute_force_integral(bandwidth: int) -> None:
    rng = np.random.default_rng(bandwidth)
    f_lm = random_real_coefficients(bandwidth, rng)
    g_lm = random_real_coefficients(bandwidth, rng)
    fast = spectral.so3_correlation(f_lm, g_lm)
    n = 2 * bandwidth
    assert fast.shape == (n, n, n) and fast.dtype == np.float64
    f_grid = evaluate(f_lm, *angles(grid_points(bandwidth)))
    weights = spectral.quadrature_weights(bandwidth)[:, None] * (np.pi / bandwidth)
    alpha, beta, gamma = spectral.so3_grid(bandwidth)
    indices = [(a, j, c) for a in range(n) for j in range(n) for c in range(n)]
    if bandwidth == 8:  # 4096 rotations is slow in Python; a random third of them
        picks = rng.choice(len(indices), size=len(indices) // 3, replace=False)
        indices = [indices[i] for i in picks]
    worst = 0.0
    for a, j, c in indices:
        rotation = spectral.euler_zyz_to_matrix(alpha[a], beta[j], gamma[c])
        exact = np.sum(weights * f_grid * rotated_samples(g_lm, bandwidth, rotation))
        worst = max(worst, abs(fast[a, j, c] - exact))
    assert worst < 1e-9 * np.abs(fast).max()


@pytest.mark.parametrize("index", [(3, 5, 11), (0, 0, 7), (15, 15, 2)])
def test_correlation_with_rotated_copy_peaks_at_the_rotation(index: tuple[int, int, int]) -> None:
    bandwidth = 8
    g_lm = random_real_coefficients(bandwidth, np.random.default_rng(1))
    alpha, beta, gamma = spectral.so3_grid(bandwidth)
    r0 = spectral.euler_zyz_to_matrix(alpha[index[0]], beta[index[1]], gamma[index[2]])
    f_lm = spectral.sh_coefficients(rotated_samples(g_lm, bandwidth, r0))
    c = spectral.so3_correlation(f_lm, g_lm)
    assert tuple(int(i) for i in np.unravel_index(np.argmax(c), c.shape)) == index
    peaks = spectral.rotation_peaks(c, max_peaks=1, refine=False)
    assert np.allclose(peaks.rotations[0], r0, atol=1e-12)


def test_peak_refinement_recovers_an_off_grid_rotation() -> None:
    bandwidth = 16
    rng = np.random.default_rng(4)
    # A smooth function (energy in low degrees) so the peak is broad and parabolic.
    g_lm = random_real_coefficients(bandwidth, rng)
    degrees = np.floor(np.sqrt(np.arange(bandwidth**2)))
    g_lm *= np.exp(-((degrees / 4.0) ** 2))
    r0 = spectral.euler_zyz_to_matrix(1.234, 0.987, 4.321)
    f_lm = spectral.sh_coefficients(rotated_samples(g_lm, bandwidth, r0))
    c = spectral.so3_correlation(f_lm, g_lm)
    coarse = spectral.rotation_peaks(c, max_peaks=1, refine=False).rotations[0]
    fine = spectral.rotation_peaks(c, max_peaks=1, refine=True).rotations[0]

    def angle(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1, 1)))

    assert angle(fine, r0) < angle(coarse, r0)
    assert angle(fine, r0) < 0.5 * np.pi / (2 * bandwidth)


@pytest.mark.parametrize("bandwidth", [2, 8, 32])
def test_harmonic_transform_round_trip_and_parseval(bandwidth: int) -> None:
    f_lm = random_real_coefficients(bandwidth, np.random.default_rng(bandwidth))
    grid = spectral.sh_synthesis(f_lm)
    assert grid.shape == (2 * bandwidth, 2 * bandwidth)
    np.testing.assert_allclose(spectral.sh_coefficients(grid), f_lm, atol=1e-12)
    weights = spectral.quadrature_weights(bandwidth)[:, None] * (np.pi / bandwidth)
    assert np.sum(weights * grid**2) == pytest.approx(np.sum(np.abs(f_lm) ** 2), rel=1e-12)


def test_harmonic_coefficients_match_direct_integration() -> None:
    bandwidth = 4
    f_lm = random_real_coefficients(bandwidth, np.random.default_rng(9))
    grid = evaluate(f_lm, *angles(grid_points(bandwidth)))
    np.testing.assert_allclose(spectral.sh_coefficients(grid), f_lm, atol=1e-12)


def test_wigner_d_is_orthogonal_and_matches_closed_forms() -> None:
    for l, beta in [(1, 0.3), (2, 1.1), (7, 2.9), (60, 0.01)]:  # noqa: E741
        d = spectral.wigner_d(l, beta)
        np.testing.assert_allclose(d @ d.T, np.eye(2 * l + 1), atol=1e-11)
    b = 0.7
    c, s = np.cos(b), np.sin(b)
    d1, d2 = spectral.wigner_d(1, b), spectral.wigner_d(2, b)
    np.testing.assert_allclose(
        d1,
        [
            [(1 + c) / 2, s / np.sqrt(2), (1 - c) / 2],
            [-s / np.sqrt(2), c, s / np.sqrt(2)],
            [(1 - c) / 2, -s / np.sqrt(2), (1 + c) / 2],
        ],
        atol=1e-15,
    )
    assert d2[2, 2] == pytest.approx((3 * c * c - 1) / 2)
    assert d2[4, 3] == pytest.approx(-s * (1 + c) / 2)
    assert d2[3, 2] == pytest.approx(-np.sqrt(1.5) * s * c)
    assert d2[4, 2] == pytest.approx(np.sqrt(3 / 8) * s * s)


def test_euler_angles_round_trip() -> None:
    rng = np.random.default_rng(2)
    for alpha, beta, gamma in rng.uniform([0, 0, 0], [2 * np.pi, np.pi, 2 * np.pi], (50, 3)):
        r = spectral.euler_zyz_to_matrix(alpha, beta, gamma)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
        back = spectral.euler_zyz_to_matrix(*spectral.matrix_to_euler_zyz(r))
        np.testing.assert_allclose(back, r, atol=1e-12)
    rz = spectral.euler_zyz_to_matrix(0.5, 0.0, 0.0)
    np.testing.assert_allclose(
        rz, [[np.cos(0.5), -np.sin(0.5), 0], [np.sin(0.5), np.cos(0.5), 0], [0, 0, 1]], atol=1e-15
    )
    assert spectral.euler_zyz_to_matrix([0.1, 0.2], 0.3, 0.4).shape == (2, 3, 3)


def test_bad_input_raises_clear_errors() -> None:
    with pytest.raises(st.errors.BandwidthError, match="power of two"):
        spectral.sh_coefficients(np.zeros((6, 6)))
    with pytest.raises(st.errors.BandwidthError, match="between 2 and 128"):
        spectral.sh_coefficients(np.zeros((512, 512)))
    with pytest.raises(st.errors.NonFiniteError, match="NaN"):
        spectral.sh_coefficients(np.full((8, 8), np.nan))
    with pytest.raises(st.errors.ShapeError, match=r"\(2B, 2B\)"):
        spectral.sh_coefficients(np.zeros((8, 4)))
    with pytest.raises(st.errors.ShapeError, match="B\\^2"):
        spectral.so3_correlation(np.zeros(15), np.zeros(15))
    f = random_real_coefficients(4, np.random.default_rng(0))
    with pytest.raises(st.errors.ShapeError):
        spectral.so3_correlation(f, random_real_coefficients(8, np.random.default_rng(0)))
    bad = f.copy()
    bad[3] += 1.0
    with pytest.raises(st.errors.NotRealFunctionError, match="real function"):
        spectral.so3_correlation(bad, f)
    with pytest.raises(ValueError):
        spectral.so3_correlation("not an array", f)
    with pytest.raises(st.errors.ShapeError):
        spectral.rotation_peaks(np.zeros((8, 8, 4)))
    with pytest.raises(st.errors.OutOfRangeError):
        spectral.rotation_peaks(np.zeros((8, 8, 8)), min_separation=-1.0)


def test_wigner_d_grid_matches_single_matrices() -> None:
    bandwidth = 8
    _, beta, _ = spectral.so3_grid(bandwidth)
    for l in (0, 3, 7):  # noqa: E741
        table = spectral.wigner_d_grid(l, bandwidth)
        assert table.shape == (16, 2 * l + 1, 2 * l + 1)
        for j in (0, 5, 15):
            np.testing.assert_allclose(table[j], spectral.wigner_d(l, beta[j]), atol=1e-14)
    with pytest.raises(st.errors.OutOfRangeError):
        spectral.wigner_d_grid(8, bandwidth)
