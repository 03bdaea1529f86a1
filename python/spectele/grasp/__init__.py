"""SpectGRASP grasp planning: the gripper, ranked grasp sets, the planner,
reachability in the simulated cell, the unobserved space around an object
and the grasp picture."""

from __future__ import annotations

from .grasp_set import GraspSet
from .gripper import ParallelJawGripper
from .planner import check_grasp, plan_grasps
from .reach import keep_reachable
from .unobserved import gripper_reach, unobserved_space

__all__ = [
    "GraspSet",
    "ParallelJawGripper",
    "check_grasp",
    "gripper_reach",
    "keep_reachable",
    "plan_grasps",
    "unobserved_space",
]
