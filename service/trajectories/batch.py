"""Many paths in one job: validated at submission, evaluated by a worker, stored as CSV and
JSON artifacts of the job (``GET /api/v1/jobs/{job_id}/artifacts/{name}``)."""

from __future__ import annotations

import csv
import logging
import tempfile
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path as FilePath
from typing import IO, Any

import numpy as np
from sqlalchemy.orm import Session

from cdpr.costs import estimate_fk_seconds, estimate_ik_seconds
from cdpr.reasons import ik_reasons, unit_hints
from cdpr.robot import Robot
from cdpr.trajectory import Path, TrajectoryEvaluation
from service.db.engine import Database
from service.db.tables import Job
from service.jobs import service as jobs
from service.jobs.queue import Enqueue
from service.kit import storage
from service.kit.errors import PayloadTooLarge, field_name
from service.kit.responses import dumps
from service.kit.security import Principal
from service.kit.settings import Settings
from service.models.surrogates import Surrogates, with_surrogate_physics
from service.robots.defaults import with_default_statics
from service.robots.service import LoadedRobot
from service.trajectories.params import PinnedSurrogate, TrajectoryBatchParams
from service.trajectories.schemas import (
    TrajectoryBatchRequest,
    TrajectoryRequest,
)
from service.trajectories.service import build_path, check_position_error

logger = logging.getLogger("service.trajectories")
# Results are stored as one CSV and one JSON artifact of about 120 bytes each per node and
# cable: 2,000,000 node-cables (500,000 nodes of 4 cables) make about 0.5 GB in all.
MAX_BATCH_NODES = 500_000
MAX_BATCH_NODE_CABLES = 2_000_000
ARTIFACTS = {"results.json": "application/json", "results.csv": "text/csv"}


def single(request: TrajectoryBatchRequest, index: int) -> TrajectoryRequest:
    item = request.paths[index]
    return TrajectoryRequest(
        path=item.path,
        timing=item.timing,
        cable_model=request.cable_model,
        tension_method=request.tension_method,
        statics=request.statics,
        surrogate=request.surrogate,
        jump_threshold=request.jump_threshold,
        allow_physics_mismatch=request.allow_physics_mismatch,
        position_error=request.position_error,
    )


