"""Checks and types shared by the spectral modules."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import BandwidthError, ShapeError

FloatArray = NDArray[np.float64]

#: Bandwidths the core accepts: powers of two in this range.
MIN_BANDWIDTH, MAX_BANDWIDTH = 2, 128


def non_negative_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise ShapeError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


def check_bandwidth(bandwidth: Any) -> None:
    b = non_negative_int(bandwidth, "bandwidth")
    if b < MIN_BANDWIDTH or b > MAX_BANDWIDTH or b & (b - 1):
        raise BandwidthError(
            f"bandwidth must be a power of two between {MIN_BANDWIDTH} and {MAX_BANDWIDTH}, got {b}"
        )
