"""HTTP routes of datasets."""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Path, Query, Request
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile
from starlette.responses import StreamingResponse

from service.datasets import export, generation, reading
from service.datasets import upload as uploads
from service.datasets.schemas import (
    DATASET_ID_PATTERN,
    DATASET_NAME_PATTERN,
    DatasetCreate,
    DatasetList,
    DatasetPublic,
    DatasetSubmitted,
    Source,
)
from service.db.deps import DatabaseDep, SessionDep
from service.jobs.deps import EnqueueDep
from service.jobs.schemas import QUOTA_RESPONSES
from service.keys.deps import AuthenticatedRoute, ReadPrincipal, WritePrincipal
from service.kit.deps import SettingsDep
from service.kit.errors import InvalidInput, UnsupportedMediaType
from service.kit.pagination import Page
from service.kit.responses import FastJSONResponse, problem_responses
from service.robots import service as robots
from service.robots.deps import RobotDep
from service.robots.schemas import REFERENCE_PATTERN

router = APIRouter(prefix="/api/v1", tags=["datasets"], route_class=AuthenticatedRoute)
DatasetId = Annotated[str, Path(pattern=DATASET_ID_PATTERN, description="The dataset's id")]


def _problem(status: int, description: str) -> dict[int | str, dict[str, Any]]:
    schema = {"$ref": "#/components/schemas/Problem"}
    return {
        status: {
            "description": f"{description} (problem+json)",
            "content": {"application/problem+json": {"schema": schema}},
        }
    }


_CONFLICT = _problem(409, "The dataset is not ready")
# A CSV of the `paper` robot (4 cables): the header `x,y,z` then one sag column per cable, m.
_UPLOAD_EXAMPLE = (
    "x,y,z,sag_1,sag_2,sag_3,sag_4\n"
    "0.5,-1.2,1.0,0.0131,0.0094,0.0087,0.0122\n"
    "0.0,0.0,1.0,0.0102,0.0102,0.0102,0.0102\n"
    "-1.0,0.5,1.5,0.0089,0.0121,0.0133,0.0095\n"
)
_UPLOAD_BODY = {
    "required": True,
    "description": "The CSV (docs/api.md, Datasets): a header `x,y,z` (optionally after a "
    "`split` column) and one sag column per cable, m, then one point per line",
    "content": {
        "text/csv": {"schema": {"type": "string"}, "example": _UPLOAD_EXAMPLE},
        "multipart/form-data": {
            "schema": {
                "type": "object",
                "required": ["file"],
                "properties": {
                    "file": {
                        "type": "string",
                        "format": "binary",
                        "description": "The CSV, as a file (its name is the default `name`)",
                    },
                    "name": {
                        "type": "string",
                        "pattern": DATASET_NAME_PATTERN,
                        "description": "The dataset's name (default: the file name); or give "
                        "it in the query, not both",
                    },
                    "check_fraction": {
                        "type": "number",
                        "minimum": 0,
                        "exclusiveMaximum": 1,
                        "description": "Share of rows (spread evenly over the file) "
                        "for checking, in [0, 1), default 0; must "
                        "be 0 with a `split` column; or give it in "
                        "the query, not both",
                    },
                },
            }
        },
    },
}


@router.post(
    "/robots/{robot_id}/datasets",
    status_code=202,
    response_model=DatasetSubmitted,
    responses={**problem_responses(400, 401, 403, 404, 409, 422), **QUOTA_RESPONSES},
)
def generate_dataset(
    body: DatasetCreate,
    principal: WritePrincipal,
    loaded: RobotDep,
    db: DatabaseDep,
    settings: SettingsDep,
    enqueue: EnqueueDep,
) -> FastJSONResponse:
    """Generate feasible points and their sag as a job; poll `GET /jobs/{job_id}` or
    `GET /datasets/{dataset_id}`."""
    job_id, dataset_id = generation.submit_generation(
        db, settings, enqueue, principal, loaded=loaded, body=body
    )
    return FastJSONResponse({"job_id": job_id, "dataset_id": dataset_id}, status_code=202)


def _form_value(form: Any, key: str, query_value: Any) -> tuple[Any, list[str | int]]:
    value = form.get(key) if form is not None else None
    if value is None:
        return query_value, ["query", key]
    if query_value is not None:
        raise InvalidInput.at(("body", key), f"give `{key}` once: in the query or the form")
    return value, ["body", key]


def _check_fraction(value: Any, loc: list[str | int]) -> float:
    try:
        fraction = float(value) if value is not None else 0.0
    except (TypeError, ValueError):
        fraction = float("nan")
    if not 0.0 <= fraction < 1.0:  # also NaN
        raise InvalidInput.at(loc, f"`check_fraction` must be a number in [0, 1), got {value!r}")
    return fraction


