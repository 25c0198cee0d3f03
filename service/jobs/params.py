"""Typed job parameters: the base of the one model per job kind.

A job's parameters are validated once, when the job is submitted (:meth:`JobParams.build`: a
bad value is a 422 naming the field), stored as JSON in the job's row
(:meth:`JobParams.stored`), and parsed back into the same model by the handler that runs it
(:meth:`JobParams.from_stored`). The stored keys are the model's field names, so rows written
before a field was added parse with the field's default.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Self

from pydantic import BaseModel, ConfigDict, ValidationError

from service.jobs.context import JobFailed
from service.kit.errors import InvalidInput, problem_entry


class JobParams(BaseModel):
    """What a job of one kind needs to run; immutable once submitted."""

    model_config = ConfigDict(frozen=True, extra="ignore")

    @classmethod
    def build(cls, *, loc: Sequence[str | int] = ("body",), **fields: Any) -> Self:
        """The parameters from ``fields``, validated (a model among them is validated again
        from its fields); InvalidInput (422) naming every bad field under ``loc`` (where the
        request carried them)."""
        document = {
            key: value.model_dump() if isinstance(value, BaseModel) else value
            for key, value in fields.items()
        }
        try:
            return cls.model_validate(document)
        except ValidationError as error:
            entries = [
                problem_entry(
                    (*loc, *entry["loc"]),
                    f"`{'.'.join(map(str, entry['loc']))}`: {entry['msg']}",
                    error_type=entry["type"],
                )
                for entry in error.errors(include_url=False)
            ]
            raise InvalidInput(
                "; ".join(entry["message"] for entry in entries), errors=entries
            ) from None

    @classmethod
    def from_stored(cls, stored: Mapping[str, Any]) -> Self:
        """The parameters of a stored job row; JobFailed (the job fails, saying why) if the
        row cannot be read as this kind's parameters."""
        try:
            return cls.model_validate(dict(stored))
        except ValidationError as error:
            raise JobFailed(f"the job's stored parameters are not readable: {error}") from None

    def stored(self) -> dict[str, Any]:
        """The JSON document stored in the job's row."""
        return self.model_dump(mode="json")
