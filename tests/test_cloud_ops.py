"""Point-cloud operations (normals, downsampling, nearest distances) and cloud files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from spectele import cloud_io, cloud_ops
from spectele.errors import (
    EmptyInputError,
    FileFormatError,
    MissingFileError,
    NonFiniteError,
    NormalError,
    OutOfRangeError,
    ShapeError,
    SpecteleError,
)


def _sphere(n: int, radius: float, seed: int) -> np.ndarray:
    d: np.ndarray = np.random.default_rng(seed).normal(size=(n, 3))
    out: np.ndarray = radius * d / np.linalg.norm(d, axis=1, keepdims=True)
    return out


def _box(n_per_face: int, half: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Points on the faces of an axis-aligned box centred at 0, and each face's outward normal."""
    rng = np.random.default_rng(seed)
    points, normals = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = rng.uniform(-half, half, size=(n_per_face, 3))
            p[:, axis] = sign * half[axis]
            n = np.zeros((n_per_face, 3))
            n[:, axis] = sign
            points.append(p)
            normals.append(n)
    return np.concatenate(points), np.concatenate(normals)


def test_sphere_normals_are_radial_and_face_the_centre() -> None:
    p = _sphere(20000, 0.05, 0)
    n = cloud_ops.estimate_normals(p, [0.0, 0.0, 0.0], np.zeros(len(p), dtype=int), k=16)
    assert n.shape == p.shape and n.dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    cosine = -(n * p).sum(axis=1) / 0.05
    assert cosine.min() > 0.995


def test_box_normals_away_from_edges_are_exact() -> None:
    half = np.array([0.10, 0.06, 0.04])
    p, outward = _box(4000, half, 1)
    # One camera outside the +x face and one outside the -x face; each sees half the points.
    viewpoints = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    view = (p[:, 0] < 0).astype(np.int64)
    n = cloud_ops.estimate_normals(p, viewpoints, view, k=12)
    to_camera = viewpoints[view] - p
    assert ((n * to_camera).sum(axis=1) > 0).all()
    # Points further than 1.5 cm from every other face lie on one plane locally.
    margin = 0.015
    interior = ((np.abs(p) > half - 1e-12) | (np.abs(p) < half - margin)).all(axis=1)
    assert interior.sum() > 5000
    alignment = np.abs((n[interior] * outward[interior]).sum(axis=1))
    np.testing.assert_allclose(alignment, 1.0, atol=1e-6)


def test_normals_flip_with_the_camera() -> None:
    rng = np.random.default_rng(2)
    p = np.column_stack([rng.uniform(-1, 1, 500), rng.uniform(-1, 1, 500), np.zeros(500)])
    view = np.arange(500) % 2
    n = cloud_ops.estimate_normals(p, [[0, 0, 5], [0, 0, -5]], view, k=8)
    np.testing.assert_allclose(n[view == 0], [[0, 0, 1]] * int((view == 0).sum()), atol=1e-9)
    np.testing.assert_allclose(n[view == 1], [[0, 0, -1]] * int((view == 1).sum()), atol=1e-9)


def test_estimate_normals_rejects_bad_input() -> None:
    p = np.random.default_rng(3).normal(size=(10, 3))
    zeros = np.zeros(10, dtype=int)
    with pytest.raises(OutOfRangeError):
        cloud_ops.estimate_normals(p, [0, 0, 0], zeros, k=2)
    with pytest.raises(OutOfRangeError):
        cloud_ops.estimate_normals(p, [0, 0, 0], zeros, k=11)
    with pytest.raises(OutOfRangeError):
        cloud_ops.estimate_normals(p, [0, 0, 0], zeros + 1, k=3)
    with pytest.raises(OutOfRangeError):
        cloud_ops.estimate_normals(p, [0, 0, 0], zeros - 1, k=3)
    with pytest.raises(ShapeError):
        cloud_ops.estimate_normals(p, [0, 0, 0], zeros[:5], k=3)
    with pytest.raises(ShapeError):
        cloud_ops.estimate_normals(p, [0, 0, 0], zeros + 0.5, k=3)
    with pytest.raises(EmptyInputError):
        cloud_ops.estimate_normals(np.zeros((0, 3)), [0, 0, 0], [], k=3)
    bad = p.copy()
    bad[4, 1] = np.nan
    with pytest.raises(NonFiniteError):
        cloud_ops.estimate_normals(bad, [0, 0, 0], zeros, k=3)
    with pytest.raises(ShapeError):
        cloud_ops.estimate_normals(p, [0, 0], zeros, k=3)


