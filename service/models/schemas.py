"""Request and response bodies of the model registry."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from fastapi import Path, Query
from pydantic import BaseModel, ConfigDict, Field, field_validator

from service.kit.schemas import (
    ITEMS_DESCRIPTION,
    LIMIT_DESCRIPTION,
    OFFSET_DESCRIPTION,
    TOTAL_DESCRIPTION,
    CableModel,
    Statics,
    StrictModel,
    TensionMethod,
)
from service.robots.schemas import NAME_PATTERN, REFERENCE_PATTERN, ErrorSummary

# The choices of cdpr.anfis (MF_TYPES, INITS, METHODS), spelled out for the OpenAPI schema;
# a test keeps them equal.
MfType = Literal["gbell", "gauss", "gauss2"]
Init = Literal["grid", "fcm"]
Method = Literal["hybrid", "lm", "backprop"]
Split = Literal["train", "check"]
PlotKind = Literal["training_curves", "error_histogram", "response_surface"]

# An alias starts with a letter, so that `name@3` can never be mistaken for a version number.
ALIAS_PATTERN = r"^[A-Za-z][A-Za-z0-9._-]{0,63}$"
TAG_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9 ._:/=+-]{0,63}$"
UUID_PATTERN = r"^[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{12}$"
OPTIONAL_UUID_PATTERN = (
    r"^([0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-"
    r"[0-9a-fA-F]{12})?$"
)
# No NUL (PostgreSQL text cannot hold it) nor other control characters but tab and newlines.
TEXT_PATTERN = r"^[^\x00-\x08\x0b\x0c\x0e-\x1f\x7f]*$"
MAX_MFS_PER_INPUT = 10
MAX_VERSION = 10**9
# A registered model used as the sag surrogate of an IK or trajectory request: `name@alias` (an
# alias starts with a letter), `name/version`, or `name` (its latest version not archived).
SURROGATE_PATTERN = (
    r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}"
    r"(@[A-Za-z][A-Za-z0-9._-]{0,63}|/[1-9][0-9]{0,8})?$"
)
SURROGATE_DESCRIPTION = (
    'A registered ANFIS model of this robot\'s name: `"<name>@<alias>"`, '
    '`"<name>/<version>"` or `"<name>"` (its highest version not archived)'
)
SurrogateRef = Annotated[str, Field(pattern=SURROGATE_PATTERN)]
ALLOW_PHYSICS_MISMATCH_DESCRIPTION = (
    "With `surrogate`: `cable_model`, `tension_method` and `statics` left out are the "
    "surrogate's (those of its dataset, `physics` of the version); one set to another value is "
    "a 422 naming it, unless this is true (then the exact solve uses the request's methods and "
    "`error` is the difference of two physics, not the surrogate's error)"
)


def _not_bool(value: Any) -> Any:
    # JSON `true` is not a count (pydantic would read it as 1).
    if isinstance(value, bool):
        raise ValueError("must be an integer, not a boolean")
    return value


ModelName = Annotated[
    str,
    Field(
        pattern=NAME_PATTERN,
        min_length=1,
        max_length=64,
        description="Letters, digits, `.`, `_`, `-` (as robot names)",
        examples=["paper-sag"],
    ),
]
Alias = Annotated[
    str, Field(pattern=ALIAS_PATTERN, min_length=1, max_length=64, examples=["production"])
]
Tag = Annotated[str, Field(pattern=TAG_PATTERN, min_length=1, max_length=64)]
Description = Annotated[str, Field(max_length=2000, pattern=TEXT_PATTERN)]
Tags = Annotated[list[Tag], Field(max_length=32, description="Free labels, up to 32")]
MfCount = Annotated[int, Field(ge=2, le=MAX_MFS_PER_INPUT)]

# Path and query parameters.
ModelNamePath = Annotated[
    str, Path(pattern=NAME_PATTERN, min_length=1, max_length=64, description="The model's name")
]
VersionPath = Annotated[int, Path(ge=1, le=MAX_VERSION, description="The version number")]
AliasPath = Annotated[
    str,
    Path(
        pattern=ALIAS_PATTERN,
        min_length=1,
        max_length=64,
        description="Starts with a letter, e.g. `production`",
    ),
]
VersionsQuery = Annotated[
    str,
    Query(
        pattern=r"^[1-9][0-9]{0,8}(,[1-9][0-9]{0,8}){1,9}$",
        description="2 to 10 version numbers, comma-separated",
        examples=["1,2"],
    ),
]


Target = Literal["auto", "sag", "horizontal_force"]


class AnfisSettings(StrictModel):
    """Hyper-parameters of ``cdpr.anfis.ANFIS``, by the same names (the defaults are the
    service's: see docs/api.md, "Training"), and what the rule base learns (``target``)."""

    target: Target = Field(
        default="auto",
        description="What the rule base learns: `sag` (the sag of every cable, m: the seed "
        "paper's); `horizontal_force` (ln H of every cable, from which the sag follows "
        "through the catenary after H is projected onto the equilibrium of the data's "
        'statics: docs/api.md, "What a surrogate predicts"); `auto`: `horizontal_force` '
        "unless the data are of straight cables. The training curves are in the target's "
        "units (ln H, or m); the version's metrics are always of the sag, m",
    )

    mfs_per_input: MfCount | Annotated[list[MfCount], Field(min_length=3, max_length=3)] = Field(
        default=3, description="Membership functions per input (x, y, z): one count, or three"
    )
    mf_type: MfType = Field(
        default="gbell",
        description="Membership family: `gbell`, "
        "`gauss` or `gauss2` (MATLAB's gbellmf, gaussmf, gauss2mf)",
    )
    init: Init = Field(
        default="grid",
        description="`grid`: evenly spaced functions over each "
        "input's range; `fcm`: fuzzy c-means centres per input",
    )
    method: Method = Field(
        default="lm",
        description="`hybrid` (Jang's: least squares for "
        "the consequents, gradient descent for the premise), `lm` "
        "(Levenberg-Marquardt on the premise) or `backprop` (gradient "
        "descent on everything)",
    )
    epochs: int = Field(
        default=20,
        ge=1,
        le=10_000,
        description="Training epochs (passes over "
        "the training split); per cable, the parameters kept are those of the "
        "epoch with the lowest checking RMSE (training RMSE without a check "
        "split)",
    )
    error_goal: float = Field(
        default=0.0,
        ge=0,
        le=1e3,
        allow_inf_nan=False,
        description="m; an output stops learning at this training RMSE",
    )
    initial_step_size: float = Field(
        default=0.01,
        gt=0,
        le=1e3,
        allow_inf_nan=False,
        description="Length of the first gradient step in premise-parameter space (Jang's kappa)",
    )
    step_size_decrease_rate: float = Field(
        default=0.9,
        gt=0,
        le=1,
        allow_inf_nan=False,
        description="Jang's step-size rule: factor after the error went up, down, up, down",
    )
    step_size_increase_rate: float = Field(
        default=1.1,
        ge=1,
        le=100,
        allow_inf_nan=False,
        description="Jang's step-size rule: factor after four reductions of the error in a row",
    )
    seed: int | None = Field(
        default=None, ge=0, le=2**32 - 1, description="Seed of the fuzzy c-means initialisation"
    )
    lse_regularization: float = Field(
        default=1e-10,
        ge=0,
        le=1,
        allow_inf_nan=False,
        description="Relative ridge of the consequents' least "
        "squares (guards rules that never fire)",
    )

    _integers = field_validator("epochs", "seed", mode="before")(_not_bool)

    @field_validator("mfs_per_input", mode="before")
    @classmethod
    def _one_count_or_three(cls, value: Any) -> Any:
        """Checked here so that an error names `anfis.mfs_per_input` (not a union member)."""
        counts = value if isinstance(value, list) else [value]
        if isinstance(value, list) and len(value) != 3:
            raise ValueError(f"must be one count or three (x, y, z), got {len(value)}")
        for count in counts:
            whole = (
                isinstance(count, int | float)
                and not isinstance(count, bool)
                and (float(count).is_integer())
            )
            if not whole or not 2 <= count <= MAX_MFS_PER_INPUT:
                raise ValueError(
                    f"each count must be an integer in [2, {MAX_MFS_PER_INPUT}], got {count!r}"
                )
        return value


class ModelCreate(StrictModel):
    """Train the next version of `name` on a dataset (a job)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "name": "paper-sag",
                    "robot_id": "paper",
                    "dataset_id": "0b6f4f2e-3c1d-4e8a-9b7c-2d5e8f1a4c3b",
                    "anfis": {"mfs_per_input": 3, "mf_type": "gbell", "epochs": 10},
                    "description": "Sag of the paper's robot, lp tensions",
                    "tags": ["lp", "paper"],
                }
            ]
        }
    )

    name: ModelName
    robot_id: str = Field(
        min_length=1,
        max_length=80,
        pattern=REFERENCE_PATTERN,
        description="The robot revision: id, name (latest) or `name@revision`",
    )
    dataset_id: str = Field(
        pattern=UUID_PATTERN,
        description=(
            "A dataset of a revision of the same robot name, with the robot's number of cables: "
            "ready, or still being generated (queued or running), in which case the training job "
            "waits for the dataset's job and fails if that job fails or is cancelled"
        ),
    )
    anfis: AnfisSettings = Field(
        default_factory=AnfisSettings,
        description="Hyper-parameters of the ANFIS (default: the "
        "toolbox's, 3 gbell functions per input, 10 epochs)",
    )
    description: Description = Field(
        default="", description="Free text for the new version, up to 2,000 characters"
    )
    tags: Tags = Field(default_factory=list)


class ScoreRequest(StrictModel):
    force: bool = Field(
        default=False,
        description="Score it again though it is scored already (without it: 409 naming "
        "`force`); the score, and its gate, stay until the job replaces them",
    )


class ScoringSubmitted(BaseModel):
    job_id: str = Field(
        description="The `scoring` job: poll `GET /api/v1/jobs/{job_id}`; its `result` has the gate"
    )
    name: str = Field(description="The model's name")
    version: int = Field(description="The version scored")
    model_version_id: str = Field(description="Its id")


class ModelSubmitted(BaseModel):
    job_id: str = Field(description="The training job: poll `GET /api/v1/jobs/{job_id}`")
    name: str = Field(description="The model's name")
    version: None = Field(
        default=None,
        description="Always null here: the number is allocated when the job "
        "succeeds and is then in the job's `result` (`name`, `version`, `model_version_id`)",
    )
    waits_for: str | None = Field(
        default=None,
        description="The dataset's job when the dataset was not ready yet: the "
        "training stays `queued` until that job succeeded (null: the dataset was ready)",
    )
    scoring_job_id: str | None = Field(
        default=None,
        description="The job that scores the new version at the end effector once the "
        "training succeeded (`metrics.position_error`, `gate`)",
    )


class ModelUpdate(StrictModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {"description": "Sag of the paper's robot; use `production` for the dashboard"}
            ]
        }
    )

    description: Description = Field(
        description="The model's new description (free text, up to 2,000 characters)"
    )


class VersionUpdate(StrictModel):
    """Only the fields given change."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "description": "Checked against measured sag on 2026-12-01",
                    "tags": ["lp", "checked"],
                },
                {"tags": ["candidate"]},
            ]
        }
    )

    description: Description | None = Field(
        default=None, description="The version's new description; left out: unchanged"
    )
    tags: Tags | None = Field(
        default=None,
        description="The version's new tags (replace the old ones), up to 32; left out: unchanged",
    )


