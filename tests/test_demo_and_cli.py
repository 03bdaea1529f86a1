"""The main job (the spectral demo), the command line and the examples."""

from __future__ import annotations

import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import spectele as st
from spectele import cli, demo, shapes

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.py"))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_demo_recovers_the_pose(seed: int) -> None:
    result = demo.run(seed=seed)
    assert result.rotation_error_deg < 3.0
    assert result.translation_error_mm < 8.0


def test_command_line_demo_prints_the_errors() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "spectele", "demo", "--seed", "3", "--points", "8000"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "rotation error" in out and "translation error" in out


def test_command_line_reports_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["demo", "--bandwidth", "12"]) == 2
    assert "power of two" in capsys.readouterr().err


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_examples_run(
    path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sys, "argv", [str(path)])
    runpy.run_path(str(path), run_name="__main__")
    assert capsys.readouterr().out


def test_shape_samples_lie_on_the_outer_surface() -> None:
    shape = shapes.mustard_bottle()
    cloud = shape.sample(5000, seed=4)
    assert len(cloud) == 5000
    # No sample is strictly inside any solid of the union.
    for solid in shape.solids:
        assert not solid.contains(cloud.points, margin=1e-6).any()
    # Normals point outwards: a step along the normal leaves every solid.
    outside = cloud.points + 1e-4 * cloud.normals
    for solid in shape.solids:
        assert not solid.contains(outside, margin=0.0).any()


def test_point_cloud_validates_and_transforms() -> None:
    cloud = st.PointCloud([[0, 0, 0], [1, 0, 0]], [[0, 0, 2], [1, 0, 0]])
    np.testing.assert_allclose(cloud.normals[0], [0, 0, 1])
    T = np.eye(4)
    T[:3, :3] = st.spectral.euler_zyz_to_matrix(np.pi / 2, 0, 0)
    T[:3, 3] = [0, 0, 1]
    moved = cloud.transformed(T)
    np.testing.assert_allclose(moved.points[1], [0, 1, 1], atol=1e-15)
    np.testing.assert_allclose(moved.normals[1], [0, 1, 0], atol=1e-15)
    with pytest.raises(st.errors.NormalError):
        st.PointCloud([[0, 0, 0]], [[0, 0, 0]])
    with pytest.raises(st.errors.ShapeError):
        st.PointCloud([[0, 0, 0]], [[0, 0, 1], [0, 1, 0]])
    with pytest.raises(st.errors.NonFiniteError):
        st.PointCloud([[np.nan, 0, 0]], [[0, 0, 1]])
    with pytest.raises(st.errors.EmptyInputError):
        st.PointCloud(np.zeros((0, 3)), np.zeros((0, 3)))


def test_native_stub_lists_every_native_name() -> None:
    stub = (Path(st.__file__).parent / "_core.pyi").read_text()
    native = {name for name in dir(st._core) if not name.startswith("_")}
    missing = {
        name for name in native if f"def {name}(" not in stub and f"class {name}" not in stub
    }
    assert not missing, f"_core.pyi lacks {sorted(missing)}"


def test_point_cloud_files_and_meshes(tmp_path: Path) -> None:
    import trimesh

    box = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    cloud = st.PointCloud.from_mesh(box, n_points=500, seed=1)
    assert len(cloud) == 500
    # Outward normals of a box centred at the origin point away from it.
    assert np.all(np.einsum("ij,ij->i", cloud.points, cloud.normals) > 0)
    path = tmp_path / "box.stl"
    box.export(path)
    from_file = st.PointCloud.from_mesh(str(path), n_points=500, seed=1)
    # Every sample lies on the box's surface: on one face, inside the others.
    distance_to_face = np.abs(np.abs(from_file.points) - [0.05, 0.1, 0.15]).min(axis=1)
    assert len(from_file) == 500 and np.all(distance_to_face < 1e-6)
    views = st.PointCloud(cloud.points, cloud.normals, np.arange(500) % 4)
    views.write(tmp_path / "cloud.ply")
    assert st.PointCloud.read(tmp_path / "cloud.ply") == views
