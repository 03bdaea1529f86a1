"""Exceptions raised by spectele.

Every error is a :class:`SpecteleError`; most are also the builtin that fits
(``ValueError`` for bad arguments, ``MemoryError`` for requests too large for
the machine), so ``except ValueError`` works as users expect.
"""

from __future__ import annotations


class SpecteleError(Exception):
    """Base class of every error spectele raises."""


class BandwidthError(SpecteleError, ValueError):
    """A bandwidth that is not a power of two in the supported range."""


class ShapeError(SpecteleError, ValueError):
    """An array of the wrong shape, length or dtype."""


class NonFiniteError(SpecteleError, ValueError):
    """NaN or infinite values where finite numbers are needed."""


class EmptyInputError(SpecteleError, ValueError):
    """An empty input where at least one element is needed."""


class NormalError(SpecteleError, ValueError):
    """A normal vector of (almost) zero length."""


class OutOfRangeError(SpecteleError, ValueError):
    """A value outside the accepted range."""


class NotRealFunctionError(SpecteleError, ValueError):
    """Harmonic coefficients that do not describe a real function on the sphere."""


class TooLargeError(SpecteleError, MemoryError):
    """A request that would need more memory than the machine has."""


class FileFormatError(SpecteleError, ValueError):
    """A file that is not in a supported format, or is malformed or truncated."""


class MissingFileError(SpecteleError, FileNotFoundError):
    """A file to read that does not exist."""


class NotRigidError(SpecteleError, ValueError):
    """A 4x4 matrix that is not a rigid transform (orthonormal rotation, last row 0 0 0 1)."""


class ConfigError(SpecteleError, ValueError):
    """A haptic-loop configuration that cannot be used (unknown key, bad value)."""


class DeviceError(SpecteleError, OSError):
    """A device, robot, socket or shared-memory region that could not be opened or used."""


class LoopStateError(SpecteleError, RuntimeError):
    """A request that needs the haptic loop in another state (e.g. started twice)."""


__all__ = [
    "BandwidthError",
    "ConfigError",
    "DeviceError",
    "EmptyInputError",
    "FileFormatError",
    "LoopStateError",
    "MissingFileError",
    "NonFiniteError",
    "NormalError",
    "NotRigidError",
    "NotRealFunctionError",
    "OutOfRangeError",
    "ShapeError",
    "SpecteleError",
    "TooLargeError",
]
