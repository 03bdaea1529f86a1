"""An object the system can be asked to pick: its surface, collision shape and mass."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import SpecteleError

FloatArray = NDArray[np.float64]
IndexArray = NDArray[np.int64]


class UnknownObjectError(SpecteleError, KeyError):
    """An object name or id that is not in the set."""

    def __str__(self) -> str:  # KeyError would print the message with quotes
        return str(self.args[0])


@dataclass(frozen=True)
class ObjectModel:
    """One object, in its own frame (metres; z up when resting upright).

    ``vertices``/``faces`` are a watertight triangle mesh of the surface, used
    for sensing and reference clouds; ``convex_pieces`` are convex hulls (each
    ``(vertices, faces)``) whose union approximates the solid, used for collision.
    """

    name: str
    id: int
    vertices: FloatArray
    faces: IndexArray
    convex_pieces: tuple[tuple[FloatArray, IndexArray], ...]
    mass: float


class ObjectSet(Mapping[str, ObjectModel]):
    """Objects by stable name (what the operator types), also reachable by id."""

    def __init__(self, objects: list[ObjectModel]) -> None:
        self._by_name = {o.name: o for o in objects}
        self._by_id = {o.id: o for o in objects}
        if len(self._by_name) != len(objects) or len(self._by_id) != len(objects):
            raise SpecteleError("object names and ids must be unique within a set")

    def __getitem__(self, name: str) -> ObjectModel:
        try:
            return self._by_name[name]
        except KeyError:
            raise UnknownObjectError(
                f"unknown object {name!r}; the set holds: {', '.join(sorted(self._by_name))}"
            ) from None

    def by_id(self, object_id: int) -> ObjectModel:
        try:
            return self._by_id[object_id]
        except KeyError:
            raise UnknownObjectError(
                f"unknown object id {object_id}; ids are {sorted(self._by_id)}"
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._by_name, key=lambda n: self._by_name[n].id))

    def __len__(self) -> int:
        return len(self._by_name)
