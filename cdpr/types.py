"""Array types shared by the core."""

from __future__ import annotations

from dataclasses import fields
from typing import Any, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class Rows:
    """Row selection and concatenation for the frozen result dataclasses whose every field has a
    leading pose axis (:class:`cdpr.statics.IKResult`, :class:`cdpr.forward.FKResult`)."""

    def take(self, indices: ArrayLike) -> Self:
        """The rows ``indices`` (an index array or a boolean mask) as a new result."""
        rows = np.asarray(indices)
        return type(self)(**{f.name: getattr(self, f.name)[rows] for f in fields(_any(self))})

    @classmethod
    def concatenate(cls, parts: list[Self]) -> Self:
        """Rows of several results, in order."""
        return cls(
            **{
                f.name: np.concatenate([getattr(p, f.name) for p in parts])
                for f in fields(_any(cls))
            }
        )


def _any(value: Any) -> Any:
    """A dataclass seen by the type checker as one (the mixin itself is not)."""
    return value
