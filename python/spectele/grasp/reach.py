"""Keeping the grasps the iiwa can reach in the simulated cell (beyond the paper)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import OutOfRangeError
from .grasp_set import GraspSet


def _self_collides(cell: Any, q: np.ndarray) -> bool:
    """Whether arm links that are not neighbours in the chain touch at joints ``q``."""
    import mujoco

    model, robot = cell.model, cell.robot
    data = mujoco.MjData(model)
    data.qpos[:] = cell.data.qpos
    data.qpos[robot.qpos_addresses] = q
    mujoco.mj_kinematics(model, data)
    geoms = [g for g in range(model.ngeom) if model.geom_group[g] == 1]
    body_depth = {}
    for g in geoms:
        b = int(model.geom_bodyid[g])
        depth, parent = 0, b
        while parent != 0:
            parent = int(model.body_parentid[parent])
            depth += 1
        body_depth[g] = (b, depth)
    fromto = np.zeros(6)
    for i, a in enumerate(geoms):
        for b in geoms[i + 1 :]:
            (ba, da), (bb, db) = body_depth[a], body_depth[b]
            if ba == bb or abs(da - db) <= 2:
                continue  # the same or neighbouring links touch by design
            if mujoco.mj_geomDistance(model, data, a, b, 0.01, fromto) < 0.0:
                return True
    return False


def keep_reachable(
    grasps: GraspSet, cell: Any, *, approach_distance: float = 0.10, limit: int = 20
) -> GraspSet:
    """The grasps (best first, at most ``limit``) whose pre-grasp pose
    (``approach_distance`` back along the hand's ``z``) and grasp pose the
    cell's arm reaches within its joint limits, without its links touching
    each other. Checked in score order; stops after ``limit`` are found."""
    from ..cell import solve_ik
    from ..cell.errors import UnreachableError

    if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
        raise OutOfRangeError(f"limit must be a positive integer, got {limit!r}")
    kept: list[int] = []
    for i in range(len(grasps)):
        T = grasps.poses[i]
        pre = T.copy()
        pre[:3, 3] -= approach_distance * T[:3, 2]
        try:
            q_pre = solve_ik(cell, pre, frame="tcp")
            q = solve_ik(cell, T, frame="tcp", q_init=q_pre)
        except UnreachableError:
            continue
        if _self_collides(cell, q_pre) or _self_collides(cell, q):
            continue
        kept.append(i)
        if len(kept) >= limit:
            break
    out = grasps.subset(kept)
    if not kept:
        out.reason = f"none of the {len(grasps)} grasps is reachable by the arm"
    return out


__all__ = ["keep_reachable"]
