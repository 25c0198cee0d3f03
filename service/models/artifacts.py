"""Files of a version: export (MATLAB .fis in a zip, or JSON), import of .fis files as a new
version, and PNG plots (training curves, error histogram, response surface)."""

from __future__ import annotations

import io
import json
import re
import zipfile
import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from cdpr.anfis import ANFIS
from cdpr.anfis.fis import from_fis_texts, is_horizontal_force, stated_statics, to_fis_texts
from cdpr.anfis.fis_checks import FisError
from cdpr.robot import Robot
from cdpr.surrogate import horizontal_force_target
from cdpr.workspace import resolve_box
from service.datasets import repository as datasets_repository
from service.datasets import storage
from service.db.engine import Database
from service.db.tables import ModelVersion, RobotRevision
from service.kit.errors import Conflict, InvalidInput, NotFound, ServiceError
from service.kit.security import Principal
from service.models import evaluation, limits, scoring
from service.models.reading import get_model, get_version, version_public
from service.models.registry import (
    Lineage,
    NewVersion,
    canonical_json,
    check_model_robot,
    dataset_physics,
    parameters_of,
    register_version,
)
from service.models.schemas import MAX_MFS_PER_INPUT
from service.models.training import ready_dataset
from service.robots import repository as robots_repository
from service.robots import service as robots

MAX_FIS_FILES = 64
MAX_FIS_BYTES = 4 * 1024 * 1024  # one .fis file (the paper's 27-rule system is about 3 kB)
MAX_UNZIPPED_BYTES = 32 * 1024 * 1024
# The error histogram is drawn from at most this many rows of a split, drawn with this seed.
HISTOGRAM_ROWS = 100_000
HISTOGRAM_SEED = 0
Upload = tuple[str, bytes]  # (file name, content)
FILES = ("body", "files")  # where a bad upload is reported


def rebuild(name: str, row: ModelVersion) -> ANFIS:
    """The version's model, held to the limits (:func:`service.models.limits.rebuild`);
    Conflict (409) saying why a stored version cannot be used."""
    try:
        return limits.rebuild(row.parameters)
    except limits.UnusableModel as error:
        raise Conflict(
            f"version {row.version} of {name!r} cannot be used: {error}; import "
            "its files again or train a new version"
        ) from None


# -- export ----------------------------------------------------------------------------------
def export_fis(name: str, row: ModelVersion) -> bytes:
    """A zip of one MATLAB .fis file per cable: ``<name>_v<version>_out<i>.fis``."""
    system = f"{name}_v{row.version}"
    texts = to_fis_texts(rebuild(name, row), name=system)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for index, text in enumerate(texts):
            filename = f"{system}_out{index + 1}.fis" if len(texts) > 1 else f"{system}.fis"
            archive.writestr(filename, text)
    return buffer.getvalue()


# -- import ----------------------------------------------------------------------------------
def _natural(name: str) -> list[Any]:
    """`a_out2.fis` before `a_out10.fis`."""
    return [int(part) if part.isdigit() else part.lower() for part in re.split(r"(\d+)", name)]


def _is_zip(filename: str, content: bytes) -> bool:
    return filename.lower().endswith(".zip") or content[:4] == b"PK\x03\x04"


# An archive is checked from its directory before any member is expanded: the members of all
# the request's archives count together (MAX_FIS_FILES, MAX_UNZIPPED_BYTES), and a member that
# claims more than MAX_ZIP_RATIO times its compressed size (beyond RATIO_FREE_BYTES) is refused;
# members are then read within what is left of the request's byte budget, since a declared
# size may lie. The request thus never expands more than MAX_UNZIPPED_BYTES in all.
MAX_ZIP_RATIO = 100
RATIO_FREE_BYTES = 64 * 1024
_ZIP_ERRORS = (
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    NotImplementedError,
    EOFError,
    RuntimeError,
    ValueError,
    OSError,
    zlib.error,
)


