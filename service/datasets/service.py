"""Datasets: submit a generation job, store arrays in chunks, read them back (arrays or CSV),
and take uploaded measurements (the CSV checked row by row by :mod:`service.datasets.upload`,
stored in one transaction).

Stored layout: each split (``train``, ``check``) is cut into chunks of at most
:data:`CHUNK_ROWS` rows; a chunk holds the inputs (rows x 3) and the targets (rows x cables) as
float64 little-endian C-order bytes. The checksum is the SHA-256 of every chunk's inputs then
targets bytes, train chunks before check chunks, each split in row order.
"""

from __future__ import annotations

import hashlib
import secrets
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import orjson
from sqlalchemy.orm import Session

from cdpr import grid
from cdpr.costs import estimate_ik_seconds
from cdpr.robot import Robot
from cdpr.workspace import probe_grid, resolve_box
from service.datasets import repository, upload
from service.datasets.schemas import MAX_VALUES, DatasetCreate
from service.db.engine import Database
from service.db.tables import Dataset, Job, aware, new_id, utc_now
from service.jobs import service as jobs
from service.jobs.queue import Enqueue
from service.kit.errors import Conflict, InvalidInput, NotFound
from service.kit.pagination import PageParams
from service.kit.security import Principal
from service.kit.settings import Settings
from service.robots.defaults import with_default_statics
from service.robots.service import LoadedRobot

CHUNK_ROWS = 100_000
FLOAT = np.dtype("<f8")
Box = tuple[np.ndarray, np.ndarray] | None


@dataclass(frozen=True)
class Arrays:
    """Inputs (n, 3) m and targets (n, cables) m of both splits."""

    X_train: np.ndarray
    Y_train: np.ndarray
    X_check: np.ndarray
    Y_check: np.ndarray


# -- generation -------------------------------------------------------------------------------
def sampling_box(robot: Robot, body: DatasetCreate) -> tuple[list[float], list[float]]:
    """The box to sample: the request's override or the robot's, checked min < max (by the
    core's ``resolve_box``)."""
    override = body.workspace_box
    try:
        low, high = resolve_box(robot, None if override is None else (override.min, override.max))
    except ValueError:
        if override is not None:
            raise InvalidInput.at(
                ("body", "workspace_box", "min"),
                "`workspace_box.min` must be < `workspace_box.max` on every axis",
            ) from None
        raise InvalidInput.at(
            ("body", "workspace_box"),
            "`workspace_box` is required: the robot has none to sample from",
        ) from None
    return low.tolist(), high.tolist()


def check_grid(
    robot: Robot, body: DatasetCreate, low: np.ndarray, high: np.ndarray, total: int
) -> None:
    """422 naming `sampling` if even the largest grid allowed (``grid.cap(total)`` nodes) would
    hold fewer than ``total`` feasible nodes, judged on the core's probe grid
    (``cdpr.workspace.probe_grid``)."""
    probe = probe_grid(
        robot,
        total,
        box=(low, high),
        cable_model=body.cable_model,
        tension_method=body.tension_method,
        statics=body.statics,
    )
    if not probe.may_suffice:
        raise InvalidInput.at(
            ("body", "sampling"),
            f'`sampling` "grid": only {probe.feasible} of {probe.nodes} nodes of a probe grid '
            f"of the box are feasible for this robot and method, so a grid with {total} "
            f"feasible nodes would need more than its cap of {probe.cap} nodes "
            f"({grid.MAX_NODES_PER_POINT} per point asked for); use `uniform` or `sobol` "
            f"sampling, or a `workspace_box` where more poses are feasible",
        )


def default_name(body: DatasetCreate, seed: int) -> str:
    """``sobol-min_norm-3998+1001-seed1``: the sampling, the tension method (and a cable model
    or statics other than the defaults), the counts and the seed, so that a list of datasets
    says which physics each holds."""
    methods: list[str] = [body.tension_method]
    if body.cable_model != "catenary":
        methods.append(body.cable_model)
    if body.statics != "decoupled":
        methods.append(body.statics)
    return f"{body.sampling}-{'-'.join(methods)}-{body.n_train}+{body.n_check}-seed{seed}"