class AliasSet(StrictModel):
    model_config = ConfigDict(
        json_schema_extra={"examples": [{"version": 1}, {"version": 1, "force": True}]}
    )

    version: int = Field(
        ge=1,
        le=MAX_VERSION,
        description="The version the alias points at from now on (not archived)",
    )
    force: bool = Field(
        default=False,
        description="Move it even where the gate refuses (409): a version worse than "
        "straight cables at the effector, or a move that changes the physics; the move is "
        "then recorded with the alias (`forced`: who, when, why)",
    )

    _integer = field_validator("version", mode="before")(_not_bool)


class Histogram(BaseModel):
    edges: list[float] = Field(
        description="Bin edges of surrogate minus target sag, m (shared by every cable)"
    )
    counts: list[list[int]] = Field(description="cable x bin")


class ModelErrors(BaseModel):
    """At the same poses: the surrogate, straight cables and the exact model of its data."""

    surrogate: ErrorSummary = Field(description="Exact chord plus the version's sag")
    straight: ErrorSummary = Field(description="The chords (sag ignored)")
    exact: ErrorSummary = Field(description="The physics of its dataset (0 for coupled)")
    worse_than_straight_fraction: float | None = Field(
        description="Share of the poses where the surrogate errs more than straight cables"
    )
    n_poses: int = Field(description="Poses asked (some may be outside the workspace)")