def _unreadable(filename: str, error: Exception) -> InvalidInput:
    return InvalidInput.at(FILES, f"`files`: {filename!r} is not a readable zip archive ({error})")


def _fis_members(filename: str, archive: zipfile.ZipFile) -> list[zipfile.ZipInfo]:
    members = [
        info
        for info in archive.infolist()
        if not info.is_dir()
        and info.filename.lower().endswith(".fis")
        and not info.filename.startswith("__MACOSX/")
    ]
    for info in members:
        declared = max(info.file_size, 0)
        if declared > MAX_FIS_BYTES:
            raise InvalidInput.at(
                FILES,
                f"`files`: {info.filename!r} in {filename!r} is larger than {MAX_FIS_BYTES} bytes",
            )
        if declared > RATIO_FREE_BYTES and declared > MAX_ZIP_RATIO * max(info.compress_size, 1):
            raise InvalidInput.at(
                FILES,
                f"`files`: {info.filename!r} in {filename!r} expands more than "
                f"{MAX_ZIP_RATIO} times its compressed size",
            )
    return members


def _read_member(archive: zipfile.ZipFile, info: zipfile.ZipInfo, budget: int) -> bytes:
    """The member's bytes, read in pieces and never more than ``min(MAX_FIS_BYTES, budget)``
    + 1 (the caller refuses that one byte too many)."""
    limit = min(MAX_FIS_BYTES, budget) + 1
    pieces, size = [], 0
    with archive.open(info) as member:
        while size < limit and (piece := member.read(min(1 << 16, limit - size))):
            pieces.append(piece)
            size += len(piece)
    return b"".join(pieces)


def _expand(uploads: Sequence[Upload]) -> list[Upload]:
    """Every .fis file of the request, the archives' members checked first (see above)."""
    plain: list[Upload] = []
    archives: list[tuple[str, zipfile.ZipFile, list[zipfile.ZipInfo]]] = []
    count, declared = 0, 0
    for filename, content in uploads:
        if not _is_zip(filename, content):
            plain.append((filename, content))
            count += 1
            declared += len(content)
            continue
        try:
            archive = zipfile.ZipFile(io.BytesIO(content))
            members = _fis_members(filename, archive)
        except _ZIP_ERRORS as error:
            raise _unreadable(filename, error) from None
        archives.append((filename, archive, members))
        count += len(members)
        declared += sum(max(info.file_size, 0) for info in members)
        if count > MAX_FIS_FILES:
            raise InvalidInput.at(
                FILES,
                f"`files`: at most {MAX_FIS_FILES} .fis files in all, got more than "
                f"that by {filename!r}",
            )
        if declared > MAX_UNZIPPED_BYTES:
            raise InvalidInput.at(
                FILES,
                f"`files`: the .fis files would take more than {MAX_UNZIPPED_BYTES} bytes in "
                f"all (at {filename!r})",
            )
    budget = MAX_UNZIPPED_BYTES - sum(len(content) for _, content in plain)
    files = list(plain)
    for filename, archive, members in archives:
        for info in members:
            try:
                data = _read_member(archive, info, budget)
            except _ZIP_ERRORS as error:
                raise _unreadable(filename, error) from None
            if len(data) > MAX_FIS_BYTES:
                raise InvalidInput.at(
                    FILES, f"`files`: {info.filename!r} is larger than {MAX_FIS_BYTES} bytes"
                )
            if len(data) > budget:
                raise InvalidInput.at(
                    FILES,
                    f"`files`: the .fis files take more than {MAX_UNZIPPED_BYTES} bytes in all",
                )
            budget -= len(data)
            files.append((info.filename.rsplit("/", 1)[-1], data))
    return files


