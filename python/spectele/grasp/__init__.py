"""SpectGRASP grasp planning: the gripper, ranked grasp sets, the planner,
reachability in the simulated cell, the unobserved space around an object,
grasps on an object at an estimated pose and the grasp picture."""

from __future__ import annotations

from .at_pose import PosedTarget, plan_grasps_at_pose, posed_target
from .grasp_set import GraspSet
from .gripper import ParallelJawGripper
from .planner import check_grasp, plan_grasps
from .reach import keep_reachable
from .unobserved import gripper_reach, unobserved_space

__all__ = [
    "GraspSet",
    "ParallelJawGripper",
    "PosedTarget",
    "check_grasp",
    "gripper_reach",
    "keep_reachable",
    "plan_grasps",
    "plan_grasps_at_pose",
    "posed_target",
    "unobserved_space",
]
