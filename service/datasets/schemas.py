"""Request and response bodies of the datasets API."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from service.kit.schemas import (
    ITEMS_DESCRIPTION,
    LIMIT_DESCRIPTION,
    MAX_COORDINATE,
    OFFSET_DESCRIPTION,
    TOTAL_DESCRIPTION,
    CableModel,
    Statics,
    StrictModel,
    TensionMethod,
    WholeNumber,
)
from service.robots.defaults import IKMethods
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


Angle = Annotated[
    float, Field(strict=True, allow_inf_nan=False, ge=-MAX_COORDINATE, le=MAX_COORDINATE)
]
Angles = Annotated[
    list[Angle], Field(min_length=3, max_length=3, description="[roll, pitch, yaw], rad")
]


class OrientationBox(StrictModel):
    """Bounds of a platform's (roll, pitch, yaw), rad: `min` <= `max` on every angle (equal
    bounds hold that angle)."""

    min: Angles = Field(description="Lower bounds [roll, pitch, yaw], rad")
    max: Angles = Field(description="Upper bounds [roll, pitch, yaw], rad")


class DatasetCreate(IKMethods, StrictModel):
    """Generate ``n_train + n_check`` feasible points and their sag by the chosen method."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "n_train": 3998,
                    "n_check": 1001,
                    "sampling": "sobol",
                    "seed": 1,
                    "cable_model": "catenary",
                    "tension_method": "lp",
                    "statics": "decoupled",
                },
                {
                    "n_train": 800,
                    "n_check": 200,
                    "sampling": "grid",
                    "tension_method": "min_norm",
                    "name": "grid-min_norm-small",
                    "workspace_box": {"min": [-2, -2, 0.5], "max": [2, 2, 2]},
                },
            ]
        }
    )

    n_train: WholeNumber = Field(ge=2, le=MAX_TRAIN, description="Training points")
    n_check: WholeNumber = Field(default=0, ge=0, le=MAX_CHECK, description="Checking points")
    sampling: Sampling = Field(
        default="uniform",
        description="`uniform`: independent draws; `sobol`: one scrambled Sobol sequence; "
        "`grid`: the coarsest regular grid with enough feasible nodes, thinned "
        "evenly (the seed then only picks the checking nodes)",
    )
    seed: WholeNumber | None = Field(
        default=None,
        ge=0,
        le=MAX_SEED,
        description="Same request and seed, byte-identical data; default: drawn by the "
        "server and stored in the dataset's `spec`",
    )
    name: str | None = Field(
        default=None,
        pattern=DATASET_NAME_PATTERN,
        description="Default: made of the sampling, the tension method "
        "(and a cable model or statics other than the defaults), the "
        "counts and the seed, e.g. `sobol-min_norm-3998+1001-seed1`",
    )
    workspace_box: WorkspaceBox | None = Field(
        default=None, description="Sampling box, m; default: the robot's `workspace_box`"
    )
    orientation_box: OrientationBox | None = Field(
        default=None,
        description="A platform robot's orientations, drawn with the positions (`uniform`, "
        "`sobol`; `grid` takes only equal bounds, one orientation held); default: zero "
        "orientation. The points are then 6 numbers [x, y, z, roll, pitch, yaw]. A point-mass "
        "robot has none: 422",
    )


class DatasetSubmitted(BaseModel):
    job_id: str = Field(description="The generation job: poll `GET /api/v1/jobs/{job_id}`")
    dataset_id: str = Field(
        description="The dataset, `queued` until its job runs: `GET /api/v1/datasets/{dataset_id}`"
    )


class InputStats(BaseModel):
    min: float = Field(description="Smallest coordinate, m (an angle: rad)")
    max: float = Field(description="Largest coordinate, m (an angle: rad)")
    mean: float = Field(description="Mean coordinate, m (an angle: rad)")


class SagStats(BaseModel):
    cable: int = Field(description="1-based cable number")
    min: float = Field(description="Smallest sag, m")
    max: float = Field(description="Largest sag, m")
    mean: float = Field(description="Mean sag, m")
    std: float = Field(description="Population standard deviation of the sag, m")


class SplitSummary(BaseModel):
    n: int = Field(description="Points in the split")
    inputs: dict[str, InputStats] | None = Field(
        description="`x`, `y`, `z` (and `roll`, `pitch`, `yaw`, rad, for a platform robot's "
        "dataset); null if n = 0"
    )
    sag: list[SagStats] | None = Field(description="Per cable, m; null if n = 0")
    outside_workspace_box: int | None = Field(
        description="Points outside the robot's `workspace_box` (null: the robot has none)"
    )


class DatasetSummary(BaseModel):
    train: SplitSummary = Field(description="The training split")
    check: SplitSummary = Field(description="The checking split (n = 0 if it has none)")
    sampling: dict[str, Any] | None = Field(
        default=None, description="Generated datasets: `candidates` drawn and `acceptance`"
    )


class Physics(BaseModel):
    """What made the targets: the methods of a generated dataset (null for uploaded
    measurements: unknown) and the robot revision."""

    cable_model: CableModel | None = Field(description="Null: unknown (uploaded data)")
    tension_method: TensionMethod | None = Field(description="Null: unknown (uploaded data)")
    statics: Statics | None = Field(description="Null: unknown (uploaded data)")
    sampling: Sampling | None = Field(
        description="How the points were drawn; null for uploaded data"
    )
    robot_id: str | None = Field(description="The robot revision the data belong to")
    robot_revision: int | None = Field(description="Its revision number")


class DatasetPublic(BaseModel):
    id: str = Field(description="The dataset's id (UUID)")
    name: str = Field(
        description="As asked, or made of the sampling, methods, counts and seed "
        "(generated) or the file name (uploaded)"
    )
    robot_id: str = Field(description="The robot revision the data belong to")
    robot_name: str = Field(description="That revision's robot name")
    robot_revision: int = Field(description="That revision's number")
    source: Source = Field(
        description="`generated` by a job from the model, or `uploaded` measurements"
    )
    spec: dict[str, Any] = Field(
        description="The generation request (with its seed and box) or what was uploaded"
    )
    physics: Physics = Field(
        description="The physics of the targets, as a model version "
        "trained on the dataset records it"
    )
    n_cables: int = Field(description="Sag columns: the robot's cables")
    n_train: int = Field(description="Training points")
    n_check: int = Field(description="Checking points")
    status: DatasetStatus = Field(
        description="`ready` once the data are complete, else the status of the job that makes them"
    )
    error: str | None = Field(description="Why its job failed (null: it did not)")
    job_id: str | None = Field(description="The job that generates it (null: uploaded)")
    summary: DatasetSummary | None = Field(description="Null until ready")
    checksum: str | None = Field(
        description="SHA-256 of the stored float64 bytes (see docs/api.md); null until ready"
    )
    created_at: str = Field(description="When it was asked for or uploaded (ISO 8601, UTC)")
    ready_at: str | None = Field(
        description="When its data were complete (ISO 8601, UTC); null until ready"
    )


class DatasetList(BaseModel):
    items: list[DatasetPublic] = Field(description=ITEMS_DESCRIPTION)
    total: int = Field(description=TOTAL_DESCRIPTION)
    limit: int = Field(description=LIMIT_DESCRIPTION)
    offset: int = Field(description=OFFSET_DESCRIPTION)