def max_nodes(n_cables: int) -> int:
    return min(MAX_BATCH_NODES, MAX_BATCH_NODE_CABLES // max(n_cables, 1))


def build_paths(
    request: TrajectoryBatchRequest, n_cables: int, robot: Robot | None = None
) -> list[Path]:
    """Every path, built (so bad paths are refused at submission, naming the index); with
    ``robot``, its nodes checked against the poses it takes (``service.build_path``)."""
    paths: list[Path] = []
    total = 0
    limit = max_nodes(n_cables)
    for index in range(len(request.paths)):
        try:
            path = build_path(single(request, index), limit - total, robot)
        except PayloadTooLarge:
            raise PayloadTooLarge(
                f"the batch has more than {limit} nodes in all, the limit "
                f"for a robot of {n_cables} cables (reached at "
                f"`paths[{index}]`)"
            ) from None
        except Exception as error:
            errors = getattr(error, "errors", None)
            if errors is not None:  # an invalid field: say which path it is in
                for entry in errors:
                    loc = list(entry.get("loc", []))
                    if loc[:2] in (["body", "path"], ["body", "timing"]):
                        entry["loc"] = ["body", "paths", index, *loc[1:]]
                        entry["field"] = field_name(entry["loc"])
            raise
        total += path.nodes.shape[0]
        paths.append(path)
    return paths


def pin_surrogate(
    session: Session,
    principal: Principal,
    request: TrajectoryBatchRequest,
    loaded: LoadedRobot,
    surrogates: Surrogates,
) -> tuple[TrajectoryBatchRequest, PinnedSurrogate | None]:
    """``name@alias`` resolved now to a version, so that the batch is reproducible, and the
    request with the surrogate's methods where it leaves them out (422 where it sets one
    differently, unless ``allow_physics_mismatch``), and with the robot revision's default
    statics where neither the request nor the surrogate sets it (stored in the job's params)."""
    if request.surrogate is None:
        return with_default_statics(request, loaded), None
    reference = request.surrogate
    found = surrogates.load(session, principal, reference, loaded.robot)
    request = with_surrogate_physics(request, found, allow_mismatch=request.allow_physics_mismatch)
    request = with_default_statics(request, loaded, surrogate_physics=found.physics)
    return request, PinnedSurrogate(reference=reference, name=found.name, version=found.version)


def submit(
    db: Database,
    settings: Settings,
    enqueue: Enqueue,
    principal: Principal,
    *,
    loaded: LoadedRobot,
    request: TrajectoryBatchRequest,
    surrogates: Surrogates,
) -> Job:
    """Check every path and pin the surrogate (so a bad batch is refused now), then store and
    enqueue the ``trajectory_batch`` job."""
    check_position_error(request.position_error, request.surrogate is not None)
    robot = loaded.robot
    nodes = sum(path.nodes.shape[0] for path in build_paths(request, robot.n_cables, robot))
    with db.read_session() as session:
        request, pinned = pin_surrogate(session, principal, request, loaded, surrogates)
    params = TrajectoryBatchParams.build(robot_id=loaded.id, request=request, surrogate=pinned)
    # What the per-team quota on queued work counts (the IK of every node; positioning
    # error adds forward kinematics of each node per model).
    m = loaded.robot.n_cables
    estimate = estimate_ik_seconds(nodes, m, request.cable_model, request.statics) + len(
        request.position_error
    ) * estimate_fk_seconds(nodes, m)
    return jobs.submit(
        db,
        settings,
        enqueue,
        principal,
        kind="trajectory_batch",
        params=params,
        estimated_seconds=estimate,
    )


def names(request: TrajectoryBatchRequest) -> list[str]:
    return [item.name or f"path-{index}" for index, item in enumerate(request.paths)]


def _cells(values: np.ndarray | None, row: int) -> list[Any]:
    if values is None:
        return []
    return [None if not np.isfinite(v) else float(v) for v in values[row]]


CSV_FIELDS = (
    "chord_length",
    "cable_length",
    "sag_length",
    "tension_anchor",
    "tension_effector",
    "sag_predicted",
    "error",
)


def csv_header(n_cables: int, position_models: Sequence[str] = (), pose_size: int = 3) -> list[str]:
    """Per-cable fields as ``<field>_<cable>`` (1-based); with positioning error, one
    ``position_error_<model>`` column (m) per model. A platform robot's (``pose_size`` 6)
    nodes add ``roll, pitch, yaw`` (rad) after ``z``, and its positioning error one
    ``orientation_error_<model>`` column (rad) per model."""
    pose = ["x", "y", "z"] + (["roll", "pitch", "yaw"] if pose_size == 6 else [])
    turned = [f"orientation_error_{model}" for model in position_models] if pose_size == 6 else []
    return (
        ["path", "name", "node", *pose, "time", "segment", "in_workspace", "status", "reason"]
        + [f"{field}_{c + 1}" for field in CSV_FIELDS for c in range(n_cables)]
        + [f"position_error_{model}" for model in position_models]
        + turned
    )


def with_reasons(
    robot: Robot, result: TrajectoryEvaluation
) -> tuple[TrajectoryEvaluation, np.ndarray, list[str]]:
    """The evaluation with ``cdpr.reasons`` applied (a node below the floor, or whose cable
    dips below it, made ``infeasible``), each node's ``reason`` (None where ``ok``) and the
    path's ``hints``: what a single evaluation answers."""
    ik, reason = ik_reasons(robot, result.ik)
    return replace(result, ik=ik), reason, unit_hints(robot, ik.poses, reason, noun="nodes")


def write_csv_rows(
    writer: Any,
    index: int,
    name: str,
    result: TrajectoryEvaluation,
    n_cables: int,
    reason: np.ndarray,
) -> None:
    """One row per node of one path (the header is :func:`csv_header`); ``reason`` per node
    (:func:`with_reasons`; empty where ``ok``)."""
    ik, path = result.ik, result.path
    status = np.asarray(ik.status)
    columns = [
        ik.chord_length,
        ik.cable_length,
        ik.sag_length,
        ik.tension_anchor,
        ik.tension_effector,
        result.sag_predicted,
        result.error,
    ]
    errors = list(result.position_error.values())
    if result.positioning is not None and path.nodes.shape[1] == 6:
        errors += [result.positioning.orientation_error[m] for m in result.positioning.models]
    blank = [None] * n_cables
    for node in range(path.nodes.shape[0]):
        time = None if path.time is None else float(path.time[node])
        row: list[Any] = [
            index,
            name,
            node,
            *map(float, path.nodes[node]),
            time,
            int(path.segment[node]),
            bool(result.in_workspace[node]),
            str(status[node]),
            reason[node],
        ]
        for values in columns:
            row += _cells(values, node) if values is not None else blank
        for error in errors:
            value = float(error[node])
            row.append(value if np.isfinite(value) else None)
        writer.writerow(["" if cell is None else cell for cell in row])


def json_path(
    robot_id: str,
    request: TrajectoryBatchRequest,
    index: int,
    name: str,
    result: TrajectoryEvaluation,
    reason: np.ndarray,
    hints: list[str],
) -> bytes:
    """One path's entry of ``results.json``: the evaluate answer's columns, with ``reason``
    and ``hints`` (``result`` and both from :func:`with_reasons`)."""
    from service.trajectories.service import columns

    out = columns(result, robot_id, single(request, index))
    return dumps({"name": name, **out, "reason": reason.tolist(), "hints": hints})


class _Utf8Sink:
    """What ``csv.writer`` writes to: each row encoded straight into the binary file (no text
    layer holding bytes of its own, so that a failed write can be undone by :meth:`rewind`)."""

    def __init__(self, file: IO[bytes]) -> None:
        self.file = file

    def write(self, text: str) -> int:
        self.file.write(text.encode("utf-8"))
        return len(text)


def temp_dir(settings: Settings) -> FilePath | None:
    """Where a batch's artifact files are written before they are stored: under the data
    directory (``tmp``, private), so that a full disk there is the storage's fault the jobs
    handle (``waiting_for_storage``), not the system's temporary directory. None (the system's,
    with a warning) only if the data directory cannot be written for another reason than a
    full disk (a read-only working directory of a worker)."""
    directory = settings.data_dir / "tmp"
    try:
        storage.private_dir(directory)
    except OSError as error:
        if storage.storage_fault(error) is not None:
            raise
        logger.warning(
            "batch files go to the system's temporary directory: %s cannot be used (%s)",
            directory,
            error,
        )
        return None
    return directory


class ArtifactWriter:
    """``results.csv`` and ``results.json`` written path by path into temporary files, so that
    a batch's memory holds one path's evaluation at a time, never the whole text.

    The bytes equal those of building both in memory (one ``csv.writer``, one
    ``dumps({"robot_id": …, "paths": [...]})``): the JSON is written as its opening, each
    path's object, commas, and its closing. :meth:`mark` and :meth:`rewind` undo a path whose
    writing failed (a full disk), so it can be written again once there is space.
    """

    def __init__(
        self,
        robot_id: str,
        request: TrajectoryBatchRequest,
        robot: Robot,
        directory: str | None = None,
    ) -> None:
        self.request, self.robot_id, self.robot = request, robot_id, robot
        self.n_cables = n_cables = robot.n_cables
        self.files: dict[str, IO[bytes]] = {}
        try:
            for name in ARTIFACTS:
                self.files[name] = tempfile.TemporaryFile(prefix="cdpr-batch-", dir=directory)
            self._csv = csv.writer(_Utf8Sink(self.files["results.csv"]), lineterminator="\n")
            self._csv.writerow(csv_header(n_cables, request.position_error, robot.pose_size))
            self.files["results.json"].write(b'{"robot_id":' + dumps(robot_id) + b',"paths":[')
        except BaseException:
            self.close()
            raise
        self._paths = 0

    def mark(self) -> tuple[int, dict[str, int]]:
        """Where the files end now (written through to the disk: raises on a full disk)."""
        for file in self.files.values():
            file.flush()
        return self._paths, {name: file.tell() for name, file in self.files.items()}

    def rewind(self, mark: tuple[int, dict[str, int]]) -> None:
        """Cut the files back to ``mark`` (what a failed :meth:`add` left is dropped)."""
        paths, ends = mark
        for name, file in self.files.items():
            file.flush()
            file.seek(ends[name])
            file.truncate()
        self._paths = paths

    def add(self, index: int, name: str, result: TrajectoryEvaluation) -> None:
        result, reason, hints = with_reasons(self.robot, result)
        write_csv_rows(self._csv, index, name, result, self.n_cables, reason)
        out = self.files["results.json"]
        if self._paths:
            out.write(b",")
        out.write(json_path(self.robot_id, self.request, index, name, result, reason, hints))
        self._paths += 1

    def end(self) -> None:
        """Write the JSON's closing and everything through to the disk."""
        self.files["results.json"].write(b"]}")
        for file in self.files.values():
            file.flush()

    def finish(self) -> dict[str, IO[bytes]]:
        """The files, complete (:meth:`end`) and rewound."""
        self.end()
        for file in self.files.values():
            file.seek(0)
        return self.files

    def close(self) -> None:
        for file in self.files.values():
            file.close()
