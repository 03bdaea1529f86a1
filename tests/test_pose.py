"""Pose estimation and segmentation of objects in scene clouds."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import spectele as st
from spectele import _core
from spectele.acquisition import ScanSettings, scan_heap
from spectele.cell import Heap
from spectele.errors import EmptyInputError, OutOfRangeError, ShapeError
from spectele.objects import default_objects, diameter, load_object_folder, reference_cloud
from spectele.pose import viewpoints_of

YCB = Path(__file__).resolve().parents[2] / "shared" / "data" / "ycb"


def rotation_error_deg(a: np.ndarray, b: np.ndarray) -> float:
    cos = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2
    return float(np.degrees(np.arccos(np.clip(cos, -1, 1))))


def add_s(model: st.PointCloud, T_est: np.ndarray, T_true: np.ndarray) -> float:
    from spectele.cloud_ops import nearest_distances

    p = model.points[::10]
    est = p @ T_est[:3, :3].T + T_est[:3, 3]
    true = p @ T_true[:3, :3].T + T_true[:3, 3]
    return float(nearest_distances(est, true).mean())


@pytest.fixture(scope="module")
def objects():  # type: ignore[no-untyped-def]
    return default_objects()


@pytest.fixture(scope="module")
def mustard(objects):  # type: ignore[no-untyped-def]
    model = reference_cloud(objects["mustard_bottle"], 20000, seed=0)
    return model, st.PoseEstimator(model)


def random_pose(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    T = np.eye(4)
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    T[:3, 3] = rng.uniform(-0.2, 0.2, 3)
    return T


def test_model_alone_at_a_random_pose_is_recovered_precisely(objects) -> None:  # type: ignore[no-untyped-def]
    # The mug: its handle leaves no rotational symmetry, so the pose is unique
    # (the stand-in mustard bottle looks the same turned half about its axis).
    estimator = st.PoseEstimator(reference_cloud(objects["mug"], 20000, seed=0))
    T_true = random_pose(np.random.default_rng(3))
    scene = reference_cloud(objects["mug"], 20000, seed=7).transformed(T_true)
    result = estimator.estimate(scene)
    assert result.found
    T = result.best.T_scene_model
    assert np.linalg.norm(T[:3, 3] - T_true[:3, 3]) < 0.002
    assert rotation_error_deg(T, T_true) < 1.0


def test_keep_raw_returns_the_raw_poses_with_the_refined_ones_among_them(objects, mustard) -> None:  # type: ignore[no-untyped-def]
    model, estimator = mustard
    T_true = random_pose(np.random.default_rng(5))
    scene = reference_cloud(objects["mustard_bottle"], 20000, seed=3).transformed(T_true)
    assert estimator.estimate(scene).raw is None
    result = estimator.estimate(scene, keep_raw=True)
    raw = result.raw
    assert raw is not None
    n = len(raw.poses)
    assert raw.poses.shape == (n, 4, 4) and n >= estimator.rotation_candidates
    assert sorted(raw.ranking.tolist()) == list(range(n))
    assert 1 <= len(raw.refined) <= estimator.refine
    assert len(set(raw.refined.tolist())) == len(raw.refined)
    assert set(raw.refined.tolist()) <= set(range(n))
    # The model alone in the scene: a raw pose near the truth is among those
    # refined, and the best refined pose is the truth.
    near = [add_s(model, raw.poses[i], T_true) < 0.01 for i in raw.refined]
    assert any(near)
    assert add_s(model, result.best.T_scene_model, T_true) < 0.002


def test_model_under_the_24_cube_rotations_is_recovered(objects, mustard) -> None:  # type: ignore[no-untyped-def]
    model, estimator = mustard
    obj = objects["mustard_bottle"]
    scene_model = reference_cloud(obj, 20000, seed=11)
    rotations = [
        np.array(p) * np.array(s)[:, None]
        for p in itertools.permutations(np.eye(3))
        for s in itertools.product((1, -1), repeat=3)
    ]
    rotations = [r for r in rotations if np.linalg.det(r) > 0]
    assert len(rotations) == 24
    for r in rotations:
        T_true = np.eye(4)
        T_true[:3, :3] = r
        T_true[:3, 3] = [0.05, -0.02, 0.1]
        result = estimator.estimate(scene_model.transformed(T_true))
        assert add_s(model, result.best.T_scene_model, T_true) < 0.1 * diameter(obj)


@pytest.fixture(scope="module")
def heap_scan(objects):  # type: ignore[no-untyped-def]
    heap = Heap.generate(objects, count=6, seed=4)
    return heap, scan_heap(heap.cell, seed=4)


def test_an_absent_object_is_reported_absent(objects, heap_scan) -> None:  # type: ignore[no-untyped-def]
    heap, scan = heap_scan
    absent = next(name for name in objects if name not in heap.names)
    estimator = st.PoseEstimator(reference_cloud(objects[absent], 20000))
    result = estimator.estimate(scan.cloud, viewpoints=viewpoints_of(scan.T_world_cameras))
    assert not result.found
    assert result.warning and "not found" in result.warning


def test_a_pose_hiding_almost_all_of_the_model_does_not_say_it_is_there(objects) -> None:  # type: ignore[no-untyped-def]
    # No bowl is in this heap; seen from one camera, a bowl posed inside it
    # shows only a sliver, which the scan explains fully (score 1.0).
    heap = Heap.generate(objects, count=6, seed=5)
    assert "bowl" not in heap.names
    scan = scan_heap(heap.cell, ScanSettings(views=1), seed=5)
    estimator = st.PoseEstimator(reference_cloud(objects["bowl"], 20000, seed=0))
    result = estimator.estimate(
        scan.cloud, viewpoints=viewpoints_of(scan.T_world_cameras), crop_band=scan.crop_band
    )
    assert not result.found
    assert result.warning and "not found" in result.warning


def test_a_weakly_found_wrong_pose_gives_way_to_a_better_one_further_down(objects) -> None:  # type: ignore[no-untyped-def]
    # The tuna can lies half hidden in this heap; the first refinement finds a
    # wrong pose scoring 0.874, and the right raw pose ranks 32nd.
    heap = Heap.generate(objects, count=6, seed=2)
    scan = scan_heap(heap.cell, seed=2)
    model = reference_cloud(objects["tuna_fish_can"], 20000, seed=0)
    result = st.PoseEstimator(model).estimate(
        scan.cloud, viewpoints=viewpoints_of(scan.T_world_cameras), crop_band=scan.crop_band
    )
    assert result.found, result.warning
    T_true = heap.poses()["tuna_fish_can"]
    error = add_s(model, result.best.T_scene_model, T_true)
    assert error < 0.1 * diameter(objects["tuna_fish_can"])


def test_pruned_raw_ranking_begins_as_the_full_one(objects, heap_scan) -> None:  # type: ignore[no-untyped-def]
    # The overhang test of the raw ranking stops early without keep_raw: the
    # poses refined, and so every result, must be those of the full ranking.
    heap, scan = heap_scan
    name = heap.names[0]
    estimator = st.PoseEstimator(reference_cloud(objects[name], 20000, seed=0))
    views = viewpoints_of(scan.T_world_cameras)
    full = estimator.estimate(scan.cloud, viewpoints=views, keep_raw=True)
    pruned = estimator.estimate(scan.cloud, viewpoints=views)
    assert len(full.candidates) == len(pruned.candidates)
    for a, b in zip(full.candidates, pruned.candidates, strict=True):
        np.testing.assert_array_equal(a.T_scene_model, b.T_scene_model)
        assert a.score == b.score
    raw = full.raw
    assert raw is not None
    index = _core.SceneIndex(scan.cloud.points, scan.cloud.normals)
    unpenalised = np.random.default_rng(1).uniform(0.1, 1.0, len(raw.poses))
    every = estimator._rank_raw(index, raw.poses, unpenalised, len(raw.poses))
    for needed in (1, 8, 40):
        first = estimator._rank_raw(index, raw.poses, unpenalised, needed)
        assert sorted(first.tolist()) == list(range(len(raw.poses)))
        np.testing.assert_array_equal(first[:needed], every[:needed])


def turn_raw_ranking(
    monkeypatch: pytest.MonkeyPatch, estimator: st.PoseEstimator, calls: int | None
) -> list[int]:
    """Hands the estimator its raw ranking upside down (fully ranked) in its
    first ``calls`` calls (every call where None), the true ranking after;
    returns the list that records each call's ``needed``."""
    true_ranking = estimator._rank_raw
    asked: list[int] = []

    def turned(index, T, unpenalised, needed):  # type: ignore[no-untyped-def]
        asked.append(needed)
        ranking = true_ranking(index, T, unpenalised, len(T))
        return ranking[::-1].copy() if calls is None or len(asked) <= calls else ranking

    monkeypatch.setattr(estimator, "_rank_raw", turned)
    return asked


