"""Inverse kinematics of the arm: damped least squares on the MuJoCo model."""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from .errors import UnknownFrameError, UnreachableError
from .scene import Cell
from .transforms import check_transform, rotation_log

FloatArray = NDArray[np.float64]

#: Frames ``solve_ik`` can place: the wrist camera's optical frame, the tool frame, the flange.
IK_FRAMES: tuple[str, ...] = ("depth_camera", "tcp", "flange")
#: Default convergence tolerances: position (m) and rotation (rad).
POSITION_TOLERANCE: float = 1e-5
ROTATION_TOLERANCE: float = 1e-4
#: Start configurations tried in turn (after ``q_init``): elbow up, leaning over the table.
SEED_CONFIGURATIONS: tuple[tuple[float, ...], ...] = (
    (0.0, -0.7, 0.0, 1.5, 0.0, -0.9, 0.0),
    (0.0, 0.7, 0.0, -1.5, 0.0, 0.9, 0.0),
    (0.0, -0.4, 0.0, 1.9, 0.0, -0.8, 1.5),
    (0.0, -0.4, 0.0, 1.9, 0.0, -0.8, -1.5),
)
RANDOM_RESTARTS: int = 12


def _solve_from(
    cell: Cell,
    data: mujoco.MjData,
    site: int,
    T_target: FloatArray,
    q0: FloatArray,
    max_iterations: int,
    position_tolerance: float,
    rotation_tolerance: float,
) -> tuple[FloatArray, float, float]:
    """Run DLS from ``q0``; return the final q and its position / rotation errors."""
    robot = cell.robot
    lo, hi = robot.lower, robot.upper
    q = np.clip(q0, lo, hi)
    jacp = np.zeros((3, cell.model.nv))
    jacr = np.zeros((3, cell.model.nv))
    damping = 1e-2
    pos_err = rot_err = np.inf
    for _ in range(max_iterations):
        data.qpos[robot.qpos_addresses] = q
        mujoco.mj_kinematics(cell.model, data)
        mujoco.mj_comPos(cell.model, data)
        p = data.site_xpos[site]
        R = data.site_xmat[site].reshape(3, 3)
        e = np.concatenate([T_target[:3, 3] - p, rotation_log(T_target[:3, :3] @ R.T)])
        pos_err, rot_err = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        if pos_err < position_tolerance and rot_err < rotation_tolerance:
            break
        mujoco.mj_jacSite(cell.model, data, jacp, jacr, site)
        J = np.vstack([jacp, jacr])[:, robot.dof_addresses]
        dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), e)
        step = float(np.linalg.norm(dq))
        if step > 0.4:
            dq *= 0.4 / step
        # Projected step: joints at a limit and pushed outward stay there.
        q = np.clip(q + dq, lo, hi)
    return q, pos_err, rot_err


def solve_ik(
    cell: Cell,
    T_world_target_frame: FloatArray,
    frame: str = "depth_camera",
    q_init: FloatArray | None = None,
    *,
    max_iterations: int = 200,
    position_tolerance: float = POSITION_TOLERANCE,
    rotation_tolerance: float = ROTATION_TOLERANCE,
) -> FloatArray:
    """Joint angles (7,) that put ``frame`` at ``T_world_target_frame``, within joint limits.

    ``frame`` is ``"depth_camera"`` (optical frame, OpenCV convention), ``"tcp"`` or
    ``"flange"``. Starts from ``q_init`` (default: the arm's current joints), then from
    fixed seed configurations and deterministic random restarts. The cell's state is
    not changed (use :meth:`Cell.move_arm_to` to apply the result). Raises
    :class:`UnreachableError` with the best residual when no start converges.
    """
    if frame not in IK_FRAMES:
        raise UnknownFrameError(f"unknown IK frame {frame!r}; accepted: {', '.join(IK_FRAMES)}")
    T_target = check_transform(T_world_target_frame, "T_world_target_frame")
    robot = cell.robot
    site = robot.site_ids[frame]
    data = mujoco.MjData(cell.model)
    data.qpos[:] = cell.data.qpos
    starts = [robot.check_q(q_init) if q_init is not None else robot.arm_q(cell.data)]
    starts += [np.array(s) for s in SEED_CONFIGURATIONS]
    rng = np.random.default_rng(0)
    starts += [rng.uniform(0.8 * robot.lower, 0.8 * robot.upper) for _ in range(RANDOM_RESTARTS)]
    best: tuple[float, float, float] = (np.inf, np.inf, np.inf)
    for q0 in starts:
        q, pos_err, rot_err = _solve_from(
            cell, data, site, T_target, q0, max_iterations, position_tolerance, rotation_tolerance
        )
        if pos_err < position_tolerance and rot_err < rotation_tolerance:
            return q
        score = pos_err + 0.1 * rot_err
        if score < best[0]:
            best = (score, pos_err, rot_err)
    _, pos_err, rot_err = best
    raise UnreachableError(
        f"cannot place {frame!r} at the target within the joint limits: best residual "
        f"{pos_err * 1000:.1f} mm, {np.rad2deg(rot_err):.2f} deg (tolerance "
        f"{position_tolerance * 1000:.3f} mm, {np.rad2deg(rotation_tolerance):.4f} deg)",
        position_error=pos_err,
        rotation_error=rot_err,
    )


__all__ = ["IK_FRAMES", "solve_ik"]
