"""Object models: the default YCB set, loading folders of meshes, reference clouds."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

import manifold3d as mf
import numpy as np
import pytest
import trimesh
from spectele.errors import SpecteleError
from spectele.objects import (
    ObjectModel,
    UnknownObjectError,
    default_objects,
    diameter,
    load_object_folder,
    reference_cloud,
)
from spectele.objects.default_set import YCB_SPECS
from spectele.objects.folder import NotWatertightError, ObjectFolderError

YCB_FOLDER = Path(__file__).resolve().parents[2] / "shared" / "data" / "ycb"

DEFAULT_NAMES = [
    "cracker_box",
    "sugar_box",
    "tomato_soup_can",
    "mustard_bottle",
    "tuna_fish_can",
    "potted_meat_can",
    "pitcher_base",
    "bleach_cleanser",
    "bowl",
    "mug",
    "phillips_screwdriver",
]
DEFAULT_IDS = [3, 4, 5, 6, 7, 10, 19, 21, 24, 25, 43]


def winding_inside(
    vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, chunk: int = 256
) -> np.ndarray:
    """Generalised winding number > 1/2: inside a closed mesh (no ray tree needed)."""
    tri = vertices[faces]
    inside = np.empty(len(points), dtype=bool)
    for s in range(0, len(points), chunk):
        a = tri[None, :, 0] - points[s : s + chunk, None]
        b = tri[None, :, 1] - points[s : s + chunk, None]
        c = tri[None, :, 2] - points[s : s + chunk, None]
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        det = np.einsum("ijk,ijk->ij", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("ijk,ijk->ij", a, b) * lc
            + np.einsum("ijk,ijk->ij", b, c) * la
            + np.einsum("ijk,ijk->ij", c, a) * lb
        )
        w = np.arctan2(det, den).sum(axis=1) / (2 * np.pi)
        inside[s : s + chunk] = w > 0.5
    return inside


def inside_convex(
    vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, tol: float = 1e-9
) -> np.ndarray:
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1)
    keep = length > 1e-15  # zero-area faces have no plane
    tri, n = tri[keep], n[keep] / length[keep, None]
    d = np.einsum("ij,ij->i", n, tri[:, 0])
    inside: np.ndarray = np.all(points @ n.T <= d + tol, axis=1)
    return inside


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    t = vertices[faces]
    return float(np.einsum("ij,ij->", t[:, 0], np.cross(t[:, 1], t[:, 2]))) / 6.0


def as_trimesh(obj: ObjectModel) -> trimesh.Trimesh:
    return trimesh.Trimesh(obj.vertices, obj.faces, process=False)


# ---------------------------------------------------------------- default set


def test_default_names_and_ids_are_stable() -> None:
    objs = default_objects()
    assert list(objs) == DEFAULT_NAMES
    assert [objs[n].id for n in objs] == DEFAULT_IDS
    assert objs.by_id(25).name == "mug"
    assert default_objects() is objs  # cached


def test_default_set_builds_fast() -> None:
    default_objects.cache_clear()
    start = time.perf_counter()
    default_objects()
    assert time.perf_counter() - start < 1.0


@pytest.mark.parametrize("name", DEFAULT_NAMES)
def test_default_object_is_a_watertight_solid_with_ycb_size(name: str) -> None:
    obj = default_objects()[name]
    mesh = as_trimesh(obj)
    assert obj.vertices.dtype == np.float64 and obj.faces.dtype == np.int64
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
    assert obj.mass == pytest.approx(YCB_SPECS[name].mass_kg) and obj.mass > 0
    np.testing.assert_allclose(mesh.extents * 1000, YCB_SPECS[name].extents_mm, atol=5.0)
    lo = obj.vertices.min(axis=0)
    assert lo[2] == pytest.approx(0.0, abs=1e-12)  # resting on z = 0
    # The origin is under the object: inside its footprint's bounding box.
    hi = obj.vertices.max(axis=0)
    assert np.all(lo[:2] < 0) and np.all(hi[:2] > 0)


@pytest.mark.parametrize("name", DEFAULT_NAMES)
def test_default_pieces_are_convex_and_cover_the_mesh(name: str) -> None:
    obj = default_objects()[name]
    assert obj.convex_pieces
    for v, f in obj.convex_pieces:
        assert inside_convex(v, f, v, tol=1e-9).all()  # every vertex under every face
        hull = mf.Manifold.hull_points(v)
        assert signed_volume(v, f) == pytest.approx(hull.volume(), rel=1e-9)
    cloud = reference_cloud(obj, 3000, seed=1)
    inner = cloud.points - 1e-3 * cloud.normals
    covered = np.zeros(len(inner), dtype=bool)
    for v, f in obj.convex_pieces:
        covered |= inside_convex(v, f, inner)
    assert covered.mean() >= 0.9


def test_hollow_objects_are_open_topped() -> None:
    for name, depth in (("bowl", 0.04), ("mug", 0.07), ("pitcher_base", 0.2)):
        obj = default_objects()[name]
        top = obj.vertices[:, 2].max()
        # A point on the axis just below the rim is in the cavity, not in the solid.
        probe = np.array([[0.0, 0.0, top - 0.005], [0.0, 0.0, top - depth]])
        assert not winding_inside(obj.vertices, obj.faces, probe).any(), name


def test_unknown_name_lists_valid_names() -> None:
    with pytest.raises(UnknownObjectError) as info:
        default_objects()["banana"]
    message = str(info.value)
    assert "banana" in message
    for name in DEFAULT_NAMES:
        assert name in message
    assert isinstance(info.value, KeyError) and isinstance(info.value, SpecteleError)


# ---------------------------------------------------------------- sampling


def test_reference_cloud_is_deterministic_per_seed() -> None:
    obj = default_objects()["mustard_bottle"]
    a, b = reference_cloud(obj, 5000, seed=3), reference_cloud(obj, 5000, seed=3)
    assert a == b and len(a) == 5000
    assert not np.array_equal(a.points, reference_cloud(obj, 5000, seed=4).points)


@pytest.mark.parametrize("name", DEFAULT_NAMES)
def test_reference_normals_are_unit_and_outward(name: str) -> None:
    obj = default_objects()[name]
    cloud = reference_cloud(obj, 600, seed=0)
    np.testing.assert_allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-12)
    outside = cloud.points + 1e-3 * cloud.normals
    inside = cloud.points - 1e-3 * cloud.normals
    # Points within 1 mm of a concave crease (handle joints) may land in another part.
    assert winding_inside(obj.vertices, obj.faces, outside).mean() <= 0.01
    assert winding_inside(obj.vertices, obj.faces, inside).mean() >= 0.99
    # Points lie on the surface: within the bounding box.
    assert np.all(cloud.points >= obj.vertices.min(axis=0) - 1e-12)
    assert np.all(cloud.points <= obj.vertices.max(axis=0) + 1e-12)


def test_reference_cloud_rejects_bad_counts() -> None:
    obj = default_objects()["bowl"]
    for bad in (0, -5, 2.5, True):
        with pytest.raises(ValueError, match="n_points"):
            reference_cloud(obj, bad)  # type: ignore[arg-type]


def test_diameter_of_box_is_its_space_diagonal() -> None:
    obj = default_objects()["cracker_box"]
    assert diameter(obj) == pytest.approx(np.linalg.norm([0.158, 0.060, 0.210]), rel=1e-9)


# ---------------------------------------------------------------- folders


@pytest.mark.skipif(not YCB_FOLDER.is_dir(), reason="shared YCB data not present")
def test_ycb_folder_loads_with_masses() -> None:
    objs = load_object_folder(YCB_FOLDER)
    masses = json.loads((YCB_FOLDER / "objects.json").read_text())
    assert len(objs) == 7
    assert list(objs) == [
        "mustard_bottle",
        "potted_meat_can",
        "pitcher_base",
        "bleach_cleanser",
        "bowl",
        "mug",
        "phillips_screwdriver",
    ]
    for folder, entry in masses.items():
        obj = objs[folder.split("_", 1)[1]]
        assert obj.id == int(folder.split("_", 1)[0])
        assert obj.mass == pytest.approx(entry["mass"])
        mesh = as_trimesh(obj)
        assert mesh.is_watertight and mesh.volume > 0
        assert len(obj.convex_pieces) > 10
        for v, f in obj.convex_pieces:
            assert inside_convex(v, f, v, tol=1e-9).all()
        assert 0.1 < diameter(obj) < 0.3


def _write_mesh(folder: Path, mesh: trimesh.Trimesh, name: str = "mesh.ply") -> None:
    folder.mkdir(parents=True, exist_ok=True)
    mesh.export(folder / name)


def _l_shape() -> trimesh.Trimesh:
    a = mf.Manifold.cube((0.1, 0.02, 0.02))
    b = mf.Manifold.cube((0.02, 0.02, 0.08))
    m = (a + b).to_mesh64()
    return trimesh.Trimesh(np.asarray(m.vert_properties)[:, :3], np.asarray(m.tri_verts))


def test_folder_without_collision_gets_a_coacd_decomposition(tmp_path: Path) -> None:
    _write_mesh(tmp_path / "widget", _l_shape(), "widget.stl")
    _write_mesh(tmp_path / "012_cube", trimesh.creation.box((0.05, 0.05, 0.05)))
    objs = load_object_folder(tmp_path)
    assert list(objs) == ["cube", "widget"]
    assert objs["cube"].id == 12 and objs["widget"].id == 13  # after the largest number
    widget = objs["widget"]
    assert len(widget.convex_pieces) >= 2  # an L is not convex
    volume = 0.1 * 0.02 * 0.02 + 0.02 * 0.02 * 0.06
    assert widget.mass == pytest.approx(500.0 * volume, rel=1e-6)  # default density
    cloud = reference_cloud(widget, 2000)
    inner = cloud.points - 1e-3 * cloud.normals
    covered = np.zeros(len(inner), dtype=bool)
    for v, f in widget.convex_pieces:
        covered |= inside_convex(v, f, inner, tol=1e-6)
    assert covered.mean() >= 0.9


def test_collision_file_is_split_into_pieces(tmp_path: Path) -> None:
    pieces = [
        trimesh.creation.box((0.02, 0.02, 0.02)).apply_translation((x, 0.0, 0.0))
        for x in (0.0, 0.02, 0.05)  # the first two touch along a face
    ]
    _write_mesh(tmp_path / "1_thing", trimesh.creation.box((0.07, 0.02, 0.02)))
    merged = trimesh.util.concatenate(pieces)
    merged.export(tmp_path / "1_thing" / "collision.stl")  # type: ignore[no-untyped-call]
    obj = load_object_folder(tmp_path)["thing"]
    assert len(obj.convex_pieces) == 3


@pytest.mark.parametrize(
    ("make", "error", "match"),
    [
        (lambda p: p / "nowhere", ObjectFolderError, "does not exist"),
        (lambda p: (p / "file.txt").write_text("x") and p / "file.txt", ObjectFolderError, "not a"),
        (lambda p: p, ObjectFolderError, "no object subfolders"),
        (lambda p: (p / "3_empty").mkdir() or p, ObjectFolderError, "no surface mesh"),
    ],
)
def test_bad_folders_are_clear_errors(
    tmp_path: Path, make: Callable[[Path], Path], error: type[Exception], match: str
) -> None:
    with pytest.raises(error, match=match) as info:
        load_object_folder(make(tmp_path))
    assert isinstance(info.value, ValueError) and isinstance(info.value, SpecteleError)


def test_non_watertight_mesh_is_an_error(tmp_path: Path) -> None:
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    # Remove two whole sides: a hole too large for repair to fill.
    side = np.abs(box.face_normals[:, 0] - 1.0) < 1e-9
    top = np.abs(box.face_normals[:, 2] - 1.0) < 1e-9
    box.update_faces(~(side | top))
    _write_mesh(tmp_path / "5_open_box", box)
    with pytest.raises(NotWatertightError, match="not watertight") as info:
        load_object_folder(tmp_path)
    assert "open_box" in str(info.value) and isinstance(info.value, ValueError)


def test_bad_masses_file_is_an_error(tmp_path: Path) -> None:
    _write_mesh(tmp_path / "5_cube", trimesh.creation.box((0.05, 0.05, 0.05)))
    (tmp_path / "objects.json").write_text(json.dumps({"5_cube": {"mass": -1}}))
    with pytest.raises(ObjectFolderError, match="positive kilograms"):
        load_object_folder(tmp_path)
    (tmp_path / "objects.json").write_text(json.dumps({"cube": {"mass": 0.25}}))
    assert load_object_folder(tmp_path)["cube"].mass == pytest.approx(0.25)
