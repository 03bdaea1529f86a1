"""spectele: haptic-guided assisted telemanipulation for picking a chosen
object out of a heap (spectral pose estimation, SpectGRASP grasps,
dual-quaternion re-ranking and haptic guidance).

The spectral core is :mod:`spectele.spectral`; errors are in :mod:`spectele.errors`.
"""

from __future__ import annotations

from . import errors, spectral
from .errors import SpecteleError
from .grasp import GraspSet, ParallelJawGripper, plan_grasps
from .point_cloud import PointCloud
from .pose import PoseCandidate, PoseEstimator, PoseResult, segment_object

__version__ = "0.1.0"

__all__ = [
    "GraspSet",
    "ParallelJawGripper",
    "PointCloud",
    "PoseCandidate",
    "PoseEstimator",
    "PoseResult",
    "SpecteleError",
    "__version__",
    "errors",
    "plan_grasps",
    "segment_object",
    "spectral",
]