PHYSICS_METHODS = ("cable_model", "tension_method", "statics", "sampling")


def physics_of(dataset: Dataset, robot_revision: int | None) -> dict[str, Any]:
    """What is known of the physics that made a dataset's targets: for a generated dataset its
    spec's ``cable_model``, ``tension_method``, ``statics`` and ``sampling``; for uploaded
    measurements these are null (unknown). Both name the robot revision (``robot_id``,
    ``robot_revision``)."""
    spec = dataset.spec or {}
    generated = dataset.source == "generated"
    return {
        **{key: (spec.get(key) if generated else None) for key in PHYSICS_METHODS},
        "robot_id": dataset.robot_id,
        "robot_revision": robot_revision,
    }


def submit_generation(
    db: Database,
    settings: Settings,
    enqueue: Enqueue,
    principal: Principal,
    *,
    loaded: LoadedRobot,
    body: DatasetCreate,
) -> tuple[str, str]:
    """Check the request, then store the pending dataset and its queued job in one
    transaction and enqueue the job: (job_id, dataset_id)."""
    robot = loaded.robot
    # `statics` left out: the robot revision's default (its physics report's); the spec, the
    # job's params and the dataset's `physics` say which.
    body = with_default_statics(body, loaded)
    total = body.n_train + body.n_check
    if total * (3 + robot.n_cables) > MAX_VALUES:
        raise InvalidInput.at(
            ("body", "n_train"),
            f"`n_train` + `n_check` = {total} points of "
            f"{robot.n_cables} cables is {total * (3 + robot.n_cables)} "
            f"values; the limit is {MAX_VALUES}",
        )
    low, high = sampling_box(robot, body)
    if body.sampling == "grid":
        check_grid(robot, body, np.asarray(low), np.asarray(high), total)
    seed = body.seed if body.seed is not None else secrets.randbits(63)
    spec = {
        "n_train": body.n_train,
        "n_check": body.n_check,
        "sampling": body.sampling,
        "seed": seed,
        "workspace_box": {"min": low, "max": high},
        "cable_model": body.cable_model,
        "tension_method": body.tension_method,
        "statics": body.statics,
        "target": "sag_length",
    }
    dataset_id = new_id()
    name = body.name or default_name(body, seed)

    def prepare(session: Session, job: Job) -> None:
        repository.add(
            session,
            Dataset(
                id=dataset_id,
                team_id=principal.team_id,
                robot_id=loaded.id,
                name=name,
                source="generated",
                spec=spec,
                n_cables=robot.n_cables,
                n_train=body.n_train,
                n_check=body.n_check,
                job_id=job.id,
                created_at=utc_now(),
            ),
        )

    job = jobs.submit(
        db,
        settings,
        enqueue,
        principal,
        kind="dataset",
        params={"dataset_id": dataset_id, **spec},
        prepare=prepare,
        # The IK of the points kept (the candidates drawn are more): for the team's quota.
        estimated_seconds=estimate_ik_seconds(
            body.n_train + body.n_check, robot.n_cables, body.cable_model, body.statics
        ),
    )
    return job.id, dataset_id


# -- storing ----------------------------------------------------------------------------------
def _split_summary(inputs: np.ndarray, targets: np.ndarray, box: Box) -> dict[str, Any]:
    outside = None
    if box is not None:
        outside = int(np.count_nonzero(np.any((inputs < box[0]) | (inputs > box[1]), axis=1)))
    if inputs.shape[0] == 0:
        return {"n": 0, "inputs": None, "sag": None, "outside_workspace_box": outside}
    low, high, mean = inputs.min(axis=0), inputs.max(axis=0), inputs.mean(axis=0)
    sag = [
        {
            "cable": j + 1,
            "min": float(column.min()),
            "max": float(column.max()),
            "mean": float(column.mean()),
            "std": float(column.std()),
        }
        for j, column in enumerate(targets.T)
    ]
    return {
        "n": int(inputs.shape[0]),
        "inputs": {
            axis: {"min": float(low[i]), "max": float(high[i]), "mean": float(mean[i])}
            for i, axis in enumerate("xyz")
        },
        "sag": sag,
        "outside_workspace_box": outside,
    }