def test_downsample_keeps_one_point_per_voxel_deterministically() -> None:
    rng = np.random.default_rng(4)
    p = rng.uniform(-0.2, 0.2, size=(20000, 3))
    n = rng.normal(size=p.shape)
    view = rng.integers(0, 4, size=len(p))
    size = 0.03
    out_p, out_n, out_v = cloud_ops.voxel_downsample(p, size, normals=n, view_index=view)
    assert out_n is not None and out_v is not None
    keys = np.floor(p / size).astype(np.int64)
    unique = np.unique(keys, axis=0)  # lexicographically sorted, like the output
    assert len(out_p) == len(unique) == len(out_n) == len(out_v)
    np.testing.assert_array_equal(np.floor(out_p / size).astype(np.int64), unique)
    np.testing.assert_allclose(np.linalg.norm(out_n, axis=1), 1.0, atol=1e-12)
    assert set(np.unique(out_v)) <= {0, 1, 2, 3}
    # Centroid of one voxel by brute force.
    members = (keys == unique[7]).all(axis=1)
    np.testing.assert_allclose(out_p[7], p[members].mean(axis=0), atol=1e-14)
    expected_n = n[members].sum(axis=0)
    np.testing.assert_allclose(out_n[7], expected_n / np.linalg.norm(expected_n), atol=1e-12)
    # Same input, same output.
    again = cloud_ops.voxel_downsample(p, size, normals=n, view_index=view)
    for a, b in zip((out_p, out_n, out_v), again, strict=True):
        assert b is not None
        np.testing.assert_array_equal(a, b)
    only_p, none_n, none_v = cloud_ops.voxel_downsample(p, size)
    np.testing.assert_array_equal(only_p, out_p)
    assert none_n is None and none_v is None


def test_downsample_rejects_bad_input() -> None:
    p = np.zeros((4, 3))
    with pytest.raises(OutOfRangeError):
        cloud_ops.voxel_downsample(p, 0.0)
    with pytest.raises(OutOfRangeError):
        cloud_ops.voxel_downsample(p, float("nan"))
    with pytest.raises(ShapeError):
        cloud_ops.voxel_downsample(p, 0.1, normals=np.ones((3, 3)))
    with pytest.raises(NormalError):
        cloud_ops.voxel_downsample(p, 0.1, normals=np.zeros((4, 3)))
    with pytest.raises(ShapeError):
        cloud_ops.voxel_downsample(p, 0.1, view_index=[0, 1])
    with pytest.raises(OutOfRangeError):
        cloud_ops.voxel_downsample(p, 0.1, view_index=[0, -1, 0, 0])
    with pytest.raises(EmptyInputError):
        cloud_ops.voxel_downsample(np.zeros((0, 3)), 0.1)


def test_nearest_distances_match_brute_force() -> None:
    rng = np.random.default_rng(5)
    reference = rng.normal(size=(3000, 3))
    query = rng.normal(size=(700, 3)) * 1.5
    got = cloud_ops.nearest_distances(query, reference)
    brute = np.sqrt(((query[:, None, :] - reference[None, :, :]) ** 2).sum(axis=2)).min(axis=1)
    np.testing.assert_allclose(got, brute, rtol=0, atol=1e-14)
    assert got.shape == (700,)
    np.testing.assert_array_equal(cloud_ops.nearest_distances(reference, reference), 0.0)


def test_cloud_within_tolerance_of_a_surface() -> None:
    surface = _sphere(200000, 0.05, 6)
    noisy = _sphere(2000, 0.05, 7) * (1 + np.random.default_rng(8).normal(0, 0.005, (2000, 1)))
    distances = cloud_ops.nearest_distances(noisy, surface)
    assert np.quantile(distances, 0.99) < 2e-3


