"""Point clouds with surface normals, the data every stage works on."""

from __future__ import annotations

from os import PathLike
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import real_array, vectors
from .errors import NormalError, ShapeError

FloatArray = NDArray[np.float64]

#: Normals shorter than this have no direction and are rejected.
MIN_NORMAL_LENGTH = 1e-9


class PointCloud:
    """``N`` points with unit normals, float64 ``(N, 3)`` arrays in one frame (metres).

    Normals are normalised on construction; a zero-length normal is an error.
    ``view_index`` (optional, ``(N,)`` int) says which camera view saw each point.
    """

    __slots__ = ("_normals", "_points", "_view_index")

    def __init__(
        self, points: ArrayLike, normals: ArrayLike, view_index: ArrayLike | None = None
    ) -> None:
        p = vectors(points, "points")
        n = vectors(normals, "normals")
        if n.shape != p.shape:
            raise ShapeError(
                f"points and normals must have the same shape, got {p.shape} and {n.shape}"
            )
        length = np.linalg.norm(n, axis=1)
        short = np.flatnonzero(length < MIN_NORMAL_LENGTH)
        if short.size:
            raise NormalError(
                f"normal {int(short[0])} has length {length[short[0]]:.3e}; "
                "normals must be non-zero"
            )
        self._points: FloatArray = p
        self._normals: FloatArray = n / length[:, None]
        self._view_index: NDArray[np.int64] | None = None
        if view_index is not None:
            views = np.asarray(view_index)
            if views.shape != (len(p),) or not np.issubdtype(views.dtype, np.integer):
                raise ShapeError(
                    f"view_index must be {len(p)} integers (one per point), "
                    f"got shape {views.shape} of {views.dtype}"
                )
            self._view_index = views.astype(np.int64)
            self._view_index.flags.writeable = False
        self._points.flags.writeable = False
        self._normals.flags.writeable = False

    @property
    def points(self) -> FloatArray:
        """``(N, 3)`` coordinates (read-only)."""
        return self._points

    @property
    def normals(self) -> FloatArray:
        """``(N, 3)`` unit normals (read-only)."""
        return self._normals

    @property
    def view_index(self) -> NDArray[np.int64] | None:
        """``(N,)`` index of the view that saw each point, or None (read-only)."""
        return self._view_index

    def __len__(self) -> int:
        return int(self._points.shape[0])

    def __repr__(self) -> str:
        return f"PointCloud({len(self)} points)"

    def transformed(self, T_new_old: ArrayLike) -> PointCloud:
        """The cloud mapped by the 4x4 pose ``T_new_old`` (points moved, normals rotated)."""
        T = real_array(T_new_old, "T_new_old", 2, "(4, 4)")
        if T.shape != (4, 4):
            raise ShapeError(f"T_new_old must have shape (4, 4), got shape {T.shape}")
        rotation, translation = T[:3, :3], T[:3, 3]
        return PointCloud(
            self._points @ rotation.T + translation, self._normals @ rotation.T, self._view_index
        )

    @classmethod
    def from_mesh(
        cls, mesh: str | PathLike[str] | Any, n_points: int = 20000, seed: int = 0
    ) -> PointCloud:
        """``n_points`` points sampled uniformly on a closed mesh (a file trimesh
        reads, or a ``trimesh.Trimesh``), with outward normals, in the mesh's frame."""
        import trimesh

        from .objects.sampling import sample_surface

        loaded = trimesh.load(str(mesh), force="mesh") if isinstance(mesh, str | PathLike) else mesh
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            raise ShapeError(f"{mesh!r} is not a triangle mesh with faces")
        return sample_surface(
            np.asarray(loaded.vertices, dtype=np.float64),
            np.asarray(loaded.faces, dtype=np.int64),
            n_points,
            seed,
            what=str(mesh),
        )

    @classmethod
    def read(cls, path: str | PathLike[str]) -> PointCloud:
        """A cloud from a PLY or PCD file with normals (see :mod:`spectele.cloud_io`)."""
        from .cloud_io import read_cloud

        points, normals, views = read_cloud(path)
        return cls(points, normals, views)

    def write(self, path: str | PathLike[str]) -> None:
        """Writes the cloud as binary PLY (points, normals and view index if any)."""
        from .cloud_io import write_ply

        write_ply(path, self._points, self._normals, self._view_index)

    def bounds(self) -> tuple[FloatArray, FloatArray]:
        """Lower and upper corners of the axis-aligned bounding box."""
        return self._points.min(axis=0), self._points.max(axis=0)

    def __eq__(self, other: Any) -> bool:
        return (
            isinstance(other, PointCloud)
            and np.array_equal(self._points, other._points)
            and np.array_equal(self._normals, other._normals)
            and (
                (self._view_index is None and other._view_index is None)
                or (
                    self._view_index is not None
                    and other._view_index is not None
                    and np.array_equal(self._view_index, other._view_index)
                )
            )
        )

    __hash__ = None  # type: ignore[assignment]
