"""Pose estimation of a chosen object in the heap, and its segmentation."""

from __future__ import annotations

from .estimator import (
    DEFAULT_PRESENCE_THRESHOLD,
    PoseCandidate,
    PoseEstimator,
    PoseResult,
    RawCandidates,
    viewpoints_of,
)
from .segment import segment_object

__all__ = [
    "DEFAULT_PRESENCE_THRESHOLD",
    "PoseCandidate",
    "PoseEstimator",
    "PoseResult",
    "RawCandidates",
    "segment_object",
    "viewpoints_of",
]
