"""SpectGRASP grasp planning: analytic shapes, collisions, determinism, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import spectele as st
import trimesh
from spectele import _core, cli
from spectele.errors import EmptyInputError, NormalError, OutOfRangeError
from spectele.grasp import check_grasp
from spectele.objects import default_objects, reference_cloud

YCB = Path(__file__).resolve().parents[2] / "shared" / "data" / "ycb"
BOX = (0.04, 0.055, 0.10)


def box_cloud(
    extents: tuple[float, float, float],
    centre: tuple[float, float, float] = (0.0, 0.0, 0.0),
    n: int = 6000,
    seed: int = 0,
) -> st.PointCloud:
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation(centre)
    return st.PointCloud.from_mesh(mesh, n_points=n, seed=seed)


@pytest.fixture(scope="module")
def box_grasps() -> tuple[st.PointCloud, st.GraspSet]:
    cloud = box_cloud(BOX)
    return cloud, st.plan_grasps(cloud)


def test_a_box_is_grasped_across_opposite_faces(
    box_grasps: tuple[st.PointCloud, st.GraspSet],
) -> None:
    _, grasps = box_grasps
    assert len(grasps) > 100
    n = grasps.normals
    # Outward normals of the two contacts oppose each other along the closing axis.
    closing = grasps.poses[:, :3, 1]
    assert np.all(np.einsum("ij,ij->i", n[:, 0], closing) > 0.85)
    assert np.all(np.einsum("ij,ij->i", n[:, 1], closing) < -0.85)
    # Only the 0.04 and 0.055 faces fit between the jaws (0.10 does not).
    assert np.all(
        np.isclose(grasps.widths, 0.04, atol=0.003) | np.isclose(grasps.widths, 0.055, atol=0.003)
    )
    assert (
        np.isclose(grasps.widths, 0.04, atol=0.003).any()
        and np.isclose(grasps.widths, 0.055, atol=0.003).any()
    )
    # Contacts lie on the faces, opposite each other.
    gap = grasps.contacts[:, 0] - grasps.contacts[:, 1]
    assert np.allclose(np.linalg.norm(gap, axis=1), grasps.widths, atol=0.004)


def test_flat_patches_outrank_edges(box_grasps: tuple[st.PointCloud, st.GraspSet]) -> None:
    _, grasps = box_grasps
    half = np.array(BOX) / 2
    # Distance of each contact to the nearest edge of its face.
    c = np.abs(grasps.contacts)
    on_face = np.argmax(c / half, axis=2)
    margins = np.where(np.arange(3)[None, None, :] == on_face[..., None], np.inf, half - c).min(
        axis=2
    )
    worst = margins.min(axis=1)
    flat = grasps.scores[worst > 0.012]
    edge = grasps.scores[worst < 0.003]
    assert len(flat) and len(edge)
    assert flat.mean() > edge.mean() + 0.2
    assert grasps.scores[0] > 0.9 and np.all(np.diff(grasps.scores) <= 0)


def test_scores_and_widths_within_range(box_grasps: tuple[st.PointCloud, st.GraspSet]) -> None:
    _, grasps = box_grasps
    g = st.ParallelJawGripper.pg70()
    assert np.all((grasps.scores >= 0) & (grasps.scores <= 1))
    assert np.all((grasps.widths >= g.min_opening) & (grasps.widths <= g.max_opening))
    R = grasps.poses[:, :3, :3]
    assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(R), 1.0)


def test_no_returned_grasp_collides_with_the_scene() -> None:
    obj = box_cloud(BOX, centre=(0.0, 0.0, 0.05))
    other = box_cloud((0.05, 0.05, 0.12), centre=(0.0, 0.075, 0.06), seed=1)
    scene = st.PointCloud(
        np.vstack([obj.points, other.points]), np.vstack([obj.normals, other.normals])
    )
    alone = st.plan_grasps(obj, table_height=0.0)
    grasps = st.plan_grasps(obj, scene=scene, table_height=0.0)
    assert 0 < len(grasps) < len(alone)
    for i in range(0, len(grasps), max(1, len(grasps) // 150)):
        hit = check_grasp(scene, grasps.poses[i], grasps.widths[i], table_height=0.0)
        assert not any(hit.values()), (i, hit)
    # Some grasps of the object alone do hit the neighbour: the check is not vacuous.
    hits = [
        any(check_grasp(scene, alone.poses[i], alone.widths[i], table_height=0.0).values())
        for i in range(0, len(alone), max(1, len(alone) // 150))
    ]
    assert any(hits)


def test_a_region_the_scan_sees_from_one_side_is_grasped_and_cleared() -> None:
    # A scan from above shows the box's top and its +x side only; the region
    # (the whole box, as from a model at its estimated pose) has the far sides.
    obj = box_cloud(BOX, centre=(0.0, 0.0, 0.05))
    seen = (obj.normals[:, 2] > 0.5) | (obj.normals[:, 0] > 0.5)
    scan = st.PointCloud(obj.points[seen], obj.normals[seen])
    grasps = st.plan_grasps(obj, scene=scan, table_height=0.0)
    assert len(grasps) > 0
    # Across the far faces too, and none of them cuts into the unseen sides.
    assert (np.abs(grasps.poses[:, 1, 1]) > 0.9).any()
    for i in range(0, len(grasps), max(1, len(grasps) // 150)):
        hit = check_grasp(obj, grasps.poses[i], grasps.widths[i], table_height=0.0)
        assert not any(hit.values()), (i, hit)


def test_same_input_same_grasps(box_grasps: tuple[st.PointCloud, st.GraspSet]) -> None:
    cloud, grasps = box_grasps
    again = st.plan_grasps(cloud)
    assert np.array_equal(grasps.poses, again.poses)
    assert np.array_equal(grasps.scores, again.scores)
    assert np.array_equal(grasps.contacts, again.contacts)


def test_npz_round_trip_and_top(
    tmp_path: Path, box_grasps: tuple[st.PointCloud, st.GraspSet]
) -> None:
    _, grasps = box_grasps
    grasps.save(tmp_path / "g.npz")
    loaded = st.GraspSet.load(tmp_path / "g.npz")
    assert len(loaded) == len(grasps) and loaded.stats == grasps.stats
    assert np.array_equal(loaded.poses, grasps.poses)
    assert np.array_equal(loaded.normals, grasps.normals)
    top = grasps.top(10)
    assert len(top) == 10 and np.array_equal(top.scores, grasps.scores[:10])
    made = st.GraspSet.from_arrays(grasps.poses[:5][::-1], grasps.scores[:5][::-1])
    assert np.array_equal(made.scores, grasps.scores[:5]) and np.isnan(made.widths).all()


def test_an_object_wider_than_any_opening_gives_an_empty_set_with_a_reason() -> None:
    grasps = st.plan_grasps(box_cloud((0.2, 0.2, 0.2), n=4000))
    assert len(grasps) == 0
    assert grasps.reason is not None and "wider than the gripper" in grasps.reason


def test_a_tuna_can_on_edge_is_pinched_across_its_flat_ends() -> None:
    # The default set's tuna can (85 mm across, 33 mm tall) stood on edge on
    # the table: its side wall is wider than the jaws open, its two flat ends
    # are the only pair they can pinch.
    can = reference_cloud(default_objects()["tuna_fish_can"], 6000, seed=0)
    T = np.eye(4)
    T[:3, :3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]  # model z to world -y
    T[:3, 3] = [0.0, 0.0165, 0.0425]
    posed = can.transformed(T)
    above = posed.points[:, 2] > 0.003
    standing = st.PointCloud(posed.points[above], posed.normals[above])
    grasps = st.plan_grasps(standing, table_height=0.0)
    assert len(grasps) > 0, grasps.reason
    closing = grasps.poses[:, :3, 1]
    assert np.all(np.abs(closing[:, 1]) > 0.95)
    assert np.all(np.abs(grasps.widths - 0.033) < 0.003)


def test_an_object_nearly_as_wide_as_the_opening_gets_the_least_margin() -> None:
    # 64 mm across, 100 mm the other way: only 3 mm of the 70 mm opening is
    # left on each side, less than the 10 mm pre-grasp margin.
    cloud = box_cloud((0.064, 0.10, 0.10), centre=(0.0, 0.0, 0.05), n=6000)
    above = cloud.points[:, 2] > 0.003
    standing = st.PointCloud(cloud.points[above], cloud.normals[above])
    grasps = st.plan_grasps(standing, table_height=0.0)
    assert len(grasps) > 0
    assert np.all(np.abs(grasps.widths - 0.064) < 0.001)
    pose = grasps.poses[0]
    assert not any(check_grasp(standing, pose, float(grasps.widths[0]), table_height=0.0).values())
    roomy = st.plan_grasps(standing, table_height=0.0, min_pregrasp_margin=0.004)
    assert len(roomy) == 0 and roomy.reason is not None and "0.062" in roomy.reason
    with pytest.raises(OutOfRangeError, match="min_pregrasp_margin"):
        st.plan_grasps(standing, min_pregrasp_margin=0.02)


def test_grasps_touching_what_the_scan_saw_rank_first() -> None:
    # The model of a box, of which the scan saw only the two 55 mm faces
    # (normals along y): grasps across those rest on the scan, grasps across
    # the 40 mm faces on the model's pose alone.
    model = box_cloud(BOX, n=4000)
    seen_faces = np.abs(model.normals[:, 1]) > 0.9
    scan = st.PointCloud(model.points[seen_faces], model.normals[seen_faces])

    def touches_scan(grasps: st.GraspSet) -> np.ndarray:
        d = _core.nearest_distances(grasps.contacts.reshape(-1, 3), scan.points)
        return np.asarray((d.reshape(-1, 2) < 0.004).any(axis=1))

    ranked = st.plan_grasps(model, scene=scan)
    by_score = st.plan_grasps(model, scene=scan, seen_contact=None)
    seen, plain = touches_scan(ranked), touches_scan(by_score)
    assert 0 < seen.sum() < len(seen)
    # First every grasp on the scan, then the rest, each part best first.
    assert not seen[int(seen.sum()) :].any()
    assert np.all(np.diff(ranked.scores[seen]) <= 0)
    assert np.all(np.diff(ranked.scores[~seen]) <= 0)
    assert ranked.stats["seen_contact"] == int(seen.sum())
    # By score alone the two kinds interleave; the set is the same.
    assert plain[int(plain.sum()) :].any()
    assert len(by_score) == len(ranked)
    with pytest.raises(OutOfRangeError, match="seen_contact"):
        st.plan_grasps(model, scene=scan, seen_contact=-0.001)


def test_bad_input_raises_clear_errors() -> None:
    cloud = box_cloud(BOX, n=500)
    with pytest.raises(NormalError, match="normals"):
        st.plan_grasps(cloud.points)  # type: ignore[arg-type]
    with pytest.raises(EmptyInputError):
        _core.plan_grasps(
            np.zeros((0, 3)), np.zeros((0, 3)), None, st.ParallelJawGripper().as_tuple()
        )
    with pytest.raises(OutOfRangeError, match="friction"):
        st.plan_grasps(cloud, friction=0.0)
    with pytest.raises(OutOfRangeError):
        st.ParallelJawGripper(max_opening=-0.01)
    with pytest.raises(OutOfRangeError, match="unknown planner options"):
        st.plan_grasps(cloud, slide_stpe=0.01)
    with pytest.raises(st.errors.BandwidthError):
        st.plan_grasps(cloud, bandwidth=12)


def test_a_smaller_gripper_cannot_take_the_wide_face(
    box_grasps: tuple[st.PointCloud, st.GraspSet],
) -> None:
    cloud, _ = box_grasps
    small = st.ParallelJawGripper(max_opening=0.052, palm_size=(0.06, 0.08, 0.05))
    grasps = st.plan_grasps(cloud, gripper=small)
    assert len(grasps) > 0 and np.all(grasps.widths < 0.05)


def test_cli_writes_grasps_and_picture(tmp_path: Path) -> None:
    box_cloud(BOX, n=3000).write(tmp_path / "box.ply")
    code = cli.main(["grasps", "--cloud", str(tmp_path / "box.ply"), "--out", str(tmp_path)])
    assert code == 0
    assert (tmp_path / "grasps.png").stat().st_size > 10000
    assert len(st.GraspSet.load(tmp_path / "grasps.npz")) > 0


@pytest.mark.skipif(not YCB.exists(), reason="YCB meshes (../shared/data/ycb) not present")
def test_ycb_mug_has_grasps_on_its_body_or_handle() -> None:
    mesh = trimesh.load(YCB / "025_mug" / "mesh.ply", force="mesh")
    cloud = st.PointCloud.from_mesh(mesh, n_points=12000, seed=0)
    grasps = st.plan_grasps(cloud)
    assert len(grasps) > 0
    assert np.all(grasps.widths <= 0.07)


def test_reachability_keeps_what_the_arm_reaches() -> None:
    from spectele.cell import Cell, solve_ik
    from spectele.grasp import keep_reachable

    obj = box_cloud(BOX, centre=(0.1, 0.0, 0.05), n=3000)
    grasps = st.plan_grasps(obj, table_height=0.0)
    cell = Cell()
    kept = keep_reachable(grasps, cell, limit=3)
    assert len(kept) == 3
    for T in kept.poses:
        pre = T.copy()
        pre[:3, 3] -= 0.10 * T[:3, 2]
        for target in (pre, T):
            q = solve_ik(cell, target, frame="tcp")
            assert np.all(np.abs(q) <= cell.robot.upper + 1e-9)
    # The same grasps moved 3 m away are out of reach.
    far = grasps.top(5).poses.copy()
    far[:, 0, 3] += 3.0
    moved = st.GraspSet.from_arrays(far, grasps.scores[:5], grasps.widths[:5])
    none = keep_reachable(moved, cell, limit=1)
    assert len(none) == 0 and none.reason is not None and "reachable" in none.reason
