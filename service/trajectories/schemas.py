"""Request body of trajectory evaluation: a path as data, its timing and the IK methods."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, ConfigDict, Field

from service.kit.schemas import (
    MAX_COORDINATE,
    Coordinate,
    PlainName,
    Point,
    StrictModel,
    WholeNumber,
)
from service.models.schemas import (
    ALLOW_PHYSICS_MISMATCH_DESCRIPTION,
    SURROGATE_DESCRIPTION,
    SurrogateRef,
)
from service.robots.defaults import IKMethods

Length = Annotated[float, Field(allow_inf_nan=False, gt=0, le=MAX_COORDINATE)]


def _three_or_six(values: list[float]) -> list[float]:
    if len(values) not in (3, 6):
        raise ValueError(
            f"must be 3 numbers [x, y, z] or 6 [x, y, z, roll, pitch, yaw], got {len(values)}"
        )
    return values


# A node of a path: a position (any robot; a platform's at zero orientation) or a platform
# robot's pose with its orientation (rad, R = Rz(yaw) Ry(pitch) Rx(roll)); which the robot
# takes is checked against it (service.trajectories.service.check_pose_sizes).
Pose = Annotated[
    list[Coordinate],
    Field(
        min_length=3,
        max_length=6,
        description="[x, y, z], m, or a platform robot's [x, y, z, roll, pitch, yaw], m and rad",
    ),
    AfterValidator(_three_or_six),
]
Rate = Annotated[float, Field(allow_inf_nan=False, gt=0, le=1e6)]
MAX_PATH_NODES = 200_000

# The cable models whose positioning error a path can report (cdpr.positioning.POSITION_MODELS).
PositionModel = Literal["straight", "decoupled", "surrogate", "coupled"]
POSITION_ERROR_DESCRIPTION = (
    "Cable models whose positioning error to compute at every node inside the workspace: where "
    "the end effector settles (forward kinematics with the exact sagging cables) when the "
    "winches pay out that model's lengths (`straight` chords, the `decoupled` statics' L0, the "
    "`surrogate`'s chord plus predicted sag, or `coupled`, exact: zero to rounding), and its "
    "distance to the node, m. `surrogate` needs `surrogate`. Each model costs about one forward "
    "kinematics per node (a few ms per 100 nodes)"
)


class EllipsePath(StrictModel):
    """Seed eq. 7: x = cx + a sin t, y = cy + b cos t, z = cz, ``nodes`` steps of t in [0, 2 pi)."""

    type: Literal["ellipse"] = Field(description="`ellipse`")
    center: Point = Field(
        default_factory=lambda: [0.0, 0.0, 1.0],
        description="[cx, cy, cz], m (default: the seed's, [0, 0, 1])",
    )
    radii: Annotated[list[Length], Field(min_length=2, max_length=2)] = Field(
        default_factory=lambda: [2.8, 1.5],
        description="[a, b] along x and y, m (default: the seed's, [2.8, 1.5])",
    )
    nodes: WholeNumber = Field(
        default=360,
        ge=3,
        le=MAX_PATH_NODES,
        description="Nodes along the curve, evenly spaced in t",
    )


class WaypointsPath(StrictModel):
    """Linear motion through the points; each segment cut every ``step`` m or into
    ``nodes_per_segment`` pieces (give exactly one)."""

    type: Literal["waypoints"] = Field(description="`waypoints`")
    points: list[Pose] = Field(
        min_length=2,
        max_length=10_000,
        description="The waypoints [x, y, z], m, in order; a platform robot's may be "
        "[x, y, z, roll, pitch, yaw] (all alike), the orientation then turned along the "
        "shortest rotation between waypoints",
    )
    step: Length | None = Field(
        default=None, description="Cut each segment every `step` m (or give `nodes_per_segment`)"
    )
    nodes_per_segment: WholeNumber | None = Field(
        default=None,
        ge=1,
        le=MAX_PATH_NODES,
        description="Cut each segment into this many pieces (or give `step`)",
    )


class TableIIPath(StrictModel):
    """The seed's point-to-point path P1 -> ... -> P11 = P1 (Table II), cut every ``step`` m."""

    type: Literal["table_ii"] = Field(description="`table_ii`")
    step: Length = Field(default=0.05, description="Distance between nodes, m")


class NodesPath(StrictModel):
    """Explicit nodes, optionally with their times (s, increasing)."""

    type: Literal["nodes"] = Field(description="`nodes`")
    nodes: list[Pose] = Field(
        min_length=1,
        max_length=MAX_PATH_NODES,
        description="The nodes [x, y, z], m, in order; a platform robot's may be "
        "[x, y, z, roll, pitch, yaw], m and rad (all alike)",
    )
    time: list[Annotated[float, Field(allow_inf_nan=False, ge=0, le=1e9)]] | None = Field(
        default=None,
        description="The time of each node, s, increasing (one per node); "
        "null: untimed (a `timing` replaces these times)",
    )