def test_nearest_distances_reject_bad_input() -> None:
    with pytest.raises(EmptyInputError):
        cloud_ops.nearest_distances(np.zeros((1, 3)), np.zeros((0, 3)))
    with pytest.raises(ShapeError):
        cloud_ops.nearest_distances(np.zeros((1, 2)), np.zeros((3, 3)))
    with pytest.raises(NonFiniteError):
        cloud_ops.nearest_distances([[np.inf, 0, 0]], np.zeros((3, 3)))


# --- files ------------------------------------------------------------------


def _sample_cloud(n: int = 50) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(9)
    p = rng.normal(size=(n, 3))
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return p, normals, rng.integers(0, 6, size=n)


def test_ply_round_trip_with_and_without_view_index(tmp_path: Path) -> None:
    p, n, v = _sample_cloud()
    path = tmp_path / "cloud.ply"
    cloud_io.write_ply(path, p, n, v)
    assert path.read_bytes().startswith(b"ply\nformat binary_little_endian 1.0\n")
    rp, rn, rv = cloud_io.read_cloud(path)
    np.testing.assert_array_equal(rp, p)
    np.testing.assert_array_equal(rn, n)
    assert rv is not None and rv.dtype == np.int64
    np.testing.assert_array_equal(rv, v)
    cloud_io.write_ply(str(path), p, n)
    rp, rn, rv = cloud_io.read_cloud(str(path))
    np.testing.assert_array_equal(rp, p)
    assert rv is None


def test_ascii_ply_with_float32_and_faces(tmp_path: Path) -> None:
    text = (
        "ply\nformat ascii 1.0\ncomment made by hand\n"
        "element vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty float nx\nproperty float ny\nproperty float nz\n"
        "property int view\n"
        "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        "0 0 0 255 0 0 1 2\n1 0 0 0 0 0 1 2\n0.5 1.5 -2 7 1 0 0 0\n3 0 1 2\n"
    )
    path = tmp_path / "hand.ply"
    path.write_text(text)
    p, n, v = cloud_io.read_cloud(path)
    np.testing.assert_allclose(p, [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 1.5, -2.0]])
    np.testing.assert_allclose(n, [[0, 0, 1], [0, 0, 1], [1, 0, 0]])
    assert v is not None
    np.testing.assert_array_equal(v, [2, 2, 0])


def test_binary_float32_ply(tmp_path: Path) -> None:
    p, n, _ = _sample_cloud(10)
    record = np.empty(10, dtype=[(c, "<f4") for c in ("x", "y", "z", "nx", "ny", "nz")])
    for i, c in enumerate("xyz"):
        record[c] = p[:, i]
        record["n" + c] = n[:, i]
    header = "ply\nformat binary_little_endian 1.0\nelement vertex 10\n" + "".join(
        f"property float {c}\n" for c in ("x", "y", "z", "nx", "ny", "nz")
    )
    path = tmp_path / "f32.ply"
    path.write_bytes((header + "end_header\n").encode() + record.tobytes())
    rp, rn, rv = cloud_io.read_cloud(path)
    np.testing.assert_allclose(rp, p.astype(np.float32))
    np.testing.assert_allclose(rn, n.astype(np.float32))
    assert rv is None and rp.dtype == np.float64


def _pcd_header(n: int, data: str, with_view: bool) -> str:
    fields = "x y z normal_x normal_y normal_z curvature" + (" view" if with_view else "")
    k = 7 + int(with_view)
    return (
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n"
        f"FIELDS {fields}\nSIZE {'4 ' * 7}{'4' if with_view else ''}\n"
        f"TYPE {'F ' * 7}{'I' if with_view else ''}\nCOUNT {'1 ' * k}\n"
        f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {data}\n"
    )


def test_ascii_pcd(tmp_path: Path) -> None:
    path = tmp_path / "a.pcd"
    path.write_text(_pcd_header(2, "ascii", True) + "1 2 3 0 0 1 0.01 4\n-1 -2 -3 0 1 0 0.02 5\n")
    p, n, v = cloud_io.read_cloud(path)
    np.testing.assert_allclose(p, [[1, 2, 3], [-1, -2, -3]])
    np.testing.assert_allclose(n, [[0, 0, 1], [0, 1, 0]])
    assert v is not None
    np.testing.assert_array_equal(v, [4, 5])


