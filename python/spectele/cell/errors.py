"""Errors raised by the simulated robot cell."""

from __future__ import annotations

from ..errors import SpecteleError


class UnreachableError(SpecteleError, ValueError):
    """A target pose the arm cannot reach within its joint limits.

    ``position_error`` (m) and ``rotation_error`` (rad) are the residuals of the
    best solution found.
    """

    def __init__(self, message: str, position_error: float, rotation_error: float) -> None:
        super().__init__(message)
        self.position_error = position_error
        self.rotation_error = rotation_error


class UnknownFrameError(SpecteleError, ValueError):
    """A frame name the cell does not define."""


__all__ = ["UnknownFrameError", "UnreachableError"]
