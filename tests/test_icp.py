"""Point-to-plane ICP and visible-surface fitness through ``spectele._core.SceneIndex``."""

from __future__ import annotations

import numpy as np
import pytest
from spectele._core import SceneIndex
from spectele.errors import (
    EmptyInputError,
    NonFiniteError,
    NormalError,
    OutOfRangeError,
    ShapeError,
)

# Three boxes (min corner, max corner) of different sizes: an asymmetric shape.
_BOXES = np.array(
    [
        [[-0.06, -0.03, -0.02], [0.04, 0.03, 0.02]],
        [[0.0, 0.03, -0.02], [0.04, 0.06, 0.05]],
        [[-0.06, -0.03, 0.02], [-0.03, 0.0, 0.04]],
    ]
)
_CAMERA = np.array([0.2, -0.6, 1.0])


def _three_boxes(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """About ``n`` points on the outer surface of the boxes, with outward normals."""
    rng = np.random.default_rng(seed)
    faces = []
    for lo, hi in _BOXES:
        for axis in range(3):
            u, v = (axis + 1) % 3, (axis + 2) % 3
            area = (hi[u] - lo[u]) * (hi[v] - lo[v])
            faces += [(lo, hi, axis, -1.0, area), (lo, hi, axis, 1.0, area)]
    total = sum(f[4] for f in faces)
    points, normals = [], []
    for k, (lo, hi, axis, sign, area) in enumerate(faces):
        p = rng.uniform(lo, hi, size=(round(n * area / total), 3))
        p[:, axis] = hi[axis] if sign > 0 else lo[axis]
        # Drop points on the faces where boxes touch (inside another box's closure).
        keep = np.ones(len(p), dtype=bool)
        for j, (l2, h2) in enumerate(_BOXES):
            if j != k // 6:
                keep &= ~((p >= l2 - 1e-12) & (p <= h2 + 1e-12)).all(axis=1)
        nrm = np.zeros_like(p)
        nrm[:, axis] = sign
        points.append(p[keep])
        normals.append(nrm[keep])
    return np.concatenate(points), np.concatenate(normals)


def _rotation(axis: list[float], degrees: float) -> np.ndarray:
    a = np.asarray(axis, dtype=float)
    a /= np.linalg.norm(a)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    t = np.radians(degrees)
    r: np.ndarray = np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k
    return r


def _pose(axis: list[float], degrees: float, t: list[float]) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = _rotation(axis, degrees)
    m[:3, 3] = t
    return m


_TRUTH = _pose([0.3, -0.5, 0.8], 40.0, [0.2, -0.1, 0.6])
# 5 degrees and 1 cm off the truth.
_START = _TRUTH @ _pose([1.0, 1.0, -0.4], 5.0, [0.006, -0.008, 0.0])


def _apply(t: np.ndarray, p: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return p @ t[:3, :3].T + t[:3, 3], n @ t[:3, :3].T


def _errors(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(translation error in metres, rotation error in degrees)."""
    cos = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), float(
        np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    )


def _scene(noise: float, partial: bool, seed: int = 2) -> tuple[np.ndarray, np.ndarray]:
    sp, sn = _apply(_TRUTH, *_three_boxes(40000, seed))
    sp = sp + np.random.default_rng(seed + 100).normal(scale=noise, size=sp.shape)
    if partial:
        seen = ((_CAMERA - sp) * sn).sum(axis=1) > 0
        sp, sn = sp[seen], sn[seen]
    return sp, sn


def test_recovers_a_perturbed_pose_on_exact_points() -> None:
    mp, mn = _three_boxes(20000, 1)
    index = SceneIndex(*_scene(0.0, False))
    assert _errors(_START, _TRUTH)[0] > 0.009
    t, rmse, inliers, iterations = index.icp(mp, mn, _START, 50, 0.02, shrink=True)
    assert t.shape == (4, 4) and t.dtype == np.float64
    dt, dr = _errors(t, _TRUTH)
    assert dt < 0.5e-3 and dr < 0.1, (dt, dr)
    assert rmse < 1e-4 and inliers > 0.9 and 1 <= iterations <= 50
    np.testing.assert_allclose(t[3], [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(t[:3, :3].T @ t[:3, :3], np.eye(3), atol=1e-12)


def test_recovers_with_noise_and_a_partial_view() -> None:
    mp, mn = _three_boxes(20000, 3)
    sp, sn = _scene(0.001, True, seed=4)
    assert 0.3 < len(sp) / 40000 < 0.6
    index = SceneIndex(sp, sn)
    assert len(index) == len(sp)
    t, rmse, inliers, _ = index.icp(
        mp, mn, _START, max_iterations=50, max_distance=0.02, shrink=True
    )
    dt, dr = _errors(t, _TRUTH)
    assert dt < 2e-3 and dr < 1.0, (dt, dr)
    assert rmse < 2e-3 and 0.2 < inliers < 0.7


def test_fitness_is_high_at_the_truth_and_drops_when_shifted() -> None:
    mp, mn = _three_boxes(20000, 5)
    index = SceneIndex(*_scene(0.0005, True, seed=6))
    views = _CAMERA[None, :]
    good, facing, explained = index.fitness(mp, mn, _TRUTH, views, 0.003, 0.8)
    assert good > 0.97 and explained <= facing and 4000 < facing < 16000
    shifted = _TRUTH.copy()
    shifted[0, 3] += 0.02
    bad, _, _ = index.fitness(mp, mn, shifted, views, 0.003, 0.8)
    assert bad < 0.6 and bad < good - 0.35


def test_only_facing_points_count() -> None:
    mp, mn = _three_boxes(20000, 7)
    index = SceneIndex(*_scene(0.0, True, seed=8))
    centre = _TRUTH[:3, 3]
    behind = 2 * centre - _CAMERA
    front = index.fitness(mp, mn, _TRUTH, _CAMERA[None, :], 0.003, 0.8)
    back = index.fitness(mp, mn, _TRUTH, behind[None, :], 0.003, 0.8)
    both = index.fitness(mp, mn, _TRUTH, np.stack([_CAMERA, behind]), 0.003, 0.8)
    # The camera behind sees the half that the scene lacks.
    assert back[0] < 0.05 and front[0] > 0.97
    assert both[1] == len(mp) and abs(both[2] - front[2]) < 50
    assert front[1] + back[1] >= 0.98 * len(mp)


def test_bad_input_raises() -> None:
    p, n = _three_boxes(500, 9)
    index = SceneIndex(p, n)
    eye = np.eye(4)
    views = np.array([[0.0, 0.0, 1.0]])
    with pytest.raises(EmptyInputError):
        SceneIndex(np.zeros((0, 3)), np.zeros((0, 3)))
    with pytest.raises(ShapeError):
        SceneIndex(p, n[1:])
    with pytest.raises(ShapeError):
        SceneIndex(p[:, :2], n[:, :2])
    nan = p.copy()
    nan[3, 1] = np.nan
    with pytest.raises(NonFiniteError):
        SceneIndex(nan, n)
    zero = n.copy()
    zero[2] = 0.0
    with pytest.raises(NormalError):
        SceneIndex(p, zero)
    with pytest.raises(EmptyInputError):
        index.icp(np.zeros((0, 3)), np.zeros((0, 3)), eye)
    with pytest.raises(ShapeError):
        index.icp(p, n[:10], eye)
    with pytest.raises(NonFiniteError):
        index.icp(nan, n, eye)
    with pytest.raises(ShapeError):
        index.icp(p, n, np.eye(3))
    scaled = eye.copy()
    scaled[0, 0] = 2.0
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    projective = eye.copy()
    projective[3, 0] = 0.1
    for bad in (scaled, mirror, projective):
        with pytest.raises(OutOfRangeError):
            index.icp(p, n, bad)
        with pytest.raises(OutOfRangeError):
            index.fitness(p, n, bad, views, 0.01, 0.5)
    with pytest.raises(NonFiniteError):
        index.icp(p, n, np.full((4, 4), np.nan))
    with pytest.raises(OutOfRangeError):
        index.icp(p, n, eye, max_distance=0.0)
    with pytest.raises(OutOfRangeError):
        index.icp(p, n, eye, max_distance=np.nan)
    with pytest.raises(EmptyInputError):
        index.fitness(p, n, eye, np.zeros((0, 3)), 0.01, 0.5)
    with pytest.raises(OutOfRangeError):
        index.fitness(p, n, eye, views, -1.0, 0.5)
    with pytest.raises(OutOfRangeError):
        index.fitness(p, n, eye, views, 0.01, 1.5)
    with pytest.raises(ShapeError):
        index.fitness(p, n, eye, views[:, :2], 0.01, 0.5)
    with pytest.raises(TypeError):
        index.icp(p.astype(np.float32), n, eye)


def test_far_start_reports_no_inliers() -> None:
    p, n = _three_boxes(2000, 10)
    far = np.eye(4)
    far[0, 3] = 1.0
    t, rmse, inliers, iterations = SceneIndex(p, n).icp(p, n, far)
    np.testing.assert_array_equal(t, far)
    assert rmse == np.inf and inliers == 0.0 and iterations == 0


def test_icp_on_the_seen_points_ignores_a_neighbour_behind_the_hidden_side() -> None:
    from spectele._core import DepthMaps

    mp, mn = _three_boxes(20000, 5)
    # The camera is in front (-y) and above: it sees the faces towards it.
    camera = np.array([0.0, -0.6, 0.6])
    sp, sn = _three_boxes(40000, 6)
    facing = ((camera - sp) * sn).sum(axis=1) > 0
    sp, sn = sp[facing], sn[facing]
    # A neighbour's face 6 mm past the far (+y) side of the tall box, facing
    # the same way as that side: only hidden model points can pair with it.
    rng = np.random.default_rng(8)
    face = np.column_stack(
        [rng.uniform(-0.1, 0.1, 8000), np.full(8000, 0.066), rng.uniform(-0.02, 0.06, 8000)]
    )
    scene_p = np.vstack([sp, face])
    scene_n = np.vstack([sn, np.tile([0.0, 1.0, 0.0], (len(face), 1))])
    index = SceneIndex(scene_p, scene_n)
    maps = DepthMaps(scene_p, camera[None], 0.002, (1.0, 1.0))
    start = np.eye(4)
    start[1, 3] = 0.003
    plain, _ = index.icp_batch(mp, mn, start[None], 30, 0.012)
    seen, rmse = index.icp_batch_seen(mp, mn, start[None], maps, 0.008, 30, 0.012)
    assert _errors(plain[0], np.eye(4))[0] > 1e-3
    dt, dr = _errors(seen[0], np.eye(4))
    assert dt < 0.5e-3 and dr < 0.2, (dt, dr)
    assert rmse.shape == (1,) and rmse[0] < 1e-3
    with pytest.raises(OutOfRangeError, match="depth_tolerance"):
        index.icp_batch_seen(mp, mn, start[None], maps, -1.0)
