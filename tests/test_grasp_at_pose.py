"""Grasps on an object at an estimated pose: the posed model's surface, the
table cut, the unobserved space, and the command line from scene to grasps."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import spectele as st
import trimesh
from spectele import cli
from spectele.errors import EmptyInputError, FileFormatError, OutOfRangeError, ShapeError
from spectele.grasp import check_grasp, posed_target

BOX = (0.04, 0.055, 0.10)


def turned_about_z(angle: float, shift: tuple[float, float, float]) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = shift
    return T


@pytest.fixture(scope="module")
def standing_box() -> tuple[st.PointCloud, np.ndarray, st.PointCloud]:
    """A box model (its own frame, bottom at z = 0), its pose standing on a
    table at z = 0, and a one-sided scan of it: the faces seen from +x and above."""
    mesh = trimesh.creation.box(extents=BOX)
    mesh.apply_translation((0.0, 0.0, BOX[2] / 2))
    model = st.PointCloud.from_mesh(mesh, n_points=6000, seed=0)
    T = turned_about_z(0.4, (0.3, -0.1, 0.0))
    posed = model.transformed(T)
    view = np.array([1.0, 0.0, 1.0]) / np.sqrt(2.0)
    seen = posed.normals @ view > 0.2
    scan = st.PointCloud(posed.points[seen], posed.normals[seen])
    return model, T, scan


def test_the_target_is_the_posed_surface_above_the_table(
    standing_box: tuple[st.PointCloud, np.ndarray, st.PointCloud],
) -> None:
    model, T, scan = standing_box
    target = posed_target(scan, model, T, table_height=0.0, table_margin=0.003)
    expected = model.transformed(T)
    keep = expected.points[:, 2] > 0.003
    assert np.allclose(target.surface.points, expected.points[keep])
    assert np.allclose(target.surface.normals, expected.normals[keep])
    # The bottom face (at the table) is dropped, the rest kept.
    assert 0 < keep.sum() < len(model) and target.surface.points[:, 2].min() > 0.003
    assert target.occluded is None
    # Without a table nothing is cut.
    assert len(posed_target(scan, model, T).surface) == len(model)


def test_the_posed_model_has_the_sides_the_scan_lacks(
    standing_box: tuple[st.PointCloud, np.ndarray, st.PointCloud],
) -> None:
    model, T, scan = standing_box
    grasps = st.plan_grasps_at_pose(scan, model, T, table_height=0.0)
    assert len(grasps) > 10
    # The widths are the box's, across faces the scan saw only one of.
    assert np.all(
        np.isclose(grasps.widths, 0.04, atol=0.003) | np.isclose(grasps.widths, 0.055, atol=0.003)
    )
    # Every contact lies on the posed box.
    local = (grasps.contacts.reshape(-1, 3) - T[:3, 3]) @ T[:3, :3]
    half = np.array([BOX[0], BOX[1], 0.0]) / 2
    assert np.all(np.abs(local[:, :2]) <= half[:2] + 0.003)
    assert np.all((local[:, 2] >= -0.003) & (local[:, 2] <= BOX[2] + 0.003))
    # Against the scan alone (one side of each pair of faces) there is nothing to pinch.
    assert len(st.plan_grasps(scan, scene=scan, table_height=0.0)) < len(grasps) / 10


def test_bad_posed_targets_are_refused(
    standing_box: tuple[st.PointCloud, np.ndarray, st.PointCloud],
) -> None:
    model, T, scan = standing_box
    with pytest.raises(ShapeError, match="4, 4"):
        posed_target(scan, model, T[:3])
    with pytest.raises(ShapeError, match="model"):
        posed_target(scan, model.points, T)  # type: ignore[arg-type]
    sunk = T.copy()
    sunk[2, 3] = -0.5
    with pytest.raises(EmptyInputError, match="under"):
        posed_target(scan, model, sunk, table_height=0.0)
    with pytest.raises(OutOfRangeError, match="table_margin"):
        posed_target(scan, model, T, table_height=0.0, table_margin=-1.0)


def test_command_line_from_a_scene_to_grasps_on_a_found_object(tmp_path: Path) -> None:
    scene_dir, pose_dir, grasp_dir = tmp_path / "scene", tmp_path / "pose", tmp_path / "grasps"
    assert cli.main(["scene", "--seed", "3", "--objects", "6", "--out", str(scene_dir)]) == 0
    truth_file = str(scene_dir / "ground_truth.json")
    scene_file = str(scene_dir / "cloud.ply")
    args = ["pose", "--scene", scene_file, "--model", "mug", "--truth", truth_file]
    assert cli.main([*args, "--out", str(pose_dir)]) == 0
    assert json.loads((pose_dir / "pose.json").read_text())["found"]
    args = ["grasps", "--pose", str(pose_dir / "pose.json"), "--model", "mug"]
    args += ["--scene", scene_file, "--truth", truth_file, "--out", str(grasp_dir)]
    assert cli.main(args) == 0
    grasps = st.GraspSet.load(grasp_dir / "grasps.npz")
    assert len(grasps) > 0 and (grasp_dir / "grasps.png").stat().st_size > 10_000
    # The table height came from the scene's truth: no grasp reaches into it,
    # and none meets the scanned scene.
    scene = st.PointCloud.read(scene_file)
    for k in range(min(20, len(grasps))):
        report = check_grasp(scene, grasps.poses[k], float(grasps.widths[k]), table_height=0.0)
        assert not any(report.values()), (k, report)


def test_command_line_grasps_need_one_object(tmp_path: Path) -> None:
    not_json = tmp_path / "pose.json"
    not_json.write_text("not json")
    cloud = tmp_path / "scene.ply"
    st.PointCloud(np.random.default_rng(0).random((50, 3)), np.tile([0, 0, 1.0], (50, 1))).write(
        cloud
    )
    assert cli.main(["grasps", "--scene", str(cloud)]) == 2
    assert cli.main(["grasps", "--pose", str(not_json), "--scene", str(cloud)]) == 2
    with pytest.raises(FileFormatError, match="not a pose.json"):
        cli._grasps(
            cli.build_parser().parse_args(
                ["grasps", "--pose", str(not_json), "--model", "mug", "--scene", str(cloud)]
            )
        )
