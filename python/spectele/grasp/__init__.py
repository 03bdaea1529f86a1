"""SpectGRASP grasp planning: the gripper, ranked grasp sets, the planner,
reachability in the simulated cell and the grasp picture."""

from __future__ import annotations

from .grasp_set import GraspSet
from .gripper import ParallelJawGripper
from .planner import check_grasp, plan_grasps
from .reach import keep_reachable

__all__ = ["GraspSet", "ParallelJawGripper", "check_grasp", "keep_reachable", "plan_grasps"]
