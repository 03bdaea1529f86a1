"""The parallel-jaw gripper the planner places (hand frame: see DESIGN.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import OutOfRangeError

#: Gripper dimensions as the native core takes them.
GripperTuple = tuple[float, float, float, float, float, tuple[float, float, float]]


@dataclass(frozen=True)
class ParallelJawGripper:
    """A parallel-jaw gripper; every dimension in metres.

    Hand frame (TCP): origin midway between the pad centres, ``z`` the approach
    direction, ``y`` the closing axis, ``x = y cross z``. Pads span
    ``pad_length`` along ``z`` and ``pad_width`` along ``x``; the palm box
    ``palm_size`` (x, y, z) sits behind them.
    """

    max_opening: float = 0.070
    min_opening: float = 0.0
    pad_length: float = 0.060
    pad_width: float = 0.020
    pad_thickness: float = 0.010
    palm_size: tuple[float, float, float] = (0.080, 0.112, 0.078)

    def __post_init__(self) -> None:
        values = [
            self.max_opening,
            self.pad_length,
            self.pad_width,
            self.pad_thickness,
            *self.palm_size,
        ]
        if len(self.palm_size) != 3 or not all(
            isinstance(v, int | float) and np.isfinite(v) and 0 < v < 10 for v in values
        ):
            raise OutOfRangeError(
                "gripper dimensions must be lengths in (0, 10) m and palm_size three of them, "
                f"got {self}"
            )
        if not (0 <= self.min_opening < self.max_opening):
            raise OutOfRangeError(
                f"min_opening must be in [0, max_opening = {self.max_opening}), "
                f"got {self.min_opening}"
            )
        if self.palm_size[1] < self.max_opening or self.palm_size[0] < self.pad_width:
            raise OutOfRangeError(
                "the palm must be at least as wide as the max opening (y) and the pads (x), "
                f"got palm {self.palm_size}"
            )

    @classmethod
    def pg70(cls) -> ParallelJawGripper:
        """The Schunk PG70-like default of the design."""
        return cls()

    def as_tuple(self) -> GripperTuple:
        """The dimensions in the order the native core takes them."""
        px, py, pz = (float(v) for v in self.palm_size)
        return (
            float(self.max_opening),
            float(self.min_opening),
            float(self.pad_length),
            float(self.pad_width),
            float(self.pad_thickness),
            (px, py, pz),
        )


__all__ = ["ParallelJawGripper"]
