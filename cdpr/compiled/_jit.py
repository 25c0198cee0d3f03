"""The one decorator of the kernels: numba's nopython mode, cached, with IEEE float semantics
(``error_model="numpy"``: a division by zero gives inf or NaN, as in the numpy reference)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba

F = TypeVar("F", bound=Callable[..., Any])


def jit(function: F) -> F:
    """``numba.njit(cache=True, error_model="numpy", nogil=True)``."""
    return numba.njit(cache=True, error_model="numpy", nogil=True)(function)  # type: ignore[no-any-return]
