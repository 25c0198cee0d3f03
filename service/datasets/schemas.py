"""Request and response bodies of the datasets API."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from service.kit.schemas import CableModel, IKMethods, Statics, StrictModel, TensionMethod
from service.robots.schemas import WorkspaceBox

Sampling = Literal["uniform", "sobol", "grid"]
Source = Literal["generated", "uploaded"]
DatasetStatus = Literal["ready", "queued", "running", "failed", "cancelled"]
Split = Literal["train", "check"]
DATASET_ID_PATTERN = r"^[0-9a-fA-F-]{36}$"
# No control characters, C0 or C1 (names end up in CSV file names, logs and terminals, where
# ESC and CSI start escape sequences).
DATASET_NAME_PATTERN = r"^[^\x00-\x1f\x7f-\x9f]{1,128}$"

# Limits of one dataset: a 5,000,000-point dataset of a 4-cable robot is 280 MB of float64.
MAX_TRAIN = 4_000_000
MAX_CHECK = 1_000_000
MAX_VALUES = 40_000_000  # points x (3 + cables): bounds the worker's memory for many cables
MAX_SEED = 2**63 - 1


class DatasetCreate(IKMethods, StrictModel):
    """Generate ``n_train + n_check`` feasible points and their sag by the chosen method."""

    n_train: int = Field(ge=2, le=MAX_TRAIN, description="Training points")
    n_check: int = Field(default=0, ge=0, le=MAX_CHECK, description="Checking points")
    sampling: Sampling = Field(
        default="uniform",
        description="`uniform`: independent draws; `sobol`: one scrambled Sobol sequence; "
                    "`grid`: the coarsest regular grid with enough feasible nodes, thinned "
                    "evenly (the seed then only picks the checking nodes)")
    seed: int | None = Field(
        default=None, ge=0, le=MAX_SEED,
        description="Same request and seed, byte-identical data; default: drawn by the "
                    "server and stored in the dataset's `spec`")
    name: str | None = Field(default=None, pattern=DATASET_NAME_PATTERN,
                             description="Default: made of the sampling, the tension method "
                             "(and a cable model or statics other than the defaults), the "
                             "counts and the seed, e.g. `sobol-min_norm-3998+1001-seed1`")
    workspace_box: WorkspaceBox | None = Field(
        default=None, description="Sampling box, m; default: the robot's `workspace_box`")


class DatasetSubmitted(BaseModel):
    job_id: str
    dataset_id: str


class InputStats(BaseModel):
    min: float
    max: float
    mean: float


class SagStats(BaseModel):
    cable: int = Field(description="1-based cable number")
    min: float
    max: float
    mean: float
    std: float


class SplitSummary(BaseModel):
    n: int
    inputs: dict[str, InputStats] | None = Field(description="`x`, `y`, `z`; null if n = 0")
    sag: list[SagStats] | None = Field(description="Per cable, m; null if n = 0")
    outside_workspace_box: int | None = Field(
        description="Points outside the robot's `workspace_box` (null: the robot has none)")


class DatasetSummary(BaseModel):
    train: SplitSummary
    check: SplitSummary
    sampling: dict[str, Any] | None = Field(
        default=None, description="Generated datasets: `candidates` drawn and `acceptance`")


class Physics(BaseModel):
    """What made the targets: the methods of a generated dataset (null for uploaded
    measurements: unknown) and the robot revision."""

    cable_model: CableModel | None = Field(description="Null: unknown (uploaded data)")
    tension_method: TensionMethod | None = Field(description="Null: unknown (uploaded data)")
    statics: Statics | None = Field(description="Null: unknown (uploaded data)")
    sampling: Sampling | None = Field(description="How the points were drawn; null for "
                                      "uploaded data")
    robot_id: str | None = Field(description="The robot revision the data belong to")
    robot_revision: int | None = Field(description="Its revision number")


class DatasetPublic(BaseModel):
    id: str
    name: str
    robot_id: str = Field(description="The robot revision the data belong to")
    robot_name: str
    robot_revision: int
    source: Source
    spec: dict[str, Any] = Field(description="The generation request (with its seed and box) "
                                             "or what was uploaded")
    physics: Physics = Field(description="The physics of the targets, as a model version "
                             "trained on the dataset records it")
    n_cables: int
    n_train: int
    n_check: int
    status: DatasetStatus = Field(description="`ready` once the data are complete, else the "
                                              "status of the job that makes them")
    error: str | None = Field(description="Why its job failed")
    job_id: str | None
    summary: DatasetSummary | None = Field(description="Null until ready")
    checksum: str | None = Field(
        description="SHA-256 of the stored float64 bytes (see docs/api.md); null until ready")
    created_at: str
    ready_at: str | None


class DatasetList(BaseModel):
    items: list[DatasetPublic]
    total: int
    limit: int
    offset: int
