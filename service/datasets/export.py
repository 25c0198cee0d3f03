"""A dataset as CSV: ``split,x,y,z,sag_1..`` (a platform robot's dataset adds ``roll,pitch,yaw``
after ``z``), streamed one stored chunk at a time."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import orjson

from service.datasets import repository
from service.datasets.storage import POSITION_NAMES, decode_chunk, input_names
from service.db.engine import Database
from service.db.tables import Dataset


def csv_header(n_cables: int, inputs: tuple[str, ...] = POSITION_NAMES) -> bytes:
    return (
        ",".join(["split", *inputs] + [f"sag_{j + 1}" for j in range(n_cables)]) + "\n"
    ).encode()


def csv_rows(split: str, inputs: np.ndarray, targets: np.ndarray) -> bytes:
    """CSV lines ``split,x,y,z,sag_1..`` with the shortest text that reads back to the same
    float64: orjson formats the whole block of numbers at once, and its rows become lines."""
    if inputs.shape[0] == 0:
        return b""
    matrix = orjson.dumps(np.hstack([inputs, targets]), option=orjson.OPT_SERIALIZE_NUMPY)
    prefix = split.encode() + b","
    return prefix + matrix[2:-2].replace(b"],[", b"\n" + prefix) + b"\n"


def csv_stream(db: Database, dataset: Dataset, splits: tuple[str, ...]) -> Iterator[bytes]:
    """The CSV, one chunk at a time, from a session of its own (the response outlives the
    request's)."""
    names = input_names(dataset)
    yield csv_header(dataset.n_cables, names)
    with db.read_session() as session:
        for split in splits:
            for n_rows, x, y in repository.chunks(session, dataset_id=dataset.id, split=split):
                yield csv_rows(split, *decode_chunk(n_rows, x, y, dataset.n_cables, len(names)))
