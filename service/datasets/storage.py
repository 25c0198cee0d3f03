"""Storing a dataset's arrays in chunks and reading them back.

Stored layout: each split (``train``, ``check``) is cut into chunks of at most
:data:`CHUNK_ROWS` rows; a chunk holds the inputs (rows x 3 positions, or rows x 6 poses of a
platform robot's dataset: :func:`input_names`) and the targets (rows x cables) as
float64 little-endian C-order bytes. The checksum is the SHA-256 of every chunk's inputs then
targets bytes, train chunks before check chunks, each split in row order.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from cdpr.robot import Robot
from service.datasets import repository
from service.db.tables import Dataset, utc_now
from service.kit.errors import Conflict, NotFound

CHUNK_ROWS = 100_000


FLOAT = np.dtype("<f8")


Box = tuple[np.ndarray, np.ndarray] | None

POSITION_NAMES = ("x", "y", "z")
POSE_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")


def input_names(dataset: Dataset) -> tuple[str, ...]:
    """The stored input columns: x, y, z, and roll, pitch, yaw (rad) for a dataset generated
    for a platform robot (its spec's ``pose_size`` 6)."""
    return POSE_NAMES if (dataset.spec or {}).get("pose_size") == 6 else POSITION_NAMES


@dataclass(frozen=True)
class Arrays:
    """Inputs (n, 3) m, or (n, 6) m and rad, and targets (n, cables) m of both splits."""

    X_train: np.ndarray
    Y_train: np.ndarray
    X_check: np.ndarray
    Y_check: np.ndarray


def _split_summary(inputs: np.ndarray, targets: np.ndarray, box: Box) -> dict[str, Any]:
    outside = None
    positions = inputs[:, :3]
    if box is not None:
        outside = int(np.count_nonzero(np.any((positions < box[0]) | (positions > box[1]), axis=1)))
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
            for i, axis in enumerate(POSE_NAMES[: inputs.shape[1]])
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


def decode_chunk(
    n_rows: int, inputs: bytes, targets: bytes, n_cables: int, n_inputs: int = 3
) -> tuple[np.ndarray, np.ndarray]:
    """A stored chunk's inputs (rows, n_inputs) and targets (rows, cables), read-only views of
    the little-endian float64 bytes."""
    return (
        np.frombuffer(inputs, dtype=FLOAT).reshape(n_rows, n_inputs),
        np.frombuffer(targets, dtype=FLOAT).reshape(n_rows, n_cables),
    )


def split_chunks(
    session: Session, dataset: Dataset, split: str
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """(inputs (rows, 3 or 6), targets (rows, cables)) float64 of each stored chunk of one split, in
    row order, read one at a time (memory: one chunk)."""
    for n_rows, x, y in repository.chunks(session, dataset_id=dataset.id, split=split):
        inputs, targets = decode_chunk(n_rows, x, y, dataset.n_cables, len(input_names(dataset)))
        yield inputs.astype(np.float64), targets.astype(np.float64)


def _split_arrays(session: Session, dataset: Dataset, split: str) -> tuple[np.ndarray, np.ndarray]:
    inputs, targets = [], []
    for n_rows, x, y in repository.chunks(session, dataset_id=dataset.id, split=split):
        block_x, block_y = decode_chunk(n_rows, x, y, dataset.n_cables, len(input_names(dataset)))
        inputs.append(block_x)
        targets.append(block_y)
    if not inputs:
        return np.empty((0, len(input_names(dataset)))), np.empty((0, dataset.n_cables))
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
    """``(X_train, Y_train, X_check, Y_check)`` of a ready dataset, float64: X (n, 3) m (a
    platform's (n, 6), m and rad), Y (n, cables) sag in m; the check arrays may have 0 rows.
    (No team check: call ``service.datasets.reading.get_ready`` first.)"""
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
        block_x, block_y = decode_chunk(count, x, y, dataset.n_cables, len(input_names(dataset)))
        if chosen is not None:
            lo, hi = np.searchsorted(chosen, [offset, offset + count])
            rows = chosen[lo:hi] - offset
            block_x, block_y = block_x[rows], block_y[rows]
        inputs.append(block_x.astype(np.float64))
        targets.append(block_y.astype(np.float64))
        offset += count
    if not inputs:
        return np.empty((0, len(input_names(dataset)))), np.empty((0, dataset.n_cables)), n_rows
    return np.concatenate(inputs), np.concatenate(targets), n_rows