def test_binary_pcd(tmp_path: Path) -> None:
    p, n, _ = _sample_cloud(20)
    names = ("x", "y", "z", "normal_x", "normal_y", "normal_z", "curvature")
    record = np.zeros(20, dtype=[(c, "<f4") for c in names])
    for i in range(3):
        record[names[i]] = p[:, i]
        record[names[3 + i]] = n[:, i]
    path = tmp_path / "b.pcd"
    path.write_bytes(_pcd_header(20, "binary", False).encode() + record.tobytes())
    rp, rn, rv = cloud_io.read_cloud(path)
    np.testing.assert_allclose(rp, p.astype(np.float32))
    np.testing.assert_allclose(rn, n.astype(np.float32))
    assert rv is None
    # Truncated binary data.
    path.write_bytes(_pcd_header(20, "binary", False).encode() + record.tobytes()[:-5])
    with pytest.raises(FileFormatError, match="truncated"):
        cloud_io.read_cloud(path)


def test_bad_files_error_clearly(tmp_path: Path) -> None:
    with pytest.raises(MissingFileError, match="does not exist"):
        cloud_io.read_cloud(tmp_path / "nope.ply")
    unknown = tmp_path / "x.xyz"
    unknown.write_text("1 2 3\n")
    with pytest.raises(FileFormatError, match="neither PLY"):
        cloud_io.read_cloud(unknown)
    # Truncated binary PLY.
    p, n, v = _sample_cloud(8)
    good = tmp_path / "good.ply"
    cloud_io.write_ply(good, p, n, v)
    cut = tmp_path / "cut.ply"
    cut.write_bytes(good.read_bytes()[:-3])
    with pytest.raises(FileFormatError, match="truncated"):
        cloud_io.read_cloud(cut)
    # No normals.
    no_normals = tmp_path / "nonormals.ply"
    no_normals.write_text(
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n0 0 0\n"
    )
    with pytest.raises(FileFormatError, match="lacks nx, ny, nz"):
        cloud_io.read_cloud(no_normals)
    # Truncated ascii PLY and PCD.
    short = tmp_path / "short.ply"
    short.write_text(
        "ply\nformat ascii 1.0\nelement vertex 3\n"
        + "".join(f"property float {c}\n" for c in ("x", "y", "z", "nx", "ny", "nz"))
        + "end_header\n0 0 0 0 0 1\n"
    )
    with pytest.raises(FileFormatError, match="truncated"):
        cloud_io.read_cloud(short)
    short_pcd = tmp_path / "short.pcd"
    short_pcd.write_text(_pcd_header(3, "ascii", False) + "1 2 3 0 0 1 0\n")
    with pytest.raises(FileFormatError, match="truncated"):
        cloud_io.read_cloud(short_pcd)
    compressed = tmp_path / "c.pcd"
    compressed.write_bytes(_pcd_header(3, "binary_compressed", False).encode() + b"\0" * 8)
    with pytest.raises(FileFormatError, match="not supported"):
        cloud_io.read_cloud(compressed)
    bad_format = tmp_path / "be.ply"
    bad_format.write_text("ply\nformat weird 1.0\nelement vertex 0\nend_header\n")
    with pytest.raises(FileFormatError, match="unsupported format"):
        cloud_io.read_cloud(bad_format)
    # Every one of these is also a SpecteleError.
    with pytest.raises(SpecteleError):
        cloud_io.read_cloud(bad_format)


def test_write_ply_rejects_bad_arrays(tmp_path: Path) -> None:
    p, n, v = _sample_cloud(5)
    with pytest.raises(ShapeError):
        cloud_io.write_ply(tmp_path / "a.ply", p, n[:4])
    with pytest.raises(ShapeError):
        cloud_io.write_ply(tmp_path / "a.ply", p, n, v[:2])
    with pytest.raises(OutOfRangeError):
        cloud_io.write_ply(tmp_path / "a.ply", p, n, v + 2**40)
