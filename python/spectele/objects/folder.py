"""Loading an object set from a folder of meshes (one subfolder per object).

Layout::

    root/
      objects.json            optional: {"006_mustard_bottle": {"mass": 0.603}, ...}
      006_mustard_bottle/
        mesh.ply              the surface (or any single .ply/.obj/.stl)
        collision.stl         optional convex decomposition, pieces in one file

A leading number in a folder's name is the object id and is dropped from its
name; folders without one get ids after the largest number, in sorted order.
Meshes keep the frame they were saved in.
"""

from __future__ import annotations

import json
import logging
import math
import re
from os import PathLike
from pathlib import Path
from typing import Any

import manifold3d as mf
import numpy as np
import trimesh
from numpy.typing import NDArray

from ..errors import SpecteleError
from .model import FloatArray, IndexArray, ObjectModel, ObjectSet

_log = logging.getLogger(__name__)

#: Density used for the mass of an object ``objects.json`` does not list (kg/m^3).
DEFAULT_DENSITY = 500.0
#: Mesh file types accepted as an object's surface.
MESH_SUFFIXES = (".ply", ".obj", ".stl")
#: Name of the optional convex decomposition in an object folder.
COLLISION_FILE = "collision.stl"
#: Name of the optional masses file at the folder root.
MASSES_FILE = "objects.json"

# CoACD settings chosen to finish in a few seconds on a 16k-face scan: a loose
# concavity threshold, few search iterations and a cap on the number of pieces.
_COACD_SETTINGS: dict[str, Any] = {
    "threshold": 0.1,
    "max_convex_hull": 16,
    "preprocess_mode": "off",  # the surface is already checked to be watertight
    "resolution": 500,
    "mcts_iterations": 20,
    "mcts_max_depth": 2,
    "mcts_nodes": 10,
    "seed": 0,
}

#: Pieces below this fraction of the decomposition's volume are dropped as slivers.
_SLIVER = 1e-6

_NUMBERED = re.compile(r"^(\d+)[_\-](.+)$")


class ObjectFolderError(SpecteleError, ValueError):
    """An object folder that cannot be loaded: missing, empty, or with bad files."""


class NotWatertightError(ObjectFolderError):
    """A surface mesh with holes that repair could not close."""


def load_object_folder(path: str | PathLike[str]) -> ObjectSet:
    """Load every object subfolder of ``path`` into an :class:`ObjectSet`.

    Surfaces that are not watertight are repaired (duplicate vertices merged,
    degenerate and back-to-back faces dropped, holes filled); one that is still
    open raises :class:`NotWatertightError`. Without ``collision.stl`` a convex
    decomposition is computed with CoACD (seconds per object).
    """
    root = Path(path)
    if not root.exists():
        raise ObjectFolderError(f"object folder {str(root)!r} does not exist")
    if not root.is_dir():
        raise ObjectFolderError(f"{str(root)!r} is not a folder; expected a folder of objects")
    folders = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not folders:
        raise ObjectFolderError(
            f"object folder {str(root)!r} holds no object subfolders; expected one "
            "subfolder per object, each with a mesh (.ply, .obj or .stl)"
        )
    masses = _read_masses(root / MASSES_FILE)
    ids = _assign_ids([f.name for f in folders])
    objects = []
    for folder in folders:
        object_id, name = ids[folder.name]
        vertices, faces = _load_surface(folder)
        pieces = _collision_pieces(folder, vertices, faces)
        mass = masses.get(folder.name, masses.get(name))
        if mass is None:
            mass = DEFAULT_DENSITY * _volume(vertices, faces)
        objects.append(ObjectModel(name, object_id, vertices, faces, pieces, float(mass)))
    names = [o.name for o in objects]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ObjectFolderError(
            f"object folder {str(root)!r} gives the same name to several folders: {duplicates}"
        )
    return ObjectSet(objects)


def _assign_ids(folder_names: list[str]) -> dict[str, tuple[int, str]]:
    numbered: dict[str, tuple[int, str]] = {}
    plain: list[str] = []
    for folder in folder_names:
        m = _NUMBERED.match(folder)
        if m:
            numbered[folder] = (int(m.group(1)), m.group(2))
        else:
            plain.append(folder)
    seen: dict[int, str] = {}
    for folder, (object_id, _) in numbered.items():
        if object_id in seen:
            raise ObjectFolderError(
                f"folders {seen[object_id]!r} and {folder!r} have the same id {object_id}"
            )
        seen[object_id] = folder
    next_id = max(seen, default=0) + 1
    for offset, folder in enumerate(sorted(plain)):
        numbered[folder] = (next_id + offset, folder)
    return numbered


def _read_masses(path: Path) -> dict[str, float]:
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ObjectFolderError(f"cannot read masses from {str(path)!r}: {e}") from e
    if not isinstance(data, dict):
        raise ObjectFolderError(
            f"{str(path)!r} must hold an object mapping folder names to "
            '{"mass": kilograms}, got a ' + type(data).__name__
        )
    masses = {}
    for key, entry in data.items():
        mass = entry.get("mass") if isinstance(entry, dict) else None
        if (
            not isinstance(mass, int | float)
            or isinstance(mass, bool)
            or not math.isfinite(mass)
            or mass <= 0
        ):
            raise ObjectFolderError(
                f'{str(path)!r}: entry {key!r} must be {{"mass": <positive kilograms>}}, '
                f"got {entry!r}"
            )
        masses[str(key)] = float(mass)
    return masses