PathSpec = Annotated[
    EllipsePath | WaypointsPath | TableIIPath | NodesPath, Field(discriminator="type")
]


class Timing(StrictModel):
    """Constant speed along the arc length or, with ``acceleration``, a trapezoidal profile."""

    speed: Rate = Field(description="Cruise speed along the path, m/s")
    acceleration: Rate | None = Field(
        default=None,
        description="Acceleration and deceleration "
        "of a trapezoidal profile from rest to rest (triangular "
        "if the path is too short to reach `speed`), m/s^2; "
        "null: constant speed",
    )


class TrajectoryRequest(IKMethods, StrictModel):
    """A path to evaluate exactly and, with ``surrogate``, by a registered model."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "path": {
                        "type": "ellipse",
                        "center": [0, 0, 1],
                        "radii": [2.8, 1.5],
                        "nodes": 360,
                    }
                },
                {
                    "path": {"type": "table_ii", "step": 0.05},
                    "timing": {"speed": 0.5, "acceleration": 1.0},
                    "position_error": ["straight", "decoupled"],
                },
                {
                    "path": {
                        "type": "waypoints",
                        "points": [[0, 0, 1], [2, 1, 1.5], [2, -1, 2]],
                        "step": 0.1,
                    },
                    "surrogate": "paper-sag@production",
                },
                {
                    "path": {
                        "type": "nodes",
                        "nodes": [[0, 0, 1], [0.5, 0, 1], [1, 0, 1]],
                        "time": [0, 1, 2],
                    },
                    "tension_method": "min_norm",
                    "statics": "coupled",
                },
            ]
        }
    )

    path: PathSpec = Field(description="`ellipse`, `waypoints`, `table_ii` or `nodes` (by `type`)")
    timing: Timing | None = Field(
        default=None,
        description="Times the path along its arc "
        "length (replacing any `time` of `nodes`); the answer then "
        "has `time` and `cable_speed`. Null: untimed unless `nodes` "
        "carry `time`",
    )
    surrogate: SurrogateRef | None = Field(default=None, description=SURROGATE_DESCRIPTION)
    allow_physics_mismatch: bool = Field(
        default=False, description=ALLOW_PHYSICS_MISMATCH_DESCRIPTION
    )
    jump_threshold: Annotated[float, Field(allow_inf_nan=False, gt=0, le=1e9)] | None = Field(
        default=None,
        description="N; default: ten times each cable's median change along "
        "the path, and at least 1 % of the tension range",
    )
    position_error: list[PositionModel] = Field(
        default_factory=list, max_length=4, description=POSITION_ERROR_DESCRIPTION
    )


__all__ = ["Coordinate", "TrajectoryRequest"]


MAX_BATCH_PATHS = 1000


class BatchPath(StrictModel):
    name: PlainName | None = Field(
        default=None,
        max_length=128,
        description="Shown in the results (default: `path-<index>`); no control characters",
    )
    path: PathSpec = Field(
        description="`ellipse`, `waypoints`, `table_ii` or `nodes` (by "
        "`type`), as for `trajectories/evaluate`"
    )
    timing: Timing | None = Field(
        default=None,
        description="Times the path along its arc "
        "length (replacing any `time` of `nodes`); null: untimed "
        "unless `nodes` carry `time`",
    )


class TrajectoryBatchRequest(IKMethods, StrictModel):
    """Paths evaluated with the same methods (and surrogate) in one background job."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "paths": [
                        {"name": "seed ellipse", "path": {"type": "ellipse"}},
                        {
                            "name": "table II",
                            "path": {"type": "table_ii", "step": 0.05},
                            "timing": {"speed": 0.5},
                        },
                        {
                            "path": {
                                "type": "waypoints",
                                "points": [[0, 0, 1], [2, 1, 1.5]],
                                "nodes_per_segment": 50,
                            }
                        },
                    ],
                    "tension_method": "lp",
                    "surrogate": "paper-sag@production",
                    "position_error": ["straight", "surrogate"],
                },
            ]
        }
    )

    paths: list[BatchPath] = Field(
        min_length=1,
        max_length=MAX_BATCH_PATHS,
        description="1 to 1,000 paths (at most 500,000 nodes in all, and 2,000,000 nodes x cables)",
    )
    surrogate: SurrogateRef | None = Field(default=None, description=SURROGATE_DESCRIPTION)
    allow_physics_mismatch: bool = Field(
        default=False, description=ALLOW_PHYSICS_MISMATCH_DESCRIPTION
    )
    jump_threshold: Annotated[float, Field(allow_inf_nan=False, gt=0, le=1e9)] | None = Field(
        default=None,
        description="N; default: per path and cable, ten times the median change "
        "along the path, and at least 1 % of the tension range",
    )
    position_error: list[PositionModel] = Field(
        default_factory=list,
        max_length=4,
        description=POSITION_ERROR_DESCRIPTION + ". In "
        "`results.csv`: a `position_error_<model>` column per model; in `results.json` and "
        "each summary: as in trajectory evaluation",
    )