def store(
    session: Session,
    dataset: Dataset,
    arrays: Arrays,
    *,
    robot: Robot,
    sampling: dict[str, Any] | None = None,
) -> None:
    """Write the chunks, summary and checksum and mark the dataset ready (the caller's
    transaction: all of it or nothing)."""
    digest = hashlib.sha256()
    splits = (("train", arrays.X_train, arrays.Y_train), ("check", arrays.X_check, arrays.Y_check))
    for split, inputs, targets in splits:
        for start in range(0, inputs.shape[0], CHUNK_ROWS):
            stop = min(start + CHUNK_ROWS, inputs.shape[0])
            x = np.ascontiguousarray(inputs[start:stop], dtype=FLOAT).tobytes()
            y = np.ascontiguousarray(targets[start:stop], dtype=FLOAT).tobytes()
            digest.update(x)
            digest.update(y)
            repository.add_chunk(
                session,
                dataset_id=dataset.id,
                split=split,
                start=start,
                n_rows=stop - start,
                inputs=x,
                targets=y,
            )
    summary: dict[str, Any] = {
        split: _split_summary(inputs, targets, robot.workspace_box)
        for split, inputs, targets in splits
    }
    if sampling is not None:
        summary["sampling"] = sampling
    dataset.n_train, dataset.n_check = int(arrays.X_train.shape[0]), int(arrays.X_check.shape[0])
    dataset.summary = summary
    dataset.checksum = digest.hexdigest()
    dataset.ready_at = utc_now()
    session.flush()


# -- reading ----------------------------------------------------------------------------------
def status(view: repository.DatasetView) -> str:
    if view.dataset.ready_at is not None:
        return "ready"
    if view.job_status in ("queued", "running", "failed", "cancelled"):
        return view.job_status
    return "failed"  # its job is gone, or succeeded without data (neither should happen)


def to_public(view: repository.DatasetView) -> dict[str, Any]:
    row = view.dataset
    created, ready = aware(row.created_at), aware(row.ready_at)
    state = status(view)
    return {
        "id": row.id,
        "name": row.name,
        "robot_id": row.robot_id,
        "robot_name": view.robot_name,
        "robot_revision": view.robot_revision,
        "source": row.source,
        "spec": row.spec,
        "physics": physics_of(row, view.robot_revision),
        "n_cables": row.n_cables,
        "n_train": row.n_train,
        "n_check": row.n_check,
        "status": state,
        "error": view.job_error if state == "failed" else None,
        "job_id": row.job_id,
        "summary": row.summary,
        "checksum": row.checksum,
        "created_at": created.isoformat() if created else None,
        "ready_at": ready.isoformat() if ready else None,
    }


def get(session: Session, principal: Principal, dataset_id: str) -> repository.DatasetView:
    view = repository.view(session, team_id=principal.team_id, dataset_id=dataset_id.lower())
    if view is None:
        raise NotFound(f"no dataset {dataset_id!r} in team {principal.team_name!r}")
    return view


def get_ready(session: Session, team_id: str, dataset_id: str) -> Dataset:
    """The team's dataset if its data are complete; NotFound (also another team's), Conflict."""
    view = repository.view(session, team_id=team_id, dataset_id=dataset_id.lower())
    if view is None:
        raise NotFound(f"no dataset {dataset_id!r}")
    if view.dataset.ready_at is None:
        raise Conflict(f"dataset {dataset_id!r} is not ready: it is {status(view)}")
    return view.dataset


def get_for_training(session: Session, team_id: str, dataset_id: str) -> tuple[Dataset, str | None]:
    """The team's dataset and, while its data are still being made, the id of the job making
    them (a training waits for it); Conflict if that job failed or was cancelled."""
    view = repository.view(session, team_id=team_id, dataset_id=dataset_id.lower())
    if view is None:
        raise NotFound(f"no dataset {dataset_id!r}")
    if view.dataset.ready_at is not None:
        return view.dataset, None
    state = status(view)
    if state in ("queued", "running") and view.dataset.job_id is not None:
        return view.dataset, view.dataset.job_id
    reason = f": {view.job_error}" if view.job_error else ""
    raise Conflict(
        f"dataset {dataset_id!r} will never be ready: its job {view.dataset.job_id} {state}{reason}"
    )