class Gate(BaseModel):
    worse_than_straight: bool = Field(
        description="The surrogate's max or p99 exceeds straight cables' on the poses or a path: "
        "an alias is moved to it only with `force`"
    )
    by: Literal["max", "p99"] | None = Field(description="Which measure (null: not worse)")
    on: str | None = Field(description="`poses` or the path's name (null: not worse)")
    surrogate: float | None = Field(description="Its value there, m")
    straight: float | None = Field(description="Straight cables' value there, m")
    message: str = Field(description="The verdict in words")


class PositionError(BaseModel):
    """`metrics.position_error`: where the effector settles (exact physics) for the lengths
    the version pays out, against straight cables and the exact model (docs/api.md)."""

    status: Literal["pending", "scored"] = Field(
        description="`pending` while its scoring job (`job_id`) has not finished"
    )
    job_id: str | None = Field(default=None, description="The scoring job (pending only)")
    version: int | None = Field(default=None, description="The score's format")
    exact: dict[str, str] | None = Field(
        default=None, description="The exact model's cable_model, tension_method, statics"
    )
    poses_source: str | None = Field(
        default=None,
        description="`check_split` or `train_split` of its dataset (at most 2,000 rows drawn "
        "with a fixed seed), or `workspace_grid` (no dataset)",
    )
    poses: ModelErrors | None = Field(default=None, description="On those poses")
    paths: dict[str, ModelErrors] | None = Field(
        default=None,
        description="Along the seed's `closed_curve` and `table_ii` path, where the robot's "
        "box holds them",
    )
    gate: Gate | None = Field(default=None, description="The verdict")
    seconds: float | None = Field(default=None, description="How long the scoring took")


