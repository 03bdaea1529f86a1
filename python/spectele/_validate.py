"""Argument checks shared by the public functions: turn array-likes into the
float64 arrays the native core takes, or raise an error that says what was
wrong and what is accepted."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import EmptyInputError, NonFiniteError, ShapeError


def real_array(value: Any, name: str, ndim: int, shape_hint: str) -> NDArray[np.float64]:
    """``value`` as a C-contiguous float64 array of ``ndim`` dimensions, all finite."""
    try:
        array = np.ascontiguousarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ShapeError(f"{name} must be a real array of shape {shape_hint}: {error}") from None
    if array.ndim != ndim:
        raise ShapeError(f"{name} must have shape {shape_hint}, got shape {array.shape}")
    check_finite(array, name)
    return array


def complex_array(value: Any, name: str, shape_hint: str) -> NDArray[np.complex128]:
    """``value`` as a C-contiguous 1-D complex128 array, all finite."""
    try:
        array = np.ascontiguousarray(value, dtype=np.complex128)
    except (TypeError, ValueError) as error:
        raise ShapeError(f"{name} must be a complex array of shape {shape_hint}: {error}") from None
    if array.ndim != 1:
        raise ShapeError(f"{name} must have shape {shape_hint}, got shape {array.shape}")
    check_finite(array, name)
    return array


def check_finite(array: NDArray[Any], name: str) -> None:
    """Raise :class:`NonFiniteError` naming the first NaN or infinite entry."""
    finite = np.isfinite(array)
    if not finite.all():
        where = tuple(int(i) for i in np.argwhere(~finite)[0])
        raise NonFiniteError(f"{name} contains NaN or infinite values (first at index {where})")


def vectors(value: Any, name: str) -> NDArray[np.float64]:
    """An (N, 3) float64 array with N >= 1."""
    array = real_array(value, name, 2, "(N, 3)")
    if array.shape[1] != 3:
        raise ShapeError(f"{name} must have shape (N, 3), got shape {array.shape}")
    if array.shape[0] == 0:
        raise EmptyInputError(f"{name} is empty; at least one row is needed")
    return array
