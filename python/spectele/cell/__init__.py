"""Simulated robot cell: KUKA iiwa 14 with gripper and wrist camera, table, bin and heaps.

Everything is built in code with :class:`mujoco.MjSpec`; see :mod:`.scene` for the layout.
"""

from __future__ import annotations

from .errors import UnknownFrameError, UnreachableError
from .heap import Heap, SettleReport
from .ik import solve_ik
from .robot import (
    FLANGE_HEIGHT,
    GRIPPER_FORCE_LIMIT,
    GRIPPER_MAX_OPENING,
    JOINT_LIMITS,
    LINK_MASSES,
    LINK_OFFSETS,
    Robot,
)
from .scene import Cell
from .viewpoints import viewpoints_around

__all__ = [
    "FLANGE_HEIGHT",
    "GRIPPER_FORCE_LIMIT",
    "GRIPPER_MAX_OPENING",
    "JOINT_LIMITS",
    "LINK_MASSES",
    "LINK_OFFSETS",
    "Cell",
    "Heap",
    "Robot",
    "SettleReport",
    "UnknownFrameError",
    "UnreachableError",
    "solve_ik",
    "viewpoints_around",
]