def fis_files(uploads: Sequence[Upload]) -> list[tuple[str, str]]:
    """(name, text) of every .fis file uploaded, directly or in zips, in natural name order."""
    files = _expand(uploads)
    if not files:
        raise InvalidInput.at(FILES, "`files` holds no .fis file")
    if len(files) > MAX_FIS_FILES:
        raise InvalidInput.at(
            FILES, f"`files`: at most {MAX_FIS_FILES} .fis files, got {len(files)}"
        )
    texts = []
    for filename, content in sorted(files, key=lambda item: _natural(item[0])):
        if len(content) > MAX_FIS_BYTES:
            raise InvalidInput.at(
                FILES, f"`files`: {filename!r} is larger than {MAX_FIS_BYTES} bytes"
            )
        try:
            text = content.decode("utf-8-sig")
        except UnicodeDecodeError:
            raise InvalidInput.at(FILES, f"`files`: {filename!r} is not UTF-8 text") from None
        if "\x00" in text:
            raise InvalidInput.at(FILES, f"`files`: {filename!r} is not a text file")
        texts.append((filename, text))
    return texts


def _refused(message: str, *, file: str | None = None, line: int | None = None) -> InvalidInput:
    """422 naming `files` (and the file and line, when known)."""
    where = "" if file is None else f"{file!r}" + ("" if line is None else f" line {line}") + ": "
    extra: dict[str, Any] = {
        key: value for key, value in (("file", file), ("line", line)) if value is not None
    }
    return InvalidInput.at(FILES, f"`files`: {where}{message}", **extra)


def read_model(files: Sequence[tuple[str, str]]) -> ANFIS:
    """The model of the .fis files (name, text), held to the training limits while they are
    read (:mod:`service.models.limits`); 422 naming the file and the line otherwise."""
    try:
        return from_fis_texts(
            [text for _, text in files], max_rules=limits.MAX_RULES, max_mfs=MAX_MFS_PER_INPUT
        )
    except FisError as error:
        file = files[error.text][0] if error.text is not None else None
        raise _refused(
            f"not a model this service can read: {error.message}", file=file, line=error.line
        ) from None
    except (ValueError, KeyError, IndexError) as error:
        message = str(error) if isinstance(error, ValueError) else f"missing {error}"
        raise _refused(f"not a model this service can read: {message}") from None


def stored_model(model: ANFIS, robot: RobotRevision) -> tuple[dict[str, Any], ANFIS]:
    """The parameters document as it will be stored and the model read back from it, checked
    as every use checks it (:func:`service.models.limits.rebuild`), predicting finite values
    over the robot's workspace box and exactly what ``model`` predicts."""
    n_cables = len(robot.config["anchors"])
    if model.n_features_in_ != 3 or model.n_outputs_ != n_cables:
        raise _refused(
            f"they describe {model.n_outputs_} output(s) of {model.n_features_in_} "
            f"inputs; robot {robot.name!r} needs one .fis file per cable "
            f"({n_cables}) with the 3 inputs x, y, z"
        )
    try:
        document = json.loads(canonical_json(parameters_of(model)))
        stored = limits.rebuild(document)
    except (limits.UnusableModel, ValueError) as error:
        raise _refused(f"the model cannot be used: {error}") from None
    try:
        low, high = resolve_box(Robot.from_dict(robot.config), None)
    except ValueError:  # a robot without a workspace box: the model's own range was probed
        return document, stored
    problem = limits.prediction_problem(stored, low, high, "the robot's workspace box")
    if problem is not None:
        raise _refused(f"the model cannot be used: {problem}")
    points = limits.probes(low, high)
    if not np.array_equal(limits.predict(stored, points), limits.predict(model, points)):
        raise _refused("the model read back from its stored form predicts differently")
    return document, stored


