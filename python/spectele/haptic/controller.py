"""The haptic controller stepped by the caller, one call per tick, in
lockstep with a simulation: bilateral coupling (eq. teleop), guidance to a
reference path and the hybrid split (eqs. traj_force and teleop_2),
saturation, optional passivity control, and grasp re-ranking."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from ._config import Gains, Limits, controller_config, pose_matrix, twist_vector
from ._task_inputs import TaskInputs


@dataclass(frozen=True)
class ControllerStep:
    """What one tick commands.

    ``device_wrench``: (6,) force and torque for the device, in its base
    frame; ``robot_wrench``: (6,) for the end effector, world frame (the
    joint torques are ``J_r^T`` times it). ``mode``: ``"bilateral"`` or
    ``"assisted"``. ``best_grasp``/``best_score``: the re-ranked best grasp,
    None without grasps. ``path_s``: arc length of the closest path point in
    assisted mode, else None.
    """

    device_wrench: NDArray[np.float64]
    robot_wrench: NDArray[np.float64]
    mode: str
    best_grasp: int | None
    best_score: float | None
    path_s: float | None


class HapticController(TaskInputs):
    """The controller of the haptic loop, stepped by Python (see the module
    documentation). Gains, limits and the device workspace
    (``T_world_devicebase``, ``scale``) have the loop's defaults when not given.
    """

    def __init__(
        self,
        *,
        period: float = 1e-3,
        coupling: Gains | None = None,
        guidance_gains: Gains | None = None,
        limits: Limits | None = None,
        passivity_max_damping: float | None = None,
        rerank_k: int = 100,
        T_world_devicebase: Any = None,
        scale: float = 1.0,
        guidance: bool = False,
    ) -> None:
        config = controller_config(
            period=period,
            coupling=coupling,
            guidance_gains=guidance_gains,
            limits=limits,
            passivity_max_damping=passivity_max_damping,
            rerank_k=rerank_k,
            T_world_devicebase=T_world_devicebase,
            scale=scale,
            guidance=guidance,
        )
        self._native: _core.HapticController = _core.HapticController(json.dumps(config))

    @property
    def passivity_energy(self) -> float | None:
        """Energy seen by the passivity observer (J), None when it is off."""
        return self._native.passivity_energy

    def step(
        self,
        T_base_handle: Any,
        device_twist: Any,
        T_world_ee: Any,
        robot_twist: Any,
    ) -> ControllerStep:
        """One tick: device handle pose and twist (device base frame), robot
        end-effector pose and twist (world frame); twists (6,) linear then angular."""
        device_wrench, robot_wrench, mode, best, score, s = self._native.step(
            pose_matrix(T_base_handle, "T_base_handle"),
            twist_vector(device_twist, "device_twist"),
            pose_matrix(T_world_ee, "T_world_ee"),
            twist_vector(robot_twist, "robot_twist"),
        )
        return ControllerStep(
            device_wrench=device_wrench,
            robot_wrench=robot_wrench,
            mode=mode,
            best_grasp=None if best < 0 else best,
            best_score=None if best < 0 else score,
            path_s=None if math.isnan(s) else s,
        )