def first_heap_object(
    objects: Any, heap_scan: Any
) -> tuple[Any, st.PoseEstimator, np.ndarray, Callable[[np.ndarray], bool]]:
    """The scan of the heap, an estimator for its first object, the cameras'
    viewpoints, and whether a pose of that object is right (ADD-S under a
    tenth of its diameter)."""
    heap, scan = heap_scan
    name = heap.names[0]
    model = reference_cloud(objects[name], 20000, seed=0)

    def is_right(T: np.ndarray) -> bool:
        return add_s(model, T, heap.poses()[name]) < 0.1 * diameter(objects[name])

    return scan, st.PoseEstimator(model), viewpoints_of(scan.T_world_cameras), is_right


def test_a_second_look_down_the_raw_ranking_finds_what_the_first_missed(  # type: ignore[no-untyped-def]
    objects, heap_scan, monkeypatch
) -> None:
    # The first refinement is handed the worst raw poses (its ranking turned
    # upside down, no pose by fitness alone); the second look goes down the
    # true ranking and must find the object, where without it nothing is found.
    scan, estimator, views, is_right = first_heap_object(objects, heap_scan)
    asked = turn_raw_ranking(monkeypatch, estimator, calls=1)
    monkeypatch.setattr(st.pose.estimator, "QUICK_ONLY_REFINEMENTS", 0)
    monkeypatch.setattr(st.pose.estimator, "UNPENALISED_REFINEMENTS", 0)
    result = estimator.estimate(scan.cloud, viewpoints=views, keep_raw=True)
    assert len(asked) == 2
    assert result.found
    assert is_right(result.best.T_scene_model)
    assert result.raw is not None
    second = st.pose.estimator.SECOND_LOOK
    assert len(set(result.raw.refined.tolist())) == estimator.refine + second

    asked.clear()
    monkeypatch.setattr(st.pose.estimator, "SECOND_LOOK", 0)
    assert not estimator.estimate(scan.cloud, viewpoints=views).found


