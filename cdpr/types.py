"""Array types shared by the core."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import fields as dataclass_fields
from typing import Any, Self

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cdpr.status import STATUS_OK

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


class Rows:
    """Row selection, concatenation and column output for the frozen result dataclasses whose
    every field has a leading pose axis and whose ``status`` field holds the rows' statuses
    (:class:`cdpr.statics.IKResult`, :class:`cdpr.forward.FKResult`)."""

    @property
    def ok(self) -> np.ndarray:
        """(n,) bool: the rows whose status is ``ok``."""
        return np.asarray(_any(self).status == STATUS_OK)

    def to_columns(
        self, fields: Iterable[str] | None = None, *, as_lists: bool = True
    ) -> dict[str, Any]:
        """Column-oriented output, one entry per field: the one serialiser of the results.

        Parameters
        ----------
        fields : iterable of str, optional
            Names of fields, in the order wanted (default: every field in order; the HTTP
            API's IK columns are ``("status", *IK_COLUMNS)``).
        as_lists : bool
            True: JSON-ready lists, None for NaN (for ``json.dumps``). False: strings and bools
            (``status``, ``within_limits``) as lists, the numbers as C-contiguous float64
            arrays, for orjson with ``OPT_SERIALIZE_NUMPY`` (which writes NaN as null): no
            Python object per number, the service's fast path.
        """
        names = [f.name for f in dataclass_fields(_any(self))] if fields is None else fields
        out: dict[str, Any] = {}
        for name in names:
            value: np.ndarray = np.asarray(getattr(self, name))
            if value.dtype.kind in "USb":
                out[name] = value.tolist()
            elif not as_lists:
                out[name] = np.ascontiguousarray(value, dtype=np.float64)
            else:
                cleaned = value.astype(object)
                cleaned[~np.isfinite(value)] = None
                out[name] = cleaned.tolist()
        return out

    def take(self, indices: ArrayLike) -> Self:
        """The rows ``indices`` (an index array or a boolean mask) as a new result."""
        rows = np.asarray(indices)
        return type(self)(
            **{f.name: getattr(self, f.name)[rows] for f in dataclass_fields(_any(self))}
        )

    @classmethod
    def concatenate(cls, parts: list[Self]) -> Self:
        """Rows of several results, in order."""
        return cls(
            **{
                f.name: np.concatenate([getattr(p, f.name) for p in parts])
                for f in dataclass_fields(_any(cls))
            }
        )


def _any(value: Any) -> Any:
    """A dataclass seen by the type checker as one (the mixin itself is not)."""
    return value
