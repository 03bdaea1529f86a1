"""The haptic loop from Python: grasp re-ranking (eqs. dq_error and
re_ranking), the controller stepped in lockstep with a simulation, and a
handle to the real-time loop on its own native thread.

The loop itself is Rust (``crates/haptic_loop``); the standalone program is
``spectele-haptic``.
"""

from __future__ import annotations

from ._config import Gains, Limits
from .controller import ControllerStep, HapticController
from .realtime import HapticLoop, LoopStatistics, Quantiles
from .rerank import GraspIndex, RankedGrasps, rerank
from .shared_memory import RobotCommand, SharedMemoryRegion

__all__ = [
    "ControllerStep",
    "Gains",
    "GraspIndex",
    "HapticController",
    "HapticLoop",
    "Limits",
    "LoopStatistics",
    "Quantiles",
    "RankedGrasps",
    "RobotCommand",
    "SharedMemoryRegion",
    "rerank",
]