def test_the_best_raw_poses_before_the_overhang_test_are_refined(  # type: ignore[no-untyped-def]
    objects, heap_scan, monkeypatch
) -> None:
    # The overhang-penalised ranking is turned upside down and no second look
    # or pose by fitness alone is allowed: only the best raw poses by their
    # unpenalised value, refined as well, can find the object.
    scan, estimator, views, is_right = first_heap_object(objects, heap_scan)
    turn_raw_ranking(monkeypatch, estimator, calls=None)
    monkeypatch.setattr(st.pose.estimator, "QUICK_ONLY_REFINEMENTS", 0)
    monkeypatch.setattr(st.pose.estimator, "SECOND_LOOK", 0)
    result = estimator.estimate(scan.cloud, viewpoints=views)
    assert result.found
    assert is_right(result.best.T_scene_model)
    monkeypatch.setattr(st.pose.estimator, "UNPENALISED_REFINEMENTS", 0)
    assert not estimator.estimate(scan.cloud, viewpoints=views).found


def test_rod_variants_batched_are_those_tested_at_once(objects, heap_scan, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    heap, scan = heap_scan
    estimator = st.PoseEstimator(reference_cloud(objects["phillips_screwdriver"], 20000, seed=0))
    views = viewpoints_of(scan.T_world_cameras)
    raw = estimator.estimate(scan.cloud, viewpoints=views, keep_raw=True).raw
    assert raw is not None
    index = _core.SceneIndex(scan.cloud.points, scan.cloud.normals)
    maps = _core.DepthMaps(
        scan.cloud.points, views, 0.002, estimator._tan_half_fov, estimator.stereo_baseline
    )
    poses = raw.poses[raw.ranking[:40]]
    batched = estimator._rod_variants(index, maps, poses)
    monkeypatch.setattr(st.pose.estimator, "ROD_VARIANT_BATCH", 10_000)
    np.testing.assert_array_equal(batched, estimator._rod_variants(index, maps, poses))


def test_a_pose_that_explains_the_scan_but_fits_it_loosely_is_not_found(objects) -> None:  # type: ignore[no-untyped-def]
    # The mug alone: its right pose fits the sampled surface to a fraction of
    # a millimetre. Asked for a tighter fit than any scan gives, the estimator
    # says why it does not report the object.
    model = reference_cloud(objects["mug"], 20000, seed=0)
    scene = reference_cloud(objects["mug"], 20000, seed=7)
    loose = st.PoseEstimator(model).estimate(scene)
    assert loose.found and loose.best.rmse < st.pose.estimator.DEFAULT_MAX_RMSE
    strict = st.PoseEstimator(model, max_rmse=1e-6).estimate(scene)
    assert not strict.found
    assert strict.best.score >= strict.threshold
    assert strict.warning and "residual" in strict.warning


def test_a_smaller_box_is_not_taken_for_part_of_a_bigger_one(objects) -> None:  # type: ignore[no-untyped-def]
    # A sugar box laid in a corner of a cracker box has every visible point
    # explained; the cracker box's faces going on past its edges give it away.
    scene = reference_cloud(objects["cracker_box"], 20000, seed=1)
    estimator = st.PoseEstimator(reference_cloud(objects["sugar_box"], 20000))
    result = estimator.estimate(scene)
    assert not result.found
    assert result.best.overhang > st.pose.estimator.OVERHANG_ALLOWANCE


def test_the_overhang_of_a_slid_pose_reaches_along_the_slide(objects) -> None:  # type: ignore[no-untyped-def]
    # The cracker box lying flat, posed 8 mm short along its length: its faces
    # go on past the posed model's end, and say which way the model should go.
    model = reference_cloud(objects["cracker_box"], 20000, seed=0)
    scene = reference_cloud(objects["cracker_box"], 20000, seed=1)
    long_axis = np.argmax(np.ptp(model.points, axis=0))
    T_right, T_slid = np.eye(4), np.eye(4)
    T_slid[long_axis, 3] = -0.008
    surface = _core.ModelSurface(model.points, model.normals)
    index = _core.SceneIndex(scene.points, scene.normals)
    overhanging, explained, reach = surface.overhang(
        index, np.stack([T_right, T_slid]), 0.002, (0.005, 0.015), 0.0025, 0.95, 0.008
    )
    assert reach.shape == (2, 3)
    assert overhanging[0] == 0 and np.all(reach[0] == 0.0)
    assert overhanging[1] > 0.01 * explained[1]
    assert reach[1][long_axis] > 0.005
    assert np.abs(np.delete(reach[1], long_axis)).max() < 0.002


def test_a_pose_slid_centimetres_along_its_big_face_is_moved_back(objects, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    # The cracker box seen by one camera above its big face, posed 4 cm short
    # along its length: ICP cannot see the slide, and one move by the overhang
    # goes only part of the way (its score stays penalised to nothing), so the
    # moves go on until the faces no longer go on past the model's end.
    from spectele.acquisition.depth_camera import depth_map_pixel

    model = reference_cloud(objects["cracker_box"], 20000, seed=0)
    scene = reference_cloud(objects["cracker_box"], 20000, seed=1)
    estimator = st.PoseEstimator(model)
    extents = np.ptp(model.points, axis=0)
    camera = np.zeros((1, 3))
    camera[0, np.argmin(extents)] = 0.6
    pixel = depth_map_pixel(scene.points, camera, estimator.voxel_size)
    maps = _core.DepthMaps(scene.points, camera, pixel, estimator._tan_half_fov, 0.0)
    index = _core.SceneIndex(scene.points, scene.normals)
    T_slid = np.eye(4)
    T_slid[np.argmax(extents), 3] = -0.04

    def refined() -> st.pose.PoseCandidate:
        (candidate,) = estimator._refine(index, maps, T_slid[None], np.array([0]), np.ones(1))
        return candidate

    back = refined()
    assert np.linalg.norm(back.T_scene_model[:3, 3]) < 0.002
    assert back.score >= estimator.presence_threshold
    assert back.overhang <= st.pose.estimator.OVERHANG_ALLOWANCE
    # Turned by more than allowed on its way (here: at all), it keeps the first move.
    turned = st.pose.estimator._angle_between(back.T_scene_model[None, :3, :3], np.eye(3)[None])
    assert 0 < turned[0] < st.pose.estimator.SLID_TURN
    monkeypatch.setattr(st.pose.estimator, "SLID_TURN", 0.0)
    stopped = refined()
    assert np.linalg.norm(stopped.T_scene_model[:3, 3]) > 0.03
    monkeypatch.setattr(st.pose.estimator, "SLIDE_ROUNDS", 1)
    once = refined()
    assert np.linalg.norm(once.T_scene_model[:3, 3]) > 0.03 and once.score == 0.0


def test_raw_poses_on_a_bigger_face_overhang_at_the_search_resolution(objects) -> None:  # type: ignore[no-untyped-def]
    # Raw poses are a search voxel and a few degrees off; the candidates are
    # ranked on the overhang at that resolution before any is refined. A sugar
    # box whose face lies in the cracker box's big face overhangs there; the
    # sugar box's own raw pose, beside it, does not.
    from spectele.cloud_ops import voxel_downsample

    model = reference_cloud(objects["sugar_box"], 20000, seed=0)
    estimator = st.PoseEstimator(model)
    beside = np.eye(4)
    beside[0, 3] = 0.3
    parts = [
        reference_cloud(objects["cracker_box"], 20000, seed=1),
        reference_cloud(objects["sugar_box"], 20000, seed=2).transformed(beside),
    ]
    points, normals, _ = voxel_downsample(
        np.vstack([p.points for p in parts]),
        estimator.search_voxel,
        normals=np.vstack([p.normals for p in parts]),
    )
    assert normals is not None
    turn = np.radians(3.0)
    T_raw = np.eye(4)
    T_raw[:2, :2] = [[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]]
    T_on_face, T_right = T_raw.copy(), T_raw.copy()
    # The sugar box's +y face in the cracker box's +y face, a few mm off.
    half_gap = 0.5 * (np.ptp(parts[0].points[:, 1]) - np.ptp(model.points[:, 1]))
    T_on_face[:3, 3] = [0.004, half_gap, 0.003]
    T_right[:3, 3] = [0.304, 0.003, 0.0]
    fraction = estimator._quick_overhang(
        _core.SceneIndex(points, normals), np.stack([T_on_face, T_right])
    )
    assert fraction[0] > 0.1
    assert fraction[1] < 0.01


def test_rod_like_models_refine_more_candidates(objects) -> None:  # type: ignore[no-untyped-def]
    from spectele.pose.estimator import DEFAULT_REFINEMENTS, ROD_LIKE_REFINEMENTS

    rod = reference_cloud(objects["phillips_screwdriver"], 5000, seed=0)
    box = reference_cloud(objects["cracker_box"], 5000, seed=0)
    assert st.PoseEstimator(rod).refine == ROD_LIKE_REFINEMENTS > DEFAULT_REFINEMENTS
    assert st.PoseEstimator(box).refine == DEFAULT_REFINEMENTS
    assert st.PoseEstimator(rod, refine=3).refine == 3


def test_a_rod_flipped_end_for_end_and_slid_along_its_axis_is_put_back(objects) -> None:  # type: ignore[no-untyped-def]
    # ICP cannot undo either: every face of a rod runs along its axis. The raw
    # pose's variants flipped and shifted along the axis include one that the
    # quick fitness picks, back within a search voxel of the truth.
    from spectele.acquisition.depth_camera import depth_map_pixel
    from spectele.cloud_ops import voxel_downsample

    model = reference_cloud(objects["phillips_screwdriver"], 20000, seed=0)
    estimator = st.PoseEstimator(model)
    assert estimator._rod is not None
    axis, centre, _ = estimator._rod
    T_true = random_pose(np.random.default_rng(3))
    scene = reference_cloud(objects["phillips_screwdriver"], 20000, seed=1).transformed(T_true)
    points, normals, _ = voxel_downsample(
        scene.points, estimator.search_voxel, normals=scene.normals
    )
    assert normals is not None
    slid = np.eye(4)
    slid[:3, 3] = 0.04 * axis
    flip = st.pose.estimator._half_turn_across(axis, centre)
    T_raw = T_true @ flip @ slid
    # Cameras all around, as the estimator assumes without viewpoints.
    around = estimator._all_around(scene)
    pixel = depth_map_pixel(scene.points, around, estimator.voxel_size)
    maps = _core.DepthMaps(scene.points, around, pixel, estimator._tan_half_fov, 0.0)
    assert add_s(model, T_raw, T_true) > 0.01
    (T_back,) = estimator._rod_variants(_core.SceneIndex(points, normals), maps, T_raw[None])
    assert add_s(model, T_back, T_true) < estimator.search_voxel
    # Boxes have no such variants.
    assert st.PoseEstimator(reference_cloud(objects["cracker_box"], 5000))._rod is None


def test_a_pose_hiding_most_of_the_model_ranks_below_one_that_shows_it() -> None:
    from spectele.pose.estimator import MIN_EXPLAINED_SHARE, PoseCandidate

    def candidate(score: float, share: float) -> PoseCandidate:
        return PoseCandidate(np.eye(4), score, 1.0, 0.001, share)

    hidden = candidate(1.0, 0.3 * MIN_EXPLAINED_SHARE)
    shown = candidate(0.9, 0.35)
    assert shown.rank_key > hidden.rank_key
    # Above the share, the score decides and the share only breaks ties.
    assert candidate(0.95, MIN_EXPLAINED_SHARE).rank_key > shown.rank_key
    assert candidate(0.9, 0.4).rank_key > shown.rank_key


def test_one_camera_view_of_an_isolated_object(objects) -> None:  # type: ignore[no-untyped-def]
    heap = Heap.generate(objects, names=["cracker_box"], seed=2)
    scan = scan_heap(heap.cell, ScanSettings(views=1), seed=2)
    model = reference_cloud(objects["cracker_box"], 20000)
    result = st.PoseEstimator(model).estimate(
        scan.cloud, viewpoints=viewpoints_of(scan.T_world_cameras)
    )
    T_true = heap.poses()["cracker_box"]
    assert result.found
    assert add_s(model, result.best.T_scene_model, T_true) < 0.1 * diameter(objects["cracker_box"])


@pytest.mark.skipif(not YCB.is_dir(), reason="the YCB development meshes are not present")
def test_a_bowl_in_a_heap_seen_by_one_camera_is_found() -> None:
    # The bowl lies tilted among five other YCB objects; its right raw poses
    # start about a centimetre off, and eight coarse ICP steps left them 3-8
    # mm short, where the scene past the posed rim zeroed their score.
    objects = load_object_folder(YCB)
    heap = Heap.generate(objects, count=6, seed=1)
    scan = scan_heap(heap.cell, ScanSettings(views=1), seed=1)
    model = reference_cloud(objects["bowl"], 20000, seed=0)
    result = st.PoseEstimator(model).estimate(
        scan.cloud, viewpoints=viewpoints_of(scan.T_world_cameras), crop_band=scan.crop_band
    )
    assert result.found, result.warning
    T_true = heap.poses()["bowl"]
    assert add_s(model, result.best.T_scene_model, T_true) < 0.1 * diameter(objects["bowl"])


def test_the_surface_in_the_scans_crop_band_is_not_expected_in_it(objects) -> None:  # type: ignore[no-untyped-def]
    # A scan that crops 6 mm above the table drops the bowl's inside bottom,
    # 3.5 mm up: counted as visible, it would be a miss of the right pose.
    heap = Heap.standing(objects, "bowl", seed=1)
    scan = scan_heap(heap.cell, ScanSettings(views=1, table_margin=0.006), seed=1)
    top = heap.cell.table_top_z
    assert scan.crop_band == pytest.approx((top, top + 0.006))
    model = reference_cloud(objects["bowl"], 20000)
    estimator = st.PoseEstimator(model)
    views = viewpoints_of(scan.T_world_cameras)
    blind = estimator.estimate(scan.cloud, viewpoints=views)
    result = estimator.estimate(scan.cloud, viewpoints=views, crop_band=scan.crop_band)
    assert result.found
    assert result.best.score > blind.best.score + 0.05
    T_true = heap.poses()["bowl"]
    assert add_s(model, result.best.T_scene_model, T_true) < 0.1 * diameter(objects["bowl"])
    with pytest.raises(OutOfRangeError, match="crop_band"):
        estimator.estimate(scan.cloud, viewpoints=views, crop_band=(0.1, 0.0))


def test_segment_object_keeps_the_object_and_little_else(objects, heap_scan) -> None:  # type: ignore[no-untyped-def]
    from spectele.cloud_ops import nearest_distances

    heap, scan = heap_scan
    name = heap.names[0]
    model = reference_cloud(objects[name], 20000)
    T = heap.poses()[name]
    segment = st.segment_object(scan.cloud, model, T, margin=0.005)
    surface = model.transformed(T).points
    on_object = nearest_distances(scan.cloud.points, surface) < 0.003
    kept = nearest_distances(segment.points, surface) < 0.003
    assert kept.sum() >= 0.98 * on_object.sum()
    assert kept.mean() > 0.7


def test_bad_input(objects, mustard) -> None:  # type: ignore[no-untyped-def]
    model, estimator = mustard
    with pytest.raises(ShapeError, match="PointCloud"):
        estimator.estimate(model.points)
    tiny = st.PointCloud(
        np.full((10, 3), 0.1) + 1e-4 * np.arange(30).reshape(10, 3), np.tile([0, 0, 1.0], (10, 1))
    )
    with pytest.raises(EmptyInputError, match="voxel"):
        estimator.estimate(tiny)
    with pytest.raises(OutOfRangeError, match="spans"):
        st.PoseEstimator(tiny)
    with pytest.raises(OutOfRangeError, match="stereo_baseline"):
        st.PoseEstimator(model, stereo_baseline=-0.1)
    with pytest.raises(OutOfRangeError, match="max_rmse"):
        st.PoseEstimator(model, max_rmse=0.0)
    with pytest.raises(OutOfRangeError, match="stereo_baseline"):
        _core.DepthMaps(model.points, np.eye(4)[None], 0.01, (0.5, 0.5), float("nan"))
    with pytest.raises(ShapeError):
        st.segment_object(model, model, np.eye(3))