class SplitMetrics(BaseModel):
    """Per cable: every list is indexed by cable."""

    n: int = Field(description="Rows of the split")
    rmse: list[float] = Field(description="Root-mean-square error of the predicted sag, m")
    mae: list[float] = Field(description="Mean absolute error of the predicted sag, m")
    max_abs_error: list[float] = Field(description="Largest absolute error of the predicted sag, m")
    r: list[float | None] = Field(description="Pearson r; null where undefined (constant)")
    histogram: Histogram = Field(description="Distribution of the errors, per cable")


class VersionMetrics(BaseModel):
    train: SplitMetrics | None = Field(default=None, description="On the training split")
    check: SplitMetrics | None = Field(default=None, description="On the checking split")
    position_error: PositionError | None = Field(
        default=None, description="At the end effector (null: registered before scores existed)"
    )


class Lineage(BaseModel):
    robot_id: str = Field(description="The robot revision the version is for")
    dataset_id: str | None = Field(
        description="The dataset it was trained (or measured) on; "
        "null for an import without a dataset"
    )
    job_id: str | None = Field(description="The training job that made it; null for an import")
    code_version: str = Field(description="The installed cdpr-sag version that made it")


class VersionPhysics(BaseModel):
    """The physics of the dataset a version was fitted (or, for an import, measured) on. An
    `ik` or trajectory request naming the version as `surrogate` uses these methods where it
    leaves them out, and is 422 where it sets one differently (docs/api.md)."""

    cable_model: CableModel | None = Field(description="Null: unknown (uploaded data)")
    tension_method: TensionMethod | None = Field(description="Null: unknown (uploaded data)")
    statics: Statics | None = Field(description="Null: unknown (uploaded data)")
    sampling: str | None = Field(description="`uniform`, `sobol` or `grid`; null for uploaded data")
    robot_id: str | None = Field(description="The robot revision of the dataset")
    robot_revision: int | None = Field(description="Its revision number")


class VersionSummary(BaseModel):
    name: str = Field(description="The model's name")
    version: int = Field(description="The version number: 1, 2, … in the order made")
    id: str = Field(description="The version's id (UUID)")
    source: Literal["trained", "imported"] = Field(
        description="`trained` by a training job, or `imported` from .fis files"
    )
    created_at: datetime = Field(description="When the version was stored (UTC)")
    archived: bool = Field(
        description="Archived: resolves by number only, never by alias nor as the latest"
    )
    archived_at: datetime | None = Field(description="When it was archived (null: it is not)")
    description: str = Field(description="Free text")
    tags: list[str] = Field(description="Free labels")
    aliases: list[str] = Field(description="The aliases that point at this version")
    checksum: str = Field(description="SHA-256 of the canonical JSON of `parameters`")
    n_cables: int = Field(description="Cables, i.e. sag outputs, of the model")
    lineage: Lineage = Field(description="Where it came from: robot, dataset, job, code")
    physics: VersionPhysics | None = Field(
        description="The physics of its dataset; null for an import without a dataset"
    )
    metrics: VersionMetrics = Field(
        description="By split (`train`, `check`; none for an import without a dataset) and "
        "`position_error`, the score at the end effector"
    )
    gate: Gate | None = Field(
        description="Worse than straight cables at the effector or not (null: not scored yet)"
    )