def _mesh_file(folder: Path) -> Path:
    preferred = folder / "mesh.ply"
    if preferred.is_file():
        return preferred
    candidates = sorted(
        p
        for p in folder.iterdir()
        if p.is_file() and p.suffix.lower() in MESH_SUFFIXES and p.name != COLLISION_FILE
    )
    if not candidates:
        raise ObjectFolderError(
            f"object folder {str(folder)!r} has no surface mesh; expected mesh.ply or one "
            f"file ending in {', '.join(MESH_SUFFIXES)} (besides {COLLISION_FILE})"
        )
    if len(candidates) > 1:
        raise ObjectFolderError(
            f"object folder {str(folder)!r} has several meshes "
            f"({', '.join(p.name for p in candidates)}); name the surface mesh.ply"
        )
    return candidates[0]


def _read_mesh(path: Path) -> trimesh.Trimesh:
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as e:  # trimesh raises many types for unreadable files
        raise ObjectFolderError(f"cannot read mesh {str(path)!r}: {e}") from e
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ObjectFolderError(f"mesh {str(path)!r} holds no triangles")
    return mesh


def _load_surface(folder: Path) -> tuple[FloatArray, IndexArray]:
    path = _mesh_file(folder)
    mesh = _read_mesh(path)
    if not mesh.is_watertight:
        _repair(mesh)
        if not mesh.is_watertight:
            raise NotWatertightError(
                f"surface mesh {str(path)!r} is not watertight (it has holes or edges "
                "shared by more than two faces) and repair could not close it; "
                "a closed triangle mesh is needed"
            )
        _log.info("repaired surface mesh %s to make it watertight", path)
    if mesh.volume < 0:
        mesh.invert()
    vertices = np.array(mesh.vertices, dtype=np.float64)
    faces = np.array(mesh.faces, dtype=np.int64)
    return vertices, faces


def _repair(mesh: trimesh.Trimesh) -> None:
    """Close small defects of a scanned mesh in place."""
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    # Two faces on the same three vertices form a zero-volume fin: drop both.
    _, inverse, count = np.unique(
        np.sort(mesh.faces, axis=1), axis=0, return_inverse=True, return_counts=True
    )
    mesh.update_faces(count[inverse.ravel()] == 1)
    mesh.remove_unreferenced_vertices()
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)


def _face_components(mesh: trimesh.Trimesh) -> NDArray[np.int64]:
    """A label per face, equal for faces joined through shared edges.

    Edges rather than vertices: separate pieces may touch at a corner.
    """
    label = np.arange(len(mesh.faces), dtype=np.int64)
    pairs = np.asarray(mesh.face_adjacency, dtype=np.int64).reshape(-1, 2)
    while True:
        low = label[pairs].min(axis=1)
        new = label.copy()
        np.minimum.at(new, pairs[:, 0], low)
        np.minimum.at(new, pairs[:, 1], low)
        new = new[new]  # pointer jumping keeps the number of rounds small
        if np.array_equal(new, label):
            return label
        label = new


def _hull(points: NDArray[np.float64]) -> mf.Manifold:
    return mf.Manifold.hull_points(np.ascontiguousarray(points, dtype=np.float64))


def _arrays(hull: mf.Manifold) -> tuple[FloatArray, IndexArray]:
    mesh = hull.to_mesh64()
    v = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3].copy()
    return v, np.asarray(mesh.tri_verts, dtype=np.int64).copy()


def _collision_pieces(
    folder: Path, vertices: FloatArray, faces: IndexArray
) -> tuple[tuple[FloatArray, IndexArray], ...]:
    path = folder / COLLISION_FILE
    parts: list[NDArray[np.float64]]
    if path.is_file():
        mesh = _read_mesh(path)
        v = np.asarray(mesh.vertices, dtype=np.float64)
        f = np.asarray(mesh.faces, dtype=np.int64)
        label = _face_components(mesh)
        parts = [v[np.unique(f[label == c])] for c in np.unique(label)]
    else:
        parts = _coacd_parts(vertices, faces)
    hulls = [_hull(part) for part in parts]
    total = sum(h.volume() for h in hulls)
    # Flat parts (a lone face, a sliver) give empty or near-zero hulls: not pieces.
    pieces = tuple(_arrays(h) for h in hulls if h.volume() > _SLIVER * total)
    if not pieces:
        raise ObjectFolderError(
            f"object folder {str(folder)!r}: the convex decomposition has no solid piece"
        )
    return pieces


def _coacd_parts(vertices: FloatArray, faces: IndexArray) -> list[NDArray[np.float64]]:
    import coacd  # imported here: only folders without a decomposition need it

    coacd.set_log_level("error")
    result = coacd.run_coacd(coacd.Mesh(vertices, faces), **_COACD_SETTINGS)
    return [np.asarray(part[0], dtype=np.float64) for part in result]


def _volume(vertices: FloatArray, faces: IndexArray) -> float:
    t = vertices[faces]
    return abs(float(np.einsum("ij,ij->", t[:, 0], np.cross(t[:, 1], t[:, 2])))) / 6.0


__all__ = [
    "DEFAULT_DENSITY",
    "NotWatertightError",
    "ObjectFolderError",
    "load_object_folder",
]
