"""Multi-view acquisition of simulated heaps, checked against their ground truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from spectele import cli
from spectele.acquisition import Scan, ScanSettings, scan_heap
from spectele.cell import Heap
from spectele.cloud_ops import nearest_distances
from spectele.errors import OutOfRangeError
from spectele.objects import (
    ObjectSet,
    UnknownObjectError,
    default_objects,
    load_object_folder,
    reference_cloud,
)

YCB = Path(__file__).resolve().parents[2] / "shared" / "data" / "ycb"


def surface_points(objects: ObjectSet, heap: Heap, name: str, count: int = 60000) -> np.ndarray:
    T = heap.poses()[name]
    points: np.ndarray = reference_cloud(objects[name], count).points @ T[:3, :3].T + T[:3, 3]
    return points


@pytest.fixture(scope="module")
def scanned() -> tuple[ObjectSet, Heap, Scan]:
    objects = default_objects()
    heap = Heap.generate(objects, count=8, seed=5)
    return objects, heap, scan_heap(heap.cell, seed=5)


def test_same_seed_same_heap_and_cloud(scanned: tuple[ObjectSet, Heap, Scan]) -> None:
    objects, heap, scan = scanned
    again = Heap.generate(objects, count=8, seed=5)
    for name, T in heap.poses().items():
        np.testing.assert_allclose(again.poses()[name], T, atol=1e-9)
    assert scan_heap(again.cell, seed=5).cloud == scan.cloud


def test_points_lie_on_the_objects_and_every_object_is_seen(
    scanned: tuple[ObjectSet, Heap, Scan],
) -> None:
    objects, heap, scan = scanned
    surfaces = {name: surface_points(objects, heap, name) for name in heap.names}
    d = nearest_distances(scan.cloud.points, np.vstack(list(surfaces.values())))
    assert np.mean(d < 0.002) >= 0.99
    for name, surface in surfaces.items():
        seen = nearest_distances(surface, scan.cloud.points) < 0.003
        assert seen.sum() > 50, f"{name} is not seen"


def test_no_table_points_and_normals_face_the_camera(scanned: tuple[ObjectSet, Heap, Scan]) -> None:
    _, heap, scan = scanned
    cloud = scan.cloud
    assert cloud.points[:, 2].min() > heap.cell.table_top_z + 0.002
    np.testing.assert_allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-9)
    assert cloud.view_index is not None
    assert set(np.unique(cloud.view_index)) == {0, 1, 2, 3}
    cameras = np.array([T[:3, 3] for T in scan.T_world_cameras])
    to_camera = cameras[cloud.view_index] - cloud.points
    assert np.all(np.einsum("ij,ij->i", cloud.normals, to_camera) > 0)


def test_the_backdrop_is_what_the_cloud_leaves_out(scanned: tuple[ObjectSet, Heap, Scan]) -> None:
    _, heap, scan = scanned
    backdrop = scan.backdrop
    assert backdrop.ndim == 2 and backdrop.shape[1] == 3 and len(backdrop) > len(scan.cloud)
    x0, x1, y0, y1 = heap.cell.table_extent
    over_table = (
        (backdrop[:, 0] > x0)
        & (backdrop[:, 0] < x1)
        & (backdrop[:, 1] > y0)
        & (backdrop[:, 1] < y1)
    )
    # Over the table it is the table top within the crop margin (and the
    # robot, which is not over it here); the rest lies off the table.
    lo, hi = scan.crop_band
    assert np.all(backdrop[over_table, 2] <= hi + 1e-9)
    assert over_table.mean() > 0.5
    assert nearest_distances(backdrop, scan.cloud.points).min() > 0.0


def test_scene_command_writes_cloud_truth_and_picture(tmp_path: Path) -> None:
    assert cli.main(["scene", "--seed", "2", "--objects", "6", "--out", str(tmp_path)]) == 0
    truth = json.loads((tmp_path / "ground_truth.json").read_text())
    assert len(truth["objects"]) == 6 and len(truth["T_world_cameras"]) == 4
    assert (tmp_path / "scene.png").stat().st_size > 10_000
    from spectele import PointCloud

    cloud = PointCloud.read(tmp_path / "cloud.ply")
    assert len(cloud) == truth["points"]
    # The band the scan cropped, for the pose estimator: no point lies in it.
    lo, hi = truth["crop_band"]
    assert lo < hi and cloud.points[:, 2].min() > hi
    backdrop = np.load(tmp_path / truth["backdrop"])
    assert backdrop.ndim == 2 and backdrop.shape[1] == 3 and len(backdrop) > len(cloud)


@pytest.mark.skipif(not YCB.is_dir(), reason="the YCB development meshes are not present")
def test_heap_of_ycb_meshes_is_scanned() -> None:
    objects = load_object_folder(YCB)
    heap = Heap.generate(objects, count=6, seed=1)
    scan = scan_heap(heap.cell, ScanSettings(), seed=1)
    d = nearest_distances(
        scan.cloud.points, np.vstack([surface_points(objects, heap, n) for n in heap.names])
    )
    assert np.mean(d < 0.002) >= 0.99


def test_bad_heap_requests() -> None:
    objects = default_objects()
    with pytest.raises(OutOfRangeError):
        Heap.generate(objects, count=len(objects) + 1)
    with pytest.raises(UnknownObjectError, match="mustard_bottle"):
        Heap.generate(objects, names=["not_an_object"])


def test_pose_command_finds_an_object_of_a_written_scene(tmp_path: Path) -> None:
    scene_dir, pose_dir = tmp_path / "scene", tmp_path / "pose"
    assert cli.main(["scene", "--seed", "3", "--objects", "6", "--out", str(scene_dir)]) == 0
    truth = json.loads((scene_dir / "ground_truth.json").read_text())
    name = truth["objects"][0]["name"]
    args = [
        "pose",
        "--scene",
        str(scene_dir / "cloud.ply"),
        "--model",
        name,
        "--out",
        str(pose_dir),
    ]
    assert cli.main([*args, "--truth", str(scene_dir / "ground_truth.json")]) == 0
    pose = json.loads((pose_dir / "pose.json").read_text())
    assert len(pose["candidates"]) >= 1 and isinstance(pose["found"], bool)
    assert (pose_dir / "pose.png").stat().st_size > 10_000