class VersionPublic(VersionSummary):
    parameters: dict[str, Any] = Field(
        description="`cdpr.anfis.ANFIS.to_dict()` without "
        "history: `ANFIS.from_dict` rebuilds the model"
    )
    settings: dict[str, Any] = Field(
        description="The training settings (`anfis`) or, for an import, its files"
    )
    history: dict[str, Any] | None = Field(
        description="Per epoch and cable: `train_rmse`, `check_rmse`, `step_size`; `best_epoch`"
    )


class VersionList(BaseModel):
    items: list[VersionSummary] = Field(description=ITEMS_DESCRIPTION)
    total: int = Field(description=TOTAL_DESCRIPTION)
    limit: int = Field(description=LIMIT_DESCRIPTION)
    offset: int = Field(description=OFFSET_DESCRIPTION)


class ModelPublic(BaseModel):
    name: str = Field(description="The model's name (unique in the team)")
    robot_name: str = Field(description="The robot name its versions are for")
    description: str = Field(description="Free text")
    created_at: datetime = Field(description="When its first version was registered (UTC)")
    latest_version: int | None = Field(description="The highest version not archived")
    n_versions: int = Field(description="Versions, archived ones too")
    aliases: dict[str, int] = Field(description="alias -> version")
    forced_aliases: dict[str, dict[str, Any]] = Field(
        description="alias -> the record of its last move past the gate (`force`): `by` (key "
        "id), `at`, `version`, `reasons`, `message`"
    )


class ModelList(BaseModel):
    items: list[ModelPublic] = Field(description=ITEMS_DESCRIPTION)
    total: int = Field(description=TOTAL_DESCRIPTION)
    limit: int = Field(description=LIMIT_DESCRIPTION)
    offset: int = Field(description=OFFSET_DESCRIPTION)


class AliasPublic(BaseModel):
    name: str = Field(description="The model's name")
    alias: str = Field(description="The alias, e.g. `production`")
    version: int = Field(description="The version it points at now")
    previous_version: int | None = Field(
        description="The version it pointed at before (null: the alias is new)"
    )
    gate: Gate | None = Field(description="The version's gate (null: not scored yet)")
    scored: bool = Field(description="Whether the version has been scored at the effector")
    forced: dict[str, Any] | None = Field(
        description="The record of this move when `force` passed the gate (null: not needed)"
    )


class TrainingCurves(BaseModel):
    train_rmse_mean: list[float] = Field(
        description="Per epoch, the training RMSE's mean over cables, m"
    )
    check_rmse_mean: list[float] | None = Field(
        description="The same on the checking data (null without a check split), m"
    )
    best_epoch: list[int] | None = Field(
        description="Per cable, the epoch whose parameters were kept (1-based)"
    )


class Comparison(BaseModel):
    """Columns indexed like `versions`."""

    name: str = Field(description="The model's name")
    versions: list[int] = Field(description="The versions compared, as asked")
    source: list[str] = Field(description="`trained` or `imported`, per version")
    created_at: list[datetime] = Field(description="When each version was stored (UTC)")
    settings: list[dict[str, Any]] = Field(
        description="Each version's training settings (`anfis`) or, for an import, its files"
    )
    dataset_id: list[str | None] = Field(description="The dataset of each version")
    physics: list[VersionPhysics | None] = Field(
        description="The physics of each version's dataset (null: unknown)"
    )
    history: list[TrainingCurves | None] = Field(
        description="Each version's training curves (null for an import)"
    )
    metrics: dict[str, dict[str, list[list[float | None] | None]]] = Field(
        description="split -> measure -> one per-cable list (or null) per version"
    )
    mean: dict[str, dict[str, list[float | None]]] = Field(
        description="split -> measure -> the mean over cables, one per version"
    )
    physics_key: list[str] = Field(
        description="`cable_model/tension_method/statics` of each version (`?`: unknown)"
    )
    position_error: list[PositionError | None] = Field(
        description="Each version's score at the end effector"
    )
    gate: list[Gate | None] = Field(description="Each version's gate")
    rank: list[int | None] = Field(
        description="Rank by positioning error (surrogate p99 on its poses, then max) among "
        "the versions of the same `physics_key` (null: not scored)"
    )
    best: list[bool] = Field(description="Rank 1 of its physics")