def split_chunks(
    session: Session, dataset: Dataset, split: str
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(inputs (rows, 3), targets (rows, cables)) float64 of each stored chunk of one split, in
    row order, read one at a time (memory: one chunk)."""
    for n_rows, x, y in repository.chunks(session, dataset_id=dataset.id, split=split):
        yield (
            np.frombuffer(x, dtype=FLOAT).reshape(n_rows, 3).astype(np.float64),
            np.frombuffer(y, dtype=FLOAT).reshape(n_rows, dataset.n_cables).astype(np.float64),
        )


def _split_arrays(session: Session, dataset: Dataset, split: str) -> tuple[np.ndarray, np.ndarray]:
    inputs, targets = [], []
    for n_rows, x, y in repository.chunks(session, dataset_id=dataset.id, split=split):
        inputs.append(np.frombuffer(x, dtype=FLOAT).reshape(n_rows, 3))
        targets.append(np.frombuffer(y, dtype=FLOAT).reshape(n_rows, dataset.n_cables))
    if not inputs:
        return np.empty((0, 3)), np.empty((0, dataset.n_cables))
    return (
        np.concatenate(inputs).astype(np.float64, copy=False),
        np.concatenate(targets).astype(np.float64, copy=False),
    )


def _ready_row(session: Session, dataset_id: str) -> Dataset:
    dataset = repository.by_id(session, dataset_id)
    if dataset is None:
        raise NotFound(f"no dataset {dataset_id!r}")
    if dataset.ready_at is None:
        raise Conflict(f"dataset {dataset_id!r} is not ready")
    return dataset


def load_arrays(
    session: Session, dataset_id: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(X_train, Y_train, X_check, Y_check)`` of a ready dataset, float64: X (n, 3) m,
    Y (n, cables) sag in m; the check arrays may have 0 rows. (No team check: call
    :func:`get_ready` first.)"""
    dataset = _ready_row(session, dataset_id)
    X_train, Y_train = _split_arrays(session, dataset, "train")
    X_check, Y_check = _split_arrays(session, dataset, "check")
    return X_train, Y_train, X_check, Y_check


def sample_split(
    session: Session, dataset_id: str, split: str, *, limit: int, seed: int
) -> tuple[np.ndarray, np.ndarray, int]:
    """At most ``limit`` rows of one split of a ready dataset, (inputs, targets, rows of the
    split): every row if it has no more, else a uniform sample without replacement drawn with
    ``seed`` (the same dataset, limit and seed, the same rows), in row order. Chunks are read
    one at a time: memory is one chunk and the sample, whatever the dataset's size. (No team
    check, as :func:`load_arrays`.)"""
    dataset = _ready_row(session, dataset_id)
    n_rows = int(dataset.n_train if split == "train" else dataset.n_check)
    chosen = None
    if n_rows > limit:
        chosen = np.sort(np.random.default_rng(seed).choice(n_rows, size=limit, replace=False))
    inputs, targets = [], []
    offset = 0
    for count, x, y in repository.chunks(session, dataset_id=dataset.id, split=split):
        block_x = np.frombuffer(x, dtype=FLOAT).reshape(count, 3)
        block_y = np.frombuffer(y, dtype=FLOAT).reshape(count, dataset.n_cables)
        if chosen is not None:
            lo, hi = np.searchsorted(chosen, [offset, offset + count])
            rows = chosen[lo:hi] - offset
            block_x, block_y = block_x[rows], block_y[rows]
        inputs.append(block_x.astype(np.float64))
        targets.append(block_y.astype(np.float64))
        offset += count
    if not inputs:
        return np.empty((0, 3)), np.empty((0, dataset.n_cables)), n_rows
    return np.concatenate(inputs), np.concatenate(targets), n_rows


def csv_header(n_cables: int) -> bytes:
    return (
        ",".join(["split", "x", "y", "z"] + [f"sag_{j + 1}" for j in range(n_cables)]) + "\n"
    ).encode()


def csv_rows(split: str, inputs: np.ndarray, targets: np.ndarray) -> bytes:
    """CSV lines ``split,x,y,z,sag_1..`` with the shortest text that reads back to the same
    float64 (orjson's float formatting, about 5x faster than a Python loop)."""
    if inputs.shape[0] == 0:
        return b""
    matrix = orjson.dumps(np.hstack([inputs, targets]), option=orjson.OPT_SERIALIZE_NUMPY)
    prefix = split.encode() + b","
    return prefix + matrix[2:-2].replace(b"],[", b"\n" + prefix) + b"\n"


def csv_stream(db: Database, dataset: Dataset, splits: tuple[str, ...]) -> Iterator[bytes]:
    """The CSV, one chunk at a time, from a session of its own (the response outlives the
    request's)."""
    yield csv_header(dataset.n_cables)
    with db.read_session() as session:
        for split in splits:
            for n_rows, x, y in repository.chunks(session, dataset_id=dataset.id, split=split):
                yield csv_rows(
                    split,
                    np.frombuffer(x, dtype=FLOAT).reshape(n_rows, 3),
                    np.frombuffer(y, dtype=FLOAT).reshape(n_rows, dataset.n_cables),
                )


def list_page(
    session: Session,
    principal: Principal,
    *,
    robot_id: str | None,
    source: str | None,
    page: PageParams,
) -> dict[str, Any]:
    views, total = repository.page(
        session, team_id=principal.team_id, robot_id=robot_id, source=source, page=page
    )
    return page.answer([to_public(view) for view in views], total)


# -- upload -----------------------------------------------------------------------------------
def split_upload(
    table: upload.Table, check_fraction: float, check_fraction_loc: list[str | int]
) -> Arrays:
    """Train and check rows: by the ``split`` column, else every k-th row goes to check so that
    ``round(check_fraction * n)`` check rows are spread evenly over the file."""
    n = table.inputs.shape[0]
    if table.is_check is not None:
        if check_fraction > 0:
            raise InvalidInput.at(
                check_fraction_loc, "`check_fraction` must be 0 when the CSV has a `split` column"
            )
        is_check = table.is_check
    else:
        n_check = round(check_fraction * n)
        is_check = np.zeros(n, dtype=bool)
        if n_check:
            is_check[((np.arange(n_check) + 0.5) * n / n_check).astype(np.int64)] = True
    if n - int(is_check.sum()) < 2:
        raise InvalidInput.at(
            ("body",),
            f"the CSV needs at least 2 training rows; it has "
            f"{n - int(is_check.sum())} (of {n} rows)",
        )
    return Arrays(
        X_train=table.inputs[~is_check],
        Y_train=table.targets[~is_check],
        X_check=table.inputs[is_check],
        Y_check=table.targets[is_check],
    )


def create_upload(
    db: Database,
    principal: Principal,
    *,
    robot_id: str,
    robot: Robot,
    data: bytes,
    name: str | None,
    check_fraction: float,
    check_fraction_loc: list[str | int],
    filename: str | None,
    media_type: str,
) -> dict[str, Any]:
    """Validate the CSV, then store the dataset and all its chunks in one transaction."""
    table = upload.parse_csv(data, n_cables=robot.n_cables)
    arrays = split_upload(table, check_fraction, check_fraction_loc)
    spec = {
        "format": "csv",
        "filename": filename,
        "media_type": media_type,
        "bytes": len(data),
        "sha256": hashlib.sha256(data).hexdigest(),
        "columns": table.columns,
        "split_column": table.is_check is not None,
        "check_fraction": check_fraction,
        "rows": int(table.inputs.shape[0]),
        "target": "sag_length",
    }
    with db.write() as session:
        dataset = repository.add(
            session,
            Dataset(
                id=new_id(),
                team_id=principal.team_id,
                robot_id=robot_id,
                name=name or filename or "upload",
                source="uploaded",
                spec=spec,
                n_cables=robot.n_cables,
                created_at=utc_now(),
            ),
        )
        store(session, dataset, arrays, robot=robot)
        view = repository.view(session, team_id=principal.team_id, dataset_id=dataset.id)
        assert view is not None
        return to_public(view)
