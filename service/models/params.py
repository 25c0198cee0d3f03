"""The parameters of the model registry's jobs: ``training`` and ``scoring``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Self

from pydantic import Field, field_validator, model_validator

from service.jobs.params import JobParams
from service.models.schemas import AnfisSettings


class TrainingParams(JobParams):
    """Fit ``anfis`` on ``dataset_id`` and register the next version of ``name``."""

    name: str
    robot_id: str
    robot_name: str
    dataset_id: str
    anfis: AnfisSettings
    description: str = ""
    tags: list[str] = Field(default_factory=list)

    @field_validator("anfis", mode="before")
    @classmethod
    def _stored_before_targets(cls, value: Any) -> Any:
        # Rows stored before `anfis.target` existed trained on the sag.
        if isinstance(value, Mapping) and "target" not in value:
            return {**value, "target": "sag"}
        return value


class ScoringParams(JobParams):
    """Score at the effector the version the training job ``training_job_id`` registers, or
    the version ``model_version_id`` (``version`` of ``name``, asked again with ``force``)."""

    training_job_id: str | None = None
    model_version_id: str | None = None
    name: str | None = None
    version: int | None = None
    force: bool | None = None

    @model_validator(mode="after")
    def _one_version(self) -> Self:
        if (self.training_job_id is None) == (self.model_version_id is None):
            raise ValueError("give exactly one of `training_job_id` and `model_version_id`")
        return self

    def stored(self) -> dict[str, Any]:
        """The fields given (a training's scoring job stores no version fields)."""
        return self.model_dump(mode="json", exclude_none=True)
