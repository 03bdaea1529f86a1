"""Settings of the haptic controller and loop, and their conversion to the
configuration object of the native loop (the same keys as ``loop.toml`` of
the ``spectele-haptic`` binary)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import real_array
from ..errors import ShapeError


@dataclass(frozen=True)
class Gains:
    """Stiffness and damping of a 6-D spring-damper (N/m, N m/rad, N s/m, N m s/rad)."""

    kp_linear: float
    kp_angular: float
    kd_linear: float
    kd_angular: float


@dataclass(frozen=True)
class Limits:
    """Saturation: largest force (N), torque (N m), linear (m/s) and angular (rad/s) speed."""

    max_force: float
    max_torque: float
    max_linear_speed: float
    max_angular_speed: float


def pose_matrix(value: Any, name: str) -> NDArray[np.float64]:
    """A (4, 4) float64 array (rigidity is checked by the core)."""
    array = real_array(value, name, 2, "(4, 4)")
    if array.shape != (4, 4):
        raise ShapeError(f"{name} must have shape (4, 4), got shape {array.shape}")
    return array


def pose_stack(value: Any, name: str) -> NDArray[np.float64]:
    """An (N, 4, 4) float64 array."""
    array = real_array(value, name, 3, "(N, 4, 4)")
    if array.shape[1:] != (4, 4):
        raise ShapeError(f"{name} must have shape (N, 4, 4), got shape {array.shape}")
    return array


def twist_vector(value: Any, name: str) -> NDArray[np.float64]:
    """A (6,) float64 array: linear then angular part."""
    array = real_array(value, name, 1, "(6,)")
    if array.shape != (6,):
        raise ShapeError(f"{name} must have shape (6,) (linear, angular), got {array.shape}")
    return array


def quaternion_wxyz(rotation: NDArray[np.float64]) -> list[float]:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    r = rotation
    trace = float(np.trace(r))
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (r[j, i] + r[i, j]) / s
        v[k] = (r[k, i] + r[i, k]) / s
        q = [(r[k, j] - r[j, k]) / s, *v]
    n = float(np.linalg.norm(q))
    return [float(x) / n for x in q]


def controller_config(
    *,
    period: float,
    coupling: Gains | None,
    guidance_gains: Gains | None,
    limits: Limits | None,
    passivity_max_damping: float | None,
    rerank_k: int,
    T_world_devicebase: Any,
    scale: float,
    guidance: bool,
) -> dict[str, Any]:
    """The controller's configuration keys (unset gains and limits keep the core's defaults)."""
    t = pose_matrix(
        np.eye(4) if T_world_devicebase is None else T_world_devicebase, "T_world_devicebase"
    )
    config: dict[str, Any] = {
        "period_us": float(period) * 1e6,
        "rerank_k": int(rerank_k),
        "guidance": bool(guidance),
        "passivity_max_damping": passivity_max_damping,
        "workspace": {
            "translation": [float(x) for x in t[:3, 3]],
            "quaternion_wxyz": quaternion_wxyz(t[:3, :3]),
            "scale": float(scale),
        },
    }
    if coupling is not None:
        config["coupling"] = asdict(coupling)
    if guidance_gains is not None:
        config["guidance_gains"] = asdict(guidance_gains)
    if limits is not None:
        config["limits"] = asdict(limits)
    return config
