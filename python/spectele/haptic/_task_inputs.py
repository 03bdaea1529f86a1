"""What both the lockstep controller and the real-time loop are told from
Python: the guidance switch, the grasps to re-rank and the reference path."""

from __future__ import annotations

from typing import Any

from ._config import pose_stack
from .rerank import GraspIndex


class TaskInputs:
    """Mixin over a native controller or loop held in ``self._native``."""

    _native: Any

    @property
    def guidance(self) -> bool:
        """Whether assisted mode is on (it applies while a path is set)."""
        return bool(self._native.guidance)

    @guidance.setter
    def guidance(self, on: bool) -> None:
        self._native.guidance = bool(on)

    def set_grasps(self, grasps: Any, scores: Any = None) -> None:
        """Grasps to re-rank each tick: a :class:`GraspIndex`, a GraspSet or an (N, 4, 4) array."""
        index = grasps if isinstance(grasps, GraspIndex) else GraspIndex(grasps, scores)
        self._native.set_grasps(index._native)

    def clear_grasps(self) -> None:
        self._native.clear_grasps()

    def set_path(self, waypoints: Any) -> None:
        """The reference path: (M, 4, 4) waypoints ``T_world_tcp`` in order (M >= 2)."""
        self._native.set_path(pose_stack(waypoints, "path waypoints"))

    def clear_path(self) -> None:
        self._native.clear_path()
