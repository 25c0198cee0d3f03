"""An uploaded dataset: its CSV parsed and checked row by row, split into train and check
rows, and stored with all its chunks in one transaction.

The header names ``x,y,z`` and one sag column per cable (``sag_1,…``), optionally after a first
column ``split`` (``train`` or ``check``); every value is a finite number within ±1e5 m. Every
bad row is reported (the first :data:`MAX_REPORTED_ROWS` listed) in one 422 whose errors carry
the line numbers (the header is line 1), so nothing is stored until all of it is right.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from typing import Any

import numpy as np
from python_multipart.multipart import parse_options_header

from cdpr.robot import Robot
from service.datasets import repository
from service.datasets.reading import to_public
from service.datasets.schemas import DATASET_NAME_PATTERN
from service.datasets.storage import Arrays, store
from service.db.engine import Database
from service.db.tables import Dataset, new_id, utc_now
from service.kit.errors import InvalidInput, problem_entry
from service.kit.schemas import MAX_COORDINATE, has_control_character
from service.kit.security import Principal

MAX_REPORTED_ROWS = 100
MAX_UPLOAD_ROWS = 5_000_000
MAX_VALUE = MAX_COORDINATE  # m, as every coordinate of the API
SPLITS = {"train": False, "check": True}


@dataclass(frozen=True)
class Table:
    """A parsed CSV: inputs (n, 3), targets (n, cables), which rows are ``check`` (None
    without a ``split`` column), the header as written and the line number of every row."""

    columns: list[str]
    inputs: np.ndarray
    targets: np.ndarray
    is_check: np.ndarray | None
    lines: np.ndarray


def file_name(content_disposition: bytes | None) -> str | None:
    """The file name of a multipart part, from its raw ``Content-Disposition`` header, held to
    the rules of a dataset's ``name`` (valid UTF-8, 1 to 128 characters, no control character);
    None if the part has none (or an empty one). 422 naming ``file`` otherwise.

    Starlette decodes a file name that is not UTF-8 as Latin-1 (mojibake), so the raw bytes
    are decoded here."""
    if not content_disposition:
        return None
    _, options = parse_options_header(content_disposition)
    raw = options.get(b"filename")
    if not raw:
        return None
    try:
        name = raw.decode("utf-8")
    except UnicodeDecodeError as error:
        raise InvalidInput.at(
            ("body", "file"), f"the file name of `file` is not UTF-8 text (byte {error.start})"
        ) from None
    if not re.match(DATASET_NAME_PATTERN, name):
        raise InvalidInput.at(
            ("body", "file"),
            "the file name of `file` must be 1 to 128 "
            "characters, none of them a control character (as `name`)",
        )
    return name


def _cells(line: str) -> list[str]:
    cells = [cell.strip() for cell in line.split(",")]
    return (
        [
            cell[1:-1].strip() if len(cell) >= 2 and cell[0] == cell[-1] == '"' else cell
            for cell in cells
        ]
        if '"' in line
        else cells
    )


def _header(lines: list[str], n_cables: int) -> tuple[int, list[str], bool]:
    """(index of the header line, its cells, whether it starts with a ``split`` column)."""
    index = next((i for i, line in enumerate(lines) if line.strip()), None)
    if index is None:
        raise InvalidInput.at(
            ("body",),
            "the CSV is empty: it needs a header line `x,y,z,sag_1,…` and at least 2 rows",
        )
    columns = _cells(lines[index])
    has_split = bool(columns) and columns[0].lower() == "split"
    names = [name.lower() for name in (columns[1:] if has_split else columns)]
    expected = (
        f"`x,y,z` and then one sag column per cable ({n_cables} cables), optionally "
        f"after a first column `split`"
    )
    problem = None
    if any(has_control_character(cell) for cell in columns):
        # The header is stored in the dataset's spec, and PostgreSQL cannot store a NUL.
        problem = f"line {index + 1}: a header cell holds a control character (such as NUL)"
    elif names[:3] != ["x", "y", "z"]:
        problem = (
            f"line {index + 1}: the header must name the columns: {expected}; got "
            f"{','.join(columns)[:200]!r}"
        )
    elif len(names) - 3 != n_cables:
        problem = (
            f"line {index + 1}: the robot has {n_cables} cables but the header has "
            f"{len(names) - 3} sag columns; expected {expected}"
        )
    elif len(set(names)) != len(names):
        problem = f"line {index + 1}: the header names a column twice"
    if problem is not None:
        raise InvalidInput.at(("body", "header"), problem, error_type="csv_header", line=index + 1)
    return index, columns, has_split


def _bad_cells(names: list[str], cells: list[str]) -> str:
    problems = []
    for name, cell in zip(names, cells, strict=True):
        try:
            if "_" in cell or not cell.isascii():  # float() takes "1_0" and "１" too
                raise ValueError
            value = float(cell)
        except ValueError:
            problems.append(f"`{name}` is not a number: {cell[:40]!r}")
            continue
        if not np.isfinite(value):
            problems.append(f"`{name}` is not finite: {cell[:40]!r}")
        elif abs(value) > MAX_VALUE:
            problems.append(f"`{name}` is beyond ±{MAX_VALUE:g} m: {cell[:40]!r}")
    return "; ".join(problems)


def _floats(cells: list[str], line: str) -> list[float] | None:
    if "_" in line or not line.isascii():  # float() would take "1_0" for 10, "１" for 1
        return None
    try:
        return [float(cell) for cell in cells]
    except ValueError:
        return None


def parse_csv(data: bytes, *, n_cables: int) -> Table:
    """Check every row; all bad rows are reported (the first :data:`MAX_REPORTED_ROWS` listed)
    in one 422 whose errors carry the line numbers (the header is line 1)."""
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise InvalidInput.at(
            ("body",), f"the CSV is not UTF-8 text (byte {error.start})"
        ) from None
    lines = text.split("\n")
    index, columns, has_split = _header(lines, n_cables)
    names = columns[1:] if has_split else columns
    width = len(columns)
    values: list[list[float]] = []
    checks: list[bool] = []
    numbers: list[int] = []
    errors: list[tuple[int, str]] = []
    for number, line in enumerate(lines[index + 1 :], start=index + 2):
        if not line.strip():
            continue
        cells = _cells(line)
        if len(cells) != width:
            errors.append((number, f"expected {width} columns, got {len(cells)}"))
            continue
        problem, split = "", False
        if has_split:
            known = SPLITS.get(cells[0].lower())
            if known is None:
                problem = f"`split` must be `train` or `check`: {cells[0][:40]!r}"
            split, cells = bool(known), cells[1:]
        row = _floats(cells, line)
        if row is None:
            problem = "; ".join(p for p in (problem, _bad_cells(names, cells)) if p)
        if problem or row is None:
            errors.append((number, problem or "not a row of numbers"))
            continue
        values.append(row)
        checks.append(split)
        numbers.append(number)
        if len(values) > MAX_UPLOAD_ROWS:
            raise InvalidInput.at(("body",), f"more than {MAX_UPLOAD_ROWS} rows")
    table = np.asarray(values, dtype=np.float64).reshape(-1, 3 + n_cables)
    lines_of = np.asarray(numbers, dtype=np.int64)
    finite = np.isfinite(table).all(axis=1) & (np.abs(table) <= MAX_VALUE).all(axis=1)
    for row_index in np.flatnonzero(~finite):
        cells = [repr(v) for v in table[row_index].tolist()]
        errors.append((int(lines_of[row_index]), _bad_cells(names, cells)))
    if errors:
        errors.sort()
        listed = [
            problem_entry(
                ("body", "lines", number),
                f"line {number}: {message}",
                error_type="csv_row",
                line=number,
            )
            for number, message in errors[:MAX_REPORTED_ROWS]
        ]
        shown = (
            ""
            if len(errors) <= MAX_REPORTED_ROWS
            else f" (the first {MAX_REPORTED_ROWS} are listed)"
        )
        rows = "1 bad row" if len(errors) == 1 else f"{len(errors)} bad rows"
        raise InvalidInput(f"{rows} in the CSV{shown}; nothing was stored", errors=listed)
    is_check = np.asarray(checks, dtype=bool) if has_split else None
    return Table(
        columns=columns,
        inputs=table[:, :3],
        targets=table[:, 3:],
        is_check=is_check,
        lines=lines_of,
    )


def split_upload(
    table: Table, check_fraction: float, check_fraction_loc: list[str | int]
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
    table = parse_csv(data, n_cables=robot.n_cables)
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