@router.post(
    "/robots/{robot_id}/datasets/upload",
    status_code=201,
    response_model=DatasetPublic,
    openapi_extra={"requestBody": _UPLOAD_BODY},
    responses={
        **problem_responses(400, 401, 403, 404, 409, 413, 422),
        **_problem(415, "Neither a text/csv nor a multipart/form-data body"),
    },
)
async def upload_dataset(
    principal: WritePrincipal,
    loaded: RobotDep,
    db: DatabaseDep,
    request: Request,
    name: Annotated[
        str | None,
        Query(pattern=DATASET_NAME_PATTERN, description="Default: the file name, or `upload`"),
    ] = None,
    check_fraction: Annotated[
        float | None,
        Query(
            ge=0,
            lt=1,
            description="Share of rows (spread evenly over the file) for checking; "
            "must be 0 with a `split` column",
        ),
    ] = None,
) -> FastJSONResponse:
    """Measured positions and sags as CSV (`text/csv` body or multipart `file`); every row is
    checked and bad rows are listed by line number (422, nothing stored); see docs/api.md."""
    content_type = request.headers.get("content-type", "").split(";")[0].strip().lower()
    form = None
    filename: str | None = None
    if content_type == "multipart/form-data":
        form = await request.form(max_files=1, max_fields=10)
        upload = form.get("file")
        if not isinstance(upload, UploadFile):
            raise InvalidInput.at(("body", "file"), "`file` is required: the CSV as a file field")
        data = await upload.read()
        filename = uploads.file_name(
            next(
                (value for key, value in upload.headers.raw if key == b"content-disposition"), None
            )
        )
    elif content_type in ("text/csv", "application/csv"):  # not text/plain: a CSV is sent as CSV
        data = await request.body()
    else:
        raise UnsupportedMediaType(
            f"send the CSV as `Content-Type: text/csv` or as the `file` "
            f"of a multipart/form-data body (got {content_type!r})"
        )
    name_value, name_loc = _form_value(form, "name", name)
    if name_value is not None and not re.match(DATASET_NAME_PATTERN, str(name_value)):
        raise InvalidInput.at(
            name_loc, "`name` must be 1 to 128 characters, none of them a control character"
        )
    fraction_value, fraction_loc = _form_value(form, "check_fraction", check_fraction)
    fraction = _check_fraction(fraction_value, fraction_loc)

    def store() -> dict[str, Any]:
        return uploads.create_upload(
            db,
            principal,
            robot_id=loaded.id,
            robot=loaded.robot,
            data=data,
            name=name_value,
            check_fraction=fraction,
            check_fraction_loc=fraction_loc,
            filename=filename,
            media_type=content_type,
        )

    return FastJSONResponse(await run_in_threadpool(store), status_code=201)


@router.get(
    "/datasets", response_model=DatasetList, responses=problem_responses(401, 403, 404, 422)
)
def list_datasets(
    principal: ReadPrincipal,
    session: SessionDep,
    page: Page,
    robot_id: Annotated[
        str | None,
        Query(
            min_length=1,
            max_length=80,
            pattern=REFERENCE_PATTERN,
            description="Only datasets of this robot revision (an id, `name@revision`, or a name "
            "for its latest revision)",
        ),
    ] = None,
    source: Annotated[Source | None, Query(description="`generated` or `uploaded`")] = None,
) -> FastJSONResponse:
    """The team's datasets, newest first."""
    revision = None if robot_id is None else robots.resolve(session, principal, robot_id).id
    return FastJSONResponse(
        reading.list_page(session, principal, robot_id=revision, source=source, page=page)
    )


@router.get(
    "/datasets/{dataset_id}",
    response_model=DatasetPublic,
    responses=problem_responses(401, 403, 404, 422),
)
def get_dataset(
    dataset_id: DatasetId, principal: ReadPrincipal, session: SessionDep
) -> FastJSONResponse:
    """One dataset: its spec, status and summary statistics."""
    return FastJSONResponse(reading.to_public(reading.get(session, principal, dataset_id)))


@router.get(
    "/datasets/{dataset_id}/data",
    responses={
        **problem_responses(401, 403, 404, 422),
        **_CONFLICT,
        200: {
            "content": {"text/csv": {"schema": {"type": "string"}}},
            "description": "`split,x,y,z,sag_1,…`, one row per point",
        },
    },
)
def download_dataset(
    dataset_id: DatasetId,
    principal: ReadPrincipal,
    session: SessionDep,
    db: DatabaseDep,
    split: Annotated[
        Literal["train", "check", "all"], Query(description="Which rows (`all`: train then check)")
    ] = "all",
    format: Annotated[Literal["csv"], Query(description="Only `csv` so far")] = "csv",
) -> StreamingResponse:
    """The data as CSV, streamed chunk by chunk; 409 until the dataset is ready."""
    dataset = reading.get_ready(session, principal.team_id, dataset_id)
    session.close()  # the stream reads with a session of its own
    splits = ("train", "check") if split == "all" else (split,)
    filename = f"dataset-{dataset.id}-{split}.csv"
    return StreamingResponse(
        export.csv_stream(db, dataset, splits),
        media_type="text/csv; charset=utf-8",
        headers={"Content-Disposition": f'attachment; filename="{filename}"'},
    )
