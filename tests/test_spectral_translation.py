"""Voxel grids and the R^3 phase correlation."""

from __future__ import annotations

import numpy as np
import pytest
import spectele as st
from spectele import spectral


def test_voxelize_marks_the_cells_of_points_and_counts_dropped_ones() -> None:
    points = np.array([[0.0005, 0.0005, 0.0005], [0.0101, 0.0, 0.0205], [0.5, 0.5, 0.5]])
    grid = spectral.voxelize(points, 0.01, origin=[0, 0, 0], shape=(4, 4, 4))
    assert grid.values.shape == (4, 4, 4) and grid.dropped == 1
    assert grid.values[0, 0, 0] == 1 and grid.values[1, 0, 2] == 1
    assert grid.values.sum() == 2


def test_covering_grid_holds_every_point() -> None:
    points = np.random.default_rng(0).uniform(-0.1, 0.2, size=(1000, 3))
    grid = spectral.voxelize(points, 0.005, padding_voxels=3)
    assert grid.dropped == 0
    assert grid.values.sum() > 0
    assert all(n % 2 == 0 or axis < 2 for axis, n in enumerate(grid.shape))


def test_integer_shift_is_recovered_exactly() -> None:
    rng = np.random.default_rng(1)
    g = (rng.random((32, 40, 36)) > 0.9).astype(float)
    shift = (5, -7, 11)
    f = np.roll(g, shift, axis=(0, 1, 2))
    peak = spectral.phase_correlation(f, g, resolution=0.002)
    np.testing.assert_allclose(peak.shift_voxels, shift, atol=1e-9)
    np.testing.assert_allclose(peak.translation, np.array(shift) * 0.002, atol=1e-12)
    assert peak.delta_max == pytest.approx(1.0)


def test_fractional_shift_is_recovered_below_a_voxel() -> None:
    # A smooth random signal shifted exactly by the Fourier shift theorem.
    rng = np.random.default_rng(2)
    shape = (32, 30, 28)
    g = np.fft.irfftn(
        np.fft.rfftn(rng.normal(size=shape)) * _lowpass(shape), s=shape, axes=(0, 1, 2)
    )
    shift = np.array([2.3, -4.6, 7.25])
    freqs = np.meshgrid(
        *(np.fft.fftfreq(n) for n in shape[:2]), np.fft.rfftfreq(shape[2]), indexing="ij"
    )
    phase = np.exp(-2j * np.pi * sum(k * s for k, s in zip(freqs, shift, strict=True)))
    f = np.fft.irfftn(np.fft.rfftn(g) * phase, s=shape, axes=(0, 1, 2))
    peak = spectral.phase_correlation(f, g)
    np.testing.assert_allclose(peak.shift_voxels, shift, atol=0.05)


def _lowpass(shape: tuple[int, int, int]) -> np.ndarray:
    k = np.meshgrid(
        *(np.fft.fftfreq(n) for n in shape[:2]), np.fft.rfftfreq(shape[2]), indexing="ij"
    )
    weights: np.ndarray = np.exp(-sum(x**2 for x in k) / (2 * 0.15**2))
    return weights


def test_correlator_reuses_the_scene_and_agrees_with_the_one_shot_call() -> None:
    rng = np.random.default_rng(3)
    points = rng.normal(scale=0.03, size=(3000, 3))
    origin, shape = spectral.voxel_grid_covering(np.vstack([points - 0.05, points + 0.05]), 0.004)
    scene = spectral.voxelize(points + [0.012, -0.02, 0.008], 0.004, origin=origin, shape=shape)
    model = spectral.voxelize(points, 0.004, origin=origin, shape=shape)
    correlator = spectral.PhaseCorrelator(scene)
    a = correlator.correlate(model)
    b = spectral.phase_correlation(scene, model)
    np.testing.assert_allclose(a.translation, b.translation)
    np.testing.assert_allclose(a.translation, [0.012, -0.02, 0.008], atol=0.004)


def test_bad_grids_raise_clear_errors() -> None:
    with pytest.raises(st.errors.ShapeError, match="same shape"):
        spectral.phase_correlation(np.zeros((8, 8, 8)), np.zeros((8, 8, 6)))
    with pytest.raises(st.errors.NonFiniteError):
        spectral.phase_correlation(np.full((4, 4, 4), np.nan), np.zeros((4, 4, 4)))
    with pytest.raises(st.errors.OutOfRangeError, match="resolution"):
        spectral.voxelize([[0, 0, 0]], -1.0)
    with pytest.raises(st.errors.EmptyInputError):
        spectral.voxelize(np.zeros((0, 3)), 0.01)
    with pytest.raises(st.errors.NonFiniteError):
        spectral.voxelize([[0, np.nan, 0]], 0.01)
    with pytest.raises(st.errors.TooLargeError, match="memory"):
        spectral.voxelize([[0, 0, 0], [1000, 1000, 1000]], 1e-4)
    with pytest.raises(MemoryError):
        spectral.voxelize([[0, 0, 0]], 0.01, origin=[0, 0, 0], shape=(100000, 100000, 100000))
    with pytest.raises(st.errors.ShapeError):
        spectral.PhaseCorrelator(np.zeros((8, 8, 8))).correlate(np.zeros((8, 8, 4)))
