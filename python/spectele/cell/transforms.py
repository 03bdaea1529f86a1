"""Rigid transforms as 4x4 homogeneous matrices (``T_a_b`` maps b coords into a coords)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import NonFiniteError, ShapeError

FloatArray = NDArray[np.float64]


def make_transform(rotation: ArrayLike, translation: ArrayLike) -> FloatArray:
    """Return the 4x4 transform with the given 3x3 ``rotation`` and 3-vector ``translation``."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(rotation, dtype=np.float64).reshape(3, 3)
    T[:3, 3] = np.asarray(translation, dtype=np.float64).reshape(3)
    return T


def check_transform(T: object, what: str) -> FloatArray:
    """Return ``T`` as a float 4x4 rigid transform or raise naming ``what`` was wrong."""
    arr = np.asarray(T, dtype=np.float64)
    if arr.shape != (4, 4):
        raise ShapeError(f"{what} must be a 4x4 homogeneous transform, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{what} contains NaN or infinite values")
    R = arr[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0.0:
        raise ShapeError(f"{what} must have a rotation (orthonormal, det +1) in its top-left 3x3")
    if not np.allclose(arr[3], [0.0, 0.0, 0.0, 1.0]):
        raise ShapeError(f"{what} must have [0, 0, 0, 1] as its last row, got {arr[3]}")
    return arr


def rotation_about(axis: str, angle: float) -> FloatArray:
    """Return the 3x3 rotation by ``angle`` (rad) about the ``"x"``, ``"y"`` or ``"z"`` axis."""
    c, s = np.cos(angle), np.sin(angle)
    if axis == "x":
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == "y":
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    if axis == "z":
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    raise ValueError(f"axis must be 'x', 'y' or 'z', got {axis!r}")


def rotation_log(R: FloatArray) -> FloatArray:
    """Return the rotation vector (axis * angle, rad) of the 3x3 rotation ``R``."""
    cos_angle = float(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    angle = float(np.arccos(cos_angle))
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-9:
        small: FloatArray = 0.5 * w
        return small
    if np.pi - angle < 1e-6:
        # Near pi: axis from the symmetric part, sign from the skew part.
        B = (R + np.eye(3)) / 2.0
        axis = np.sqrt(np.clip(np.diag(B), 0.0, None))
        k = int(np.argmax(axis))
        axis = B[:, k] / axis[k]
        if w @ axis < 0.0:
            axis = -axis
        near_pi: FloatArray = angle * axis / np.linalg.norm(axis)
        return near_pi
    general: FloatArray = angle / (2.0 * np.sin(angle)) * w
    return general


def rotation_to_quat(R: FloatArray) -> FloatArray:
    """Return the unit quaternion (w, x, y, z) of the 3x3 rotation ``R``."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(9))
    return q


__all__ = [
    "check_transform",
    "make_transform",
    "rotation_about",
    "rotation_log",
    "rotation_to_quat",
]
