"""EGI and BEGI of sampled shapes."""

from __future__ import annotations

import numpy as np
import pytest
import spectele as st
from spectele import spectral


def cell_areas(bandwidth: int) -> np.ndarray:
    edges = np.pi * np.arange(2 * bandwidth + 1) / (2 * bandwidth)
    areas: np.ndarray = (np.cos(edges[:-1]) - np.cos(edges[1:])) * np.pi / bandwidth
    return areas


def test_egi_of_a_sampled_sphere_is_uniform() -> None:
    bandwidth, count = 8, 1_000_000
    v = np.random.default_rng(0).normal(size=(count, 3))
    egi = spectral.egi(v, bandwidth)
    expected_counts = count * cell_areas(bandwidth)[:, None] / (4 * np.pi)
    sigma = (1 / (4 * np.pi)) / np.sqrt(expected_counts)
    assert np.all(np.abs(egi - 1 / (4 * np.pi)) < 6 * sigma)
    total = np.sum(egi * cell_areas(bandwidth)[:, None])
    assert total == pytest.approx(1.0)


def test_egi_of_a_cube_has_six_peaks() -> None:
    bandwidth = 16
    rng = np.random.default_rng(1)
    # Points on the faces of a cube turned off the grid axes, with face normals.
    rotation = spectral.euler_zyz_to_matrix(0.3, 1.0, 2.0)
    faces = np.vstack([np.eye(3), -np.eye(3)])
    normals = np.repeat(faces, 2000, axis=0) @ rotation.T
    normals += rng.normal(scale=0.01, size=normals.shape)
    egi = spectral.egi(normals, bandwidth)
    mass = egi * cell_areas(bandwidth)[:, None]
    # Six clusters: the six heaviest cells hold distinct faces and most of the mass.
    top = np.argsort(mass.ravel())[::-1]
    theta, phi = spectral.s2_grid(bandwidth)
    found: list[np.ndarray] = []
    for cell in top:
        j, k = divmod(int(cell), 2 * bandwidth)
        d = np.array(
            [np.sin(theta[j]) * np.cos(phi[k]), np.sin(theta[j]) * np.sin(phi[k]), np.cos(theta[j])]
        )
        if all(np.dot(d, f) < 0.9 for f in found):
            found.append(d)
        if len(found) == 6:
            break
    face_normals = faces @ rotation.T
    for d in found:
        assert np.max(face_normals @ d) > 0.98


def test_begi_occupancy_and_point_sets() -> None:
    bandwidth = 4
    normals = np.random.default_rng(2).normal(size=(300, 3))
    b = spectral.begi(normals, bandwidth)
    assert b.bandwidth == bandwidth
    assert b.occupancy.shape == (8, 8)
    assert sorted(b.point_indices.tolist()) == list(range(300))
    egi = spectral.egi(normals, bandwidth)
    np.testing.assert_array_equal(b.occupancy > 0, egi > 0)
    for j in range(8):
        for k in range(8):
            points = b.cell_points(j, k)
            assert (len(points) > 0) == bool(b.occupancy[j, k])
            if len(points):
                single = spectral.egi(normals[points], bandwidth)
                assert np.count_nonzero(single) == 1 and single[j, k] > 0


def test_egi_rejects_bad_normals() -> None:
    with pytest.raises(st.errors.EmptyInputError):
        spectral.egi(np.zeros((0, 3)), 8)
    with pytest.raises(st.errors.NormalError, match="normal 1"):
        spectral.egi([[0, 0, 1], [0, 0, 0]], 8)
    with pytest.raises(st.errors.NonFiniteError):
        spectral.egi([[0, 0, np.inf]], 8)
    with pytest.raises(st.errors.ShapeError, match=r"\(N, 3\)"):
        spectral.egi(np.zeros((5, 2)), 8)
    with pytest.raises(st.errors.BandwidthError):
        spectral.egi([[0, 0, 1]], 12)
