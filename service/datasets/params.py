"""The parameters of the ``dataset`` job: the dataset to fill and the spec it is drawn to."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict

from service.datasets.schemas import Sampling
from service.jobs.params import JobParams
from service.kit.schemas import CableModel, Statics, TensionMethod


class SampledBox(BaseModel):
    """The box the points are drawn in, m (min < max on every axis, checked at submission), or
    the orientations', rad (min <= max)."""

    model_config = ConfigDict(frozen=True)

    min: list[float]
    max: list[float]


class DatasetParams(JobParams):
    """Draw ``n_train`` + ``n_check`` feasible points in ``workspace_box`` with ``sampling``
    and ``seed``, their sag solved with the three methods, into the dataset ``dataset_id``."""

    dataset_id: str
    n_train: int
    n_check: int
    sampling: Sampling
    seed: int
    workspace_box: SampledBox
    cable_model: CableModel
    tension_method: TensionMethod
    statics: Statics
    target: str = "sag_length"
    # A platform robot's: the orientations drawn (None: zero), and the stored inputs' width
    # (6: x, y, z, roll, pitch, yaw).
    orientation_box: SampledBox | None = None
    pose_size: int = 3

    def stored(self) -> dict[str, Any]:
        """The stored document; a point mass's names no orientation (as before platforms)."""
        stored = super().stored()
        if self.pose_size == 3:
            del stored["orientation_box"], stored["pose_size"]
        return stored

    def spec(self) -> dict[str, Any]:
        """The dataset's stored ``spec``: the parameters but the dataset's id."""
        stored = self.stored()
        del stored["dataset_id"]
        return stored
