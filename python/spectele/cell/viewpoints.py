"""Camera poses around a point, for acquiring a heap from several sides."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..errors import NonFiniteError, OutOfRangeError, ShapeError
from .transforms import make_transform

FloatArray = NDArray[np.float64]

#: Default viewpoint geometry: horizontal distance from and height above the centre (m).
#: About 0.52 m from the centre (a structured-light camera's working distance); with the
#: cell's layout all four default views above the table centre are reachable.
DEFAULT_RADIUS: float = 0.15
DEFAULT_HEIGHT: float = 0.50


def viewpoints_around(
    centre: FloatArray,
    radius: float = DEFAULT_RADIUS,
    height: float = DEFAULT_HEIGHT,
    count: int = 4,
    tilt: float | None = None,
    start_angle: float = 0.0,
) -> list[FloatArray]:
    """``count`` camera poses ``T_world_camera`` (OpenCV optical frames) around ``centre``.

    Camera ``k`` sits at ``centre + (radius cos a, radius sin a, height)`` with
    ``a = start_angle + 2 pi k / count`` (from the +x side, counter-clockwise seen from
    above). Its optical axis (z) lies in the vertical plane through ``centre`` and
    points down and inwards: at the centre when ``tilt`` is None, else at ``tilt`` rad
    from straight down. Its x axis is horizontal (counter-clockwise tangent), y = z x x.
    """
    c = np.asarray(centre, dtype=np.float64)
    if c.shape != (3,):
        raise ShapeError(f"centre must be a 3-vector, got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise NonFiniteError("centre contains NaN or infinite values")
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise OutOfRangeError(f"count must be a positive integer, got {count!r}")
    if not radius >= 0.0:
        raise OutOfRangeError(f"radius must be >= 0 m, got {radius}")
    if not height > 0.0:
        raise OutOfRangeError(f"height must be > 0 m (cameras look down), got {height}")
    if tilt is None:
        tilt = float(np.arctan2(radius, height))
    elif not 0.0 <= tilt < np.pi / 2:
        raise OutOfRangeError(f"tilt must be in [0, pi/2) rad from straight down, got {tilt}")
    poses = []
    for k in range(count):
        a = start_angle + 2.0 * np.pi * k / count
        radial = np.array([np.cos(a), np.sin(a), 0.0])
        x = np.array([-np.sin(a), np.cos(a), 0.0])
        z = -np.sin(tilt) * radial - np.cos(tilt) * np.array([0.0, 0.0, 1.0])
        y = np.cross(z, x)
        position = c + radius * radial + np.array([0.0, 0.0, height])
        poses.append(make_transform(np.column_stack([x, y, z]), position))
    return poses


__all__ = ["DEFAULT_HEIGHT", "DEFAULT_RADIUS", "viewpoints_around"]
