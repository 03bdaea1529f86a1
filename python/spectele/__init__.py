"""spectele: haptic-guided assisted telemanipulation for picking a chosen
object out of a heap (spectral pose estimation, SpectGRASP grasps,
dual-quaternion re-ranking and haptic guidance).

The spectral core is :mod:`spectele.spectral`; the haptic loop is
:mod:`spectele.haptic` (``st.rerank`` re-ranks grasps for a hand pose);
errors are in :mod:`spectele.errors`.
"""

from __future__ import annotations

from . import errors, haptic, spectral
from .errors import SpecteleError
from .grasp import GraspSet, ParallelJawGripper, plan_grasps, plan_grasps_at_pose
from .haptic import rerank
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
    "haptic",
    "plan_grasps",
    "plan_grasps_at_pose",
    "rerank",
    "segment_object",
    "spectral",
]