def import_version(
    db: Database,
    principal: Principal,
    name: str,
    *,
    robot_ref: str,
    uploads: Sequence[Upload],
    dataset_id: str | None = None,
    description: str = "",
    tags: Sequence[str] = (),
) -> dict[str, Any]:
    """Register .fis files (one per cable, in natural order of their names) as the next
    version of ``name``, with ``source`` 'imported'; metrics if a dataset is named.

    Everything is read and checked first (every field of the files, the training limits, the
    stored form read back and predicting); the write transaction only inserts.
    """
    with db.read_session() as session:
        robot = robots.resolve(session, principal, robot_ref)
        check_model_robot(session, principal, name, robot.name)
        files = fis_files(uploads)
        read = read_model(files)
        if is_horizontal_force([text for _, text in files]):
            # ln H outputs (a horizontal-force model's export): the target again, for this
            # robot and the statics of the named dataset, else the one the files state (their
            # export writes it), else coupled (the exact one).
            known: dict[str, Any] = {}
            if dataset_id is not None:
                ready_dataset(session, principal, dataset_id, robot)
                known = dataset_physics(session, dataset_id) or {}
            statics = known.get("statics") or stated_statics([text for _, text in files])
            read.target_ = horizontal_force_target(
                Robot.from_dict(robot.config), str(statics or "coupled")
            )
        document, model = stored_model(read, robot)
        metrics: dict[str, Any] = {}
        physics = None
        if dataset_id is not None:
            dataset = ready_dataset(session, principal, dataset_id, robot)
            try:
                metrics = evaluation.metrics(session, dataset, model)
            except evaluation.NotFinite as error:
                raise _refused(f"the model cannot be used: {error}") from None
            physics = dataset_physics(session, dataset_id)
        # Scored here, against the robot it is imported for: bounded by the poses scored.
        poses, source = scoring.dataset_poses(session, dataset_id)
        try:
            metrics = scoring.with_score(
                metrics,
                scoring.score(
                    Robot.from_dict(robot.config),
                    limits.Blocked(model),
                    physics=physics,
                    default_statics=robot.statics or "decoupled",
                    poses=poses,
                    poses_source=source,
                    budget_seconds=scoring.IMPORT_BUDGET_SECONDS,
                ),
            )
        except ValueError as error:
            raise _refused(f"the model cannot be scored: {error}") from None
    with db.write() as session:
        row = register_version(
            session,
            team_id=principal.team_id,
            version=NewVersion(
                name=name,
                robot_name=robot.name,
                source="imported",
                parameters=document,
                settings={"format": "fis", "files": [filename for filename, _ in files]},
                metrics=metrics,
                lineage=Lineage(robot_id=robot.id, dataset_id=dataset_id),
                description=description,
                tags=tags,
                physics=physics,
            ),
        )
        registered = get_model(session, principal, name)
        return version_public(session, registered, row)


# -- plots -----------------------------------------------------------------------------------
def plot(
    session: Session,
    principal: Principal,
    name: str,
    number: int,
    *,
    kind: str,
    cable: int | None,
    split: str | None,
    z: float | None,
) -> bytes:
    """PNG of one figure of a version; ``cable`` is 1-based (None: every cable, or the first
    for a response surface)."""
    from cdpr import plots  # matplotlib: only for those who ask for a plot

    _, row = get_version(session, principal, name, number)
    model = rebuild(name, row)
    if cable is not None and cable > model.n_outputs_:
        raise InvalidInput.at(
            ("query", "cable"), f"`cable` must be in [1, {model.n_outputs_}], got {cable}"
        )
    columns = slice(None) if cable is None else slice(cable - 1, cable)
    if kind == "training_curves":
        if not row.history:
            raise Conflict(f"version {number} of {name!r} was imported: it has no training history")
        train = np.asarray(row.history["train_rmse"], dtype=np.float64)[:, columns]
        check = row.history.get("check_rmse")
        best = row.history.get("best_epoch")
        figure = plots.training_curves(
            train,
            None if check is None else np.asarray(check, dtype=np.float64)[:, columns],
            best_epoch=None if best is None else np.atleast_1d(best)[columns],
            title=f"{name} version {number}",
            first_cable=cable or 1,
            target=str((row.settings or {}).get("target") or "sag"),
        )
    elif kind == "error_histogram":
        chosen, errors = _errors(session, row, model, name, split)
        figure = plots.error_histogram(
            errors[:, columns],
            first_cable=cable or 1,
            title=f"{name} version {number}, {chosen} split",
        )
    else:
        robot_row = robots_repository.by_id(
            session, team_id=principal.team_id, robot_id=row.robot_id
        )
        if robot_row is None:
            raise NotFound(f"the robot revision of version {number} of {name!r} is gone")
        robot = Robot.from_dict(robot_row.config)
        low, high = resolve_box(robot, None)
        height = float(0.5 * (low[2] + high[2])) if z is None else z
        figure = plots.response_surface(
            limits.Blocked(model),
            robot,
            z=height,
            cable=(cable or 1) - 1,
            data=_training_inputs(session, row),
        )
    return plots.to_png(figure)


