"""The one decorator of the kernels: numba's nopython mode, cached, with IEEE float semantics
(``error_model="numpy"``: a division by zero gives inf or NaN, as in the numpy reference)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba
import numpy as np

F = TypeVar("F", bound=Callable[..., Any])
T = TypeVar("T")


def jit(function: F) -> F:
    """``numba.njit(cache=True, error_model="numpy", nogil=True)``."""
    return numba.njit(cache=True, error_model="numpy", nogil=True)(function)  # type: ignore[return-value]


def c_array(array: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    """``array`` as the kernels are compiled for it: C-contiguous, writable, of ``dtype`` (numba
    compiles a kernel again for a read-only or strided array: seconds, not microseconds)."""
    if array.dtype == dtype and array.flags.c_contiguous and array.flags.writeable:
        return array
    return np.array(array, dtype=dtype, order="C")


def kept_on(robot: Any, key: str, build: Callable[[Any], T]) -> T:
    """``build(robot)``, kept on the (immutable) robot under ``key`` after the first call."""
    found = robot.__dict__.get(key)
    if found is None:
        found = build(robot)
        object.__setattr__(robot, key, found)
    return found
