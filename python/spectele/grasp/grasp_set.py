"""Sets of ranked grasps: arrays in, arrays out, NPZ files."""

from __future__ import annotations

from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import real_array
from ..errors import FileFormatError, MissingFileError, OutOfRangeError, ShapeError

FloatArray = NDArray[np.float64]


class GraspSet:
    """``N`` parallel-jaw grasps, best first.

    ``poses`` ``(N, 4, 4)`` T_world_tcp, ``widths`` ``(N,)`` jaw widths at the
    contacts (m), ``scores`` ``(N,)`` in [0, 1], ``contacts`` and ``normals``
    ``(N, 2, 3)`` (finger on +y first; NaN when unknown). An empty set may carry
    a ``reason``; ``stats`` counts what the planner did.
    """

    __slots__ = ("_contacts", "_normals", "_poses", "_scores", "_widths", "reason", "stats")

    def __init__(
        self,
        poses: ArrayLike,
        widths: ArrayLike,
        scores: ArrayLike,
        contacts: ArrayLike,
        normals: ArrayLike,
        reason: str | None = None,
        stats: dict[str, int] | None = None,
    ) -> None:
        p = real_array(poses, "poses", 3, "(N, 4, 4)")
        n = p.shape[0]
        if p.shape[1:] != (4, 4):
            raise ShapeError(f"poses must have shape (N, 4, 4), got {p.shape}")
        w = np.ascontiguousarray(widths, dtype=np.float64)
        if w.shape != (n,):
            raise ShapeError(f"widths must have shape ({n},), got {w.shape}")
        s = _vector(scores, "scores", n)
        if np.any((s < 0) | (s > 1)):
            raise OutOfRangeError("scores must lie in [0, 1]")
        c = np.ascontiguousarray(contacts, dtype=np.float64)
        m = np.ascontiguousarray(normals, dtype=np.float64)
        for name, a in (("contacts", c), ("normals", m)):
            if a.shape != (n, 2, 3):
                raise ShapeError(f"{name} must have shape ({n}, 2, 3), got {a.shape}")
        self._poses, self._widths, self._scores = p, w, s
        self._contacts, self._normals = c, m
        for a in (p, w, s, c, m):
            a.flags.writeable = False
        self.reason = reason
        self.stats = dict(stats or {})

    @classmethod
    def from_arrays(
        cls, poses: ArrayLike, scores: ArrayLike, widths: ArrayLike | None = None
    ) -> GraspSet:
        """A set made elsewhere: poses and scores (widths NaN unless given), sorted best first."""
        p = real_array(poses, "poses", 3, "(N, 4, 4)")
        n = p.shape[0]
        s = _vector(scores, "scores", n)
        w = np.full(n, np.nan) if widths is None else _vector(widths, "widths", n)
        order = np.argsort(-s, kind="stable")
        nan = np.full((n, 2, 3), np.nan)
        return cls(p[order], w[order], s[order], nan, nan)

    @property
    def poses(self) -> FloatArray:
        return self._poses

    @property
    def widths(self) -> FloatArray:
        return self._widths

    @property
    def scores(self) -> FloatArray:
        return self._scores

    @property
    def contacts(self) -> FloatArray:
        return self._contacts

    @property
    def normals(self) -> FloatArray:
        return self._normals

    def __len__(self) -> int:
        return int(self._poses.shape[0])

    def __repr__(self) -> str:
        best = f", best score {self._scores[0]:.3f}" if len(self) else ""
        why = f", reason: {self.reason}" if self.reason and not len(self) else ""
        return f"GraspSet({len(self)} grasps{best}{why})"

    def top(self, k: int) -> GraspSet:
        """The ``k`` best grasps (all of them if there are fewer)."""
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 0:
            raise OutOfRangeError(f"k must be a non-negative integer, got {k!r}")
        k = int(k)
        return GraspSet(
            self._poses[:k],
            self._widths[:k],
            self._scores[:k],
            self._contacts[:k],
            self._normals[:k],
            self.reason,
            self.stats,
        )

    def subset(self, indices: ArrayLike) -> GraspSet:
        """The grasps at ``indices``, in that order."""
        idx = np.asarray(indices, dtype=np.int64)
        return GraspSet(
            self._poses[idx],
            self._widths[idx],
            self._scores[idx],
            self._contacts[idx],
            self._normals[idx],
            self.reason,
            self.stats,
        )

    def save(self, path: str | PathLike[str]) -> None:
        """Writes the set as an NPZ file (arrays, reason and stats)."""
        stats_keys = np.array(sorted(self.stats), dtype=str)
        stats_values = np.array([self.stats[k] for k in sorted(self.stats)], dtype=np.int64)
        np.savez(
            Path(path),
            poses=self._poses,
            widths=self._widths,
            scores=self._scores,
            contacts=self._contacts,
            normals=self._normals,
            reason=np.array(self.reason or "", dtype=str),
            stats_keys=stats_keys,
            stats_values=stats_values,
        )

    @classmethod
    def load(cls, path: str | PathLike[str]) -> GraspSet:
        """A set written by :meth:`save`."""
        file = Path(path)
        if not file.exists():
            raise MissingFileError(f"no grasp file at {file}")
        try:
            with np.load(file, allow_pickle=False) as data:
                arrays: dict[str, Any] = {k: data[k] for k in data.files}
        except (OSError, ValueError) as error:
            raise FileFormatError(f"{file} is not a grasp NPZ file: {error}") from None
        needed = ("poses", "widths", "scores", "contacts", "normals")
        missing = [k for k in needed if k not in arrays]
        if missing:
            raise FileFormatError(f"{file} lacks the arrays {missing}")
        reason = str(arrays.get("reason", "")) or None
        keys = [str(k) for k in arrays.get("stats_keys", [])]
        values = [int(v) for v in arrays.get("stats_values", [])]
        return cls(
            arrays["poses"],
            arrays["widths"],
            arrays["scores"],
            arrays["contacts"],
            arrays["normals"],
            reason=reason,
            stats=dict(zip(keys, values, strict=True)),
        )


def _vector(value: ArrayLike, name: str, n: int) -> FloatArray:
    a = real_array(value, name, 1, f"({n},)")
    if a.shape != (n,):
        raise ShapeError(f"{name} must have shape ({n},), got {a.shape}")
    return a


__all__ = ["GraspSet"]