def _training_inputs(session: Session, row: ModelVersion) -> np.ndarray | None:
    """The inputs (k, 3) of the version's training split (up to HISTOGRAM_ROWS, fixed seed),
    for masking the response surface outside their hull; None without a readable dataset."""
    if row.dataset_id is None:
        return None
    try:
        inputs, _, _ = storage.sample_split(
            session, row.dataset_id, "train", limit=HISTOGRAM_ROWS, seed=HISTOGRAM_SEED
        )
    except ServiceError:
        return None
    return np.asarray(inputs, dtype=np.float64) if len(inputs) else None


def _errors(
    session: Session, row: ModelVersion, model: ANFIS, name: str, split: str | None
) -> tuple[str, np.ndarray]:
    """Prediction minus target, (n, m) m, on the rows of a split of the version's dataset: all
    of them up to :data:`HISTOGRAM_ROWS`, else that many drawn with a fixed seed (the same
    version and split, the same rows and image), read chunk by chunk."""
    if row.dataset_id is None:
        raise Conflict(f"version {row.version} of {name!r} has no dataset to compute errors on")
    dataset = datasets_repository.by_id(session, row.dataset_id)
    chosen = split or ("check" if dataset is not None and dataset.n_check else "train")
    try:
        inputs, targets, _ = storage.sample_split(
            session, row.dataset_id, chosen, limit=HISTOGRAM_ROWS, seed=HISTOGRAM_SEED
        )
    except ServiceError as error:
        raise Conflict(
            f"the dataset of version {row.version} of {name!r}: {error.detail}"
        ) from None
    if len(inputs) == 0:
        raise Conflict(f"the dataset of version {row.version} of {name!r} has no `{chosen}` rows")
    predicted = limits.predict(model, inputs)
    return chosen, predicted.reshape(targets.shape) - targets


def compared_curves(
    session: Session, principal: Principal, name: str, numbers: Sequence[int]
) -> bytes:
    """PNG of several versions' training curves overlaid (mean over cables); versions without
    a training history (imports) are left out, and 409 if none has one."""
    from cdpr import plots

    curves: dict[str, tuple[Any, Any]] = {}
    targets: dict[str, str] = {}
    for number in dict.fromkeys(numbers):
        _, row = get_version(session, principal, name, number)
        if row.history and row.history.get("train_rmse"):
            train = np.asarray(row.history["train_rmse"], dtype=np.float64)
            check = row.history.get("check_rmse")
            targets[f"version {number}"] = str((row.settings or {}).get("target") or "sag")
            curves[f"version {number}"] = (
                train.reshape(len(train), -1).mean(axis=1),
                None
                if check is None
                else np.asarray(check, dtype=np.float64).reshape(len(train), -1).mean(axis=1),
            )
    if not curves:
        raise Conflict(
            f"none of versions {', '.join(map(str, numbers))} of {name!r} has a "
            "training history (imports have none)"
        )
    return plots.to_png(plots.training_curves_compared(curves, title=name, targets=targets))
