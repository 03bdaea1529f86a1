"""The Python side of the haptic loop's shared-memory backend, for a
simulation in this process (the MuJoCo cell) talking to the native loop.

The region is a file of 2048 bytes (layout version 1, little-endian; the
authoritative description is the Rust module ``haptic_loop::shm``): a header
(magic ``SPHLSHM\\0``, u32 version, u32 size) and four slots, each a u64
sequence, a u64 timestamp (ns, ``time.monotonic_ns()``) and f64 values:

===== =============== ===========================================================
 byte  slot            values
===== =============== ===========================================================
   64  device state    position xyz, quaternion wxyz, linear, angular velocity, buttons
  256  device command  force xyz, torque xyz (device base frame)
  512  robot state     position, quaternion wxyz, linear, angular velocity, dof,
                       6x7 Jacobian column by column
 1024  robot command   mode (0 wrench, 1 joint torques, 2 hold pose), dof, 7 values
===== =============== ===========================================================

Writers make the sequence odd, write, then make it even; readers keep a copy
only if the sequence was even and unchanged across it (a seqlock). The
ordering of plain stores this relies on holds on x86-64 (total store order).
"""

from __future__ import annotations

import mmap
import os
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import DeviceError, ShapeError
from ._config import pose_matrix, quaternion_wxyz, twist_vector

MAGIC = b"SPHLSHM\x00"
LAYOUT_VERSION = 1
REGION_LEN = 2048
DEVICE_STATE, DEVICE_COMMAND, ROBOT_STATE, ROBOT_COMMAND = 64, 256, 512, 1024
_SLOT_VALUES = {DEVICE_STATE: 14, DEVICE_COMMAND: 6, ROBOT_STATE: 56, ROBOT_COMMAND: 9}
_MODES = {0: "wrench", 1: "joint_torques", 2: "hold_pose"}


@dataclass(frozen=True)
class RobotCommand:
    """A command of the loop for the robot. ``mode``: ``"wrench"`` (``values``
    force xyz, torque xyz, world frame), ``"joint_torques"`` (``values`` the
    dof torques) or ``"hold_pose"`` (``T_world_ee`` to hold: the safe state)."""

    mode: str
    values: NDArray[np.float64]
    T_world_ee: NDArray[np.float64] | None
    stamp_ns: int
    sequence: int


def _matrix(position: NDArray[np.float64], q: NDArray[np.float64]) -> NDArray[np.float64]:
    w, x, y, z = q / np.linalg.norm(q)
    t = np.eye(4)
    t[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    t[:3, 3] = position
    return t


class SharedMemoryRegion:
    """A mapped region (created and initialised when the file is new or empty)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
        try:
            size = os.fstat(fd).st_size
            if size == 0:
                os.ftruncate(fd, REGION_LEN)
            elif size != REGION_LEN:
                raise DeviceError(
                    f"{self.path} is {size} bytes, a layout-{LAYOUT_VERSION} region is {REGION_LEN}"
                )
            self._map = mmap.mmap(fd, REGION_LEN)
        finally:
            os.close(fd)
        if size == 0:
            self._map[0:16] = MAGIC + struct.pack("<II", LAYOUT_VERSION, REGION_LEN)
        magic = bytes(self._map[0:8])
        version, length = struct.unpack_from("<II", self._map, 8)
        if magic != MAGIC or version != LAYOUT_VERSION or length != REGION_LEN:
            raise DeviceError(f"{self.path} is not a layout-{LAYOUT_VERSION} spectele region")
        self._words = np.frombuffer(self._map, dtype="<u8")
        self._values = np.frombuffer(self._map, dtype="<f8")

    def close(self) -> None:
        del self._words, self._values
        self._map.close()

    def _write(self, slot: int, values: NDArray[np.float64], stamp_ns: int | None) -> None:
        w = slot // 8
        seq = int(self._words[w])
        start = seq + 1 if seq % 2 == 0 else seq + 2
        self._words[w] = start
        self._words[w + 1] = time.monotonic_ns() if stamp_ns is None else stamp_ns
        self._values[w + 2 : w + 2 + len(values)] = values
        self._words[w] = start + 1

    def _read(self, slot: int, tries: int = 100) -> tuple[int, int, NDArray[np.float64]] | None:
        w = slot // 8
        n = _SLOT_VALUES[slot]
        for _ in range(tries):
            before = int(self._words[w])
            if before % 2:
                continue
            stamp = int(self._words[w + 1])
            values = self._values[w + 2 : w + 2 + n].copy()
            if int(self._words[w]) == before:
                return before, stamp, values
        return None

    def write_robot_state(
        self,
        T_world_ee: Any,
        twist: Any,
        jacobian: Any = None,
        stamp_ns: int | None = None,
    ) -> None:
        """The robot's end-effector pose, twist (6,) and Jacobian (6, dof)
        (default: the 6x6 identity of a Cartesian end effector)."""
        t = pose_matrix(T_world_ee, "T_world_ee")
        v = twist_vector(twist, "twist")
        j = np.eye(6) if jacobian is None else np.asarray(jacobian, dtype=np.float64)
        if j.ndim != 2 or j.shape[0] != 6 or not 1 <= j.shape[1] <= 7:
            raise ShapeError(f"jacobian must have shape (6, dof), 1 <= dof <= 7, got {j.shape}")
        values = np.zeros(56)
        values[:3] = t[:3, 3]
        values[3:7] = quaternion_wxyz(t[:3, :3])
        values[7:13] = v
        values[13] = j.shape[1]
        values[14 : 14 + 6 * j.shape[1]] = j.T.reshape(-1)
        self._write(ROBOT_STATE, values, stamp_ns)

    def write_device_state(
        self, T_base_handle: Any, twist: Any, buttons: int = 0, stamp_ns: int | None = None
    ) -> None:
        """The haptic handle's pose and twist (6,) in the device base frame, and its buttons."""
        t = pose_matrix(T_base_handle, "T_base_handle")
        values = np.zeros(14)
        values[:3] = t[:3, 3]
        values[3:7] = quaternion_wxyz(t[:3, :3])
        values[7:13] = twist_vector(twist, "twist")
        values[13] = float(buttons)
        self._write(DEVICE_STATE, values, stamp_ns)

    def read_robot_command(self) -> RobotCommand | None:
        """The loop's last robot command, None before the first (or on a torn read)."""
        got = self._read(ROBOT_COMMAND)
        if got is None or got[0] == 0:
            return None
        seq, stamp, v = got
        mode = _MODES.get(int(v[0]), "unknown")
        pose = _matrix(v[2:5], v[5:9]) if mode == "hold_pose" else None
        return RobotCommand(mode, v[2 : 2 + int(v[1])].copy(), pose, stamp, seq)

    def read_device_command(self) -> tuple[NDArray[np.float64], int] | None:
        """The loop's last device wrench (6,) and its timestamp, None before the first."""
        got = self._read(DEVICE_COMMAND)
        if got is None or got[0] == 0:
            return None
        return got[2], got[1]
