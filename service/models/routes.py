"""HTTP routes of the model registry: training, versions, aliases, archive, comparison,
export and import, plots."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Body, File, Form, Path, Query, UploadFile
from starlette.responses import Response

from service.db.deps import DatabaseDep, SessionDep, WriteSessionDep
from service.jobs.deps import EnqueueDep
from service.jobs.schemas import QUOTA_RESPONSES
from service.keys.deps import AuthenticatedRoute, ReadPrincipal, WritePrincipal
from service.kit.deps import SettingsDep
from service.kit.pagination import Page
from service.kit.responses import FastJSONResponse, problem_responses
from service.models import aliases, artifacts, comparison, reading, registry, training
from service.models.schemas import (
    OPTIONAL_UUID_PATTERN,
    TEXT_PATTERN,
    AliasPath,
    AliasPublic,
    AliasSet,
    Comparison,
    ModelCreate,
    ModelList,
    ModelNamePath,
    ModelPublic,
    ModelSubmitted,
    ModelUpdate,
    PlotKind,
    ScoreRequest,
    ScoringSubmitted,
    Split,
    Tag,
    VersionList,
    VersionPath,
    VersionPublic,
    VersionsQuery,
    VersionUpdate,
)
from service.robots.schemas import NAME_PATTERN, REFERENCE_PATTERN

router = APIRouter(prefix="/api/v1/models", tags=["models"], route_class=AuthenticatedRoute)

_CONFLICT: dict[int | str, dict[str, Any]] = {
    409: {
        "description": "Conflicts with the registry's state (problem+json)",
        "content": {
            "application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}
        },
    }
}
_READ = problem_responses(401, 403, 404, 422)
_WRITE = {**problem_responses(400, 401, 403, 404, 422), **_CONFLICT}


@router.post(
    "",
    status_code=202,
    response_model=ModelSubmitted,
    responses={**problem_responses(400, 401, 403, 404, 413, 422), **_CONFLICT, **QUOTA_RESPONSES},
)
def train_model(
    body: ModelCreate,
    principal: WritePrincipal,
    db: DatabaseDep,
    settings: SettingsDep,
    enqueue: EnqueueDep,
) -> FastJSONResponse:
    """Train the next version of `name` as a job. The version number is allocated when the
    job succeeds and is then in the job's `result` (`name`, `version`, `model_version_id`)."""
    submitted = training.submit_training(db, settings, enqueue, principal, body)
    return FastJSONResponse(submitted, status_code=202)


@router.get("", response_model=ModelList, responses=problem_responses(401, 403, 422))
def list_models(
    principal: ReadPrincipal,
    session: SessionDep,
    page: Page,
    robot_name: Annotated[
        str | None,
        Query(max_length=64, pattern=NAME_PATTERN, description="Only models of this robot name"),
    ] = None,
) -> FastJSONResponse:
    """The team's models by name, each with its latest version and aliases."""
    return FastJSONResponse(
        reading.list_models(session, principal, robot_name=robot_name, page=page)
    )


@router.get("/{name}", response_model=ModelPublic, responses=_READ)
def get_model(
    name: ModelNamePath, principal: ReadPrincipal, session: SessionDep
) -> FastJSONResponse:
    """One model: its robot name, description, latest version (not archived) and aliases."""
    model = reading.get_model(session, principal, name)
    return FastJSONResponse(reading.model_publics(session, [model])[0])


@router.patch("/{name}", response_model=ModelPublic, responses=_WRITE)
def update_model(
    name: ModelNamePath, body: ModelUpdate, principal: WritePrincipal, session: WriteSessionDep
) -> FastJSONResponse:
    """Change the model's description."""
    return FastJSONResponse(registry.update_model(session, principal, name, body.description))


@router.get("/{name}/versions", response_model=VersionList, responses=_READ)
def list_versions(
    name: ModelNamePath,
    principal: ReadPrincipal,
    session: SessionDep,
    page: Page,
    include_archived: Annotated[bool, Query(description="Archived versions too")] = False,
) -> FastJSONResponse:
    """Versions in order (1, 2, …), without their parameters, settings and history."""
    return FastJSONResponse(
        reading.list_versions(
            session, principal, name, include_archived=include_archived, page=page
        )
    )


@router.post(
    "/{name}/versions/import",
    status_code=201,
    response_model=VersionPublic,
    responses={**_WRITE, **problem_responses(413)},
)
def import_version(
    name: ModelNamePath,
    principal: WritePrincipal,
    db: DatabaseDep,
    files: Annotated[
        list[UploadFile],
        File(
            min_length=1,
            max_length=artifacts.MAX_FIS_FILES,
            description="MATLAB .fis files, one per cable (in the natural order of their names: "
            "`…_out1.fis`, `…_out2.fis`, …), or zips of them",
        ),
    ],
    robot_id: Annotated[
        str,
        Form(
            min_length=1,
            max_length=80,
            pattern=REFERENCE_PATTERN,
            description="The robot revision the model is for",
        ),
    ],
    dataset_id: Annotated[
        str,
        Form(
            pattern=OPTIONAL_UUID_PATTERN,
            description=("Optional: a dataset of the robot to compute the version's metrics on"),
        ),
    ] = "",
    description: Annotated[
        str,
        Form(
            max_length=2000,
            pattern=TEXT_PATTERN,
            description=("Free text for the version, up to 2,000 characters"),
        ),
    ] = "",
    tags: Annotated[
        list[Tag],
        Form(max_length=32, description=("Free labels, up to 32 (repeat the field for each)")),
    ] = [],  # noqa: B006 (FastAPI copies it)
) -> FastJSONResponse:
    """Register .fis files (e.g. from MATLAB's Fuzzy Logic Toolbox) as the next version."""
    uploads = [
        (
            upload.filename or f"file{index + 1}.fis",
            upload.file.read(artifacts.MAX_UNZIPPED_BYTES + 1),
        )
        for index, upload in enumerate(files)
    ]
    version = artifacts.import_version(
        db,
        principal,
        name,
        robot_ref=robot_id,
        uploads=uploads,
        dataset_id=dataset_id or None,
        description=description,
        tags=tags,
    )
    return FastJSONResponse(version, status_code=201)


@router.get("/{name}/versions/{version:int}", response_model=VersionPublic, responses=_READ)
def get_version(
    name: ModelNamePath, version: VersionPath, principal: ReadPrincipal, session: SessionDep
) -> FastJSONResponse:
    """Parameters, settings, metrics, lineage, checksum, aliases, tags (archived too)."""
    model, row = reading.get_version(session, principal, name, version)
    return FastJSONResponse(reading.version_public(session, model, row))


@router.patch("/{name}/versions/{version:int}", response_model=VersionPublic, responses=_WRITE)
def update_version(
    name: ModelNamePath,
    version: VersionPath,
    body: VersionUpdate,
    principal: WritePrincipal,
    session: WriteSessionDep,
) -> FastJSONResponse:
    """Change the description or the tags (the parameters never change)."""
    return FastJSONResponse(registry.update_version(session, principal, name, version, body))


@router.post(
    "/{name}/versions/{version:int}/archive", response_model=VersionPublic, responses=_WRITE
)
def archive_version(
    name: ModelNamePath, version: VersionPath, principal: WritePrincipal, session: WriteSessionDep
) -> FastJSONResponse:
    """Soft delete: still resolves by number, never by alias nor as the latest. 409 while an
    alias points at it."""
    return FastJSONResponse(registry.set_archived(session, principal, name, version, True))


@router.post(
    "/{name}/versions/{version:int}/unarchive", response_model=VersionPublic, responses=_WRITE
)
def unarchive_version(
    name: ModelNamePath, version: VersionPath, principal: WritePrincipal, session: WriteSessionDep
) -> FastJSONResponse:
    """Undo an archive: the version resolves as the latest again (if highest) and may be given
    an alias."""
    return FastJSONResponse(registry.set_archived(session, principal, name, version, False))


@router.post(
    "/{name}/versions/{version:int}/score",
    status_code=202,
    response_model=ScoringSubmitted,
    responses={**_WRITE, **QUOTA_RESPONSES},
)
def score_version(
    name: ModelNamePath,
    version: VersionPath,
    principal: WritePrincipal,
    db: DatabaseDep,
    settings: SettingsDep,
    enqueue: EnqueueDep,
    body: Annotated[ScoreRequest | None, Body(examples=[{"force": True}])] = None,
) -> FastJSONResponse:
    """Score a version at the end effector (`metrics.position_error` and its `gate`) by a
    `scoring` job, e.g. one registered before scores existed. 409 while a scoring job of it
    is queued or running, or if it is scored already unless `"force": true`."""
    force = body is not None and body.force
    submitted = training.submit_scoring(
        db, settings, enqueue, principal, name, version, force=force
    )
    return FastJSONResponse(submitted, status_code=202)


@router.get(
    "/{name}/versions/{version:int}/export",
    response_class=Response,
    responses={
        **_READ,
        200: {
            "description": "`json`: the parameters document "
            "(`ANFIS.from_dict` reads it); `fis`: a zip of one "
            "MATLAB .fis file per cable",
            "content": {"application/json": {"schema": {"type": "object"}}, "application/zip": {}},
        },
    },
)
def export_version(
    name: ModelNamePath,
    version: VersionPath,
    principal: ReadPrincipal,
    session: SessionDep,
    format: Annotated[Literal["json", "fis"], Query(description="json or fis (zip)")] = "json",
) -> Response:
    """Download a version: `json`, the parameters document (`cdpr.anfis.ANFIS.from_dict` reads
    it) with the version's `physics` (`X-Checksum-SHA256` is the version's `checksum`, of the
    document without `physics`), or `fis`, a zip of one MATLAB .fis
    file per cable (inputs `x`, `y`, `z`, and a platform model's angles by name: `roll`,
    `pitch`, `yaw`, rad; outputs `sag_1`…, ranges in m)."""
    _, row = reading.get_version(session, principal, name, version)
    stem = f"{name}-v{version}"
    if format == "fis":
        return Response(
            artifacts.export_fis(name, row),
            media_type="application/zip",
            headers={"Content-Disposition": f'attachment; filename="{stem}-fis.zip"'},
        )
    # The parameters document with the physics of the version's dataset, which `cdpr-sag ik
    # --surrogate file.json` solves with; the checksum is of the document without `physics`.
    return FastJSONResponse(
        {**row.parameters, "physics": row.physics},
        headers={
            "Content-Disposition": f'attachment; filename="{stem}.json"',
            "X-Checksum-SHA256": row.checksum,
        },
    )


@router.get(
    "/{name}/versions/{version:int}/plots/{kind}",
    response_class=Response,
    responses={
        **_READ,
        **_CONFLICT,
        200: {"description": "The figure", "content": {"image/png": {}}},
    },
)
def plot_version(
    name: ModelNamePath,
    version: VersionPath,
    kind: Annotated[
        PlotKind, Path(description=("`training_curves`, `error_histogram` or `response_surface`"))
    ],
    principal: ReadPrincipal,
    session: SessionDep,
    cable: Annotated[
        int | None,
        Query(
            ge=1,
            le=64,
            description=("1-based; default every cable (the first for a response surface)"),
        ),
    ] = None,
    split: Annotated[
        Split | None,
        Query(
            description=("error_histogram: which split of the dataset (default check, else train)")
        ),
    ] = None,
    z: Annotated[
        float | None,
        Query(
            ge=-1e5,
            le=1e5,
            allow_inf_nan=False,
            description=("response_surface: height of the plane, m (default mid-workspace)"),
        ),
    ] = None,
) -> Response:
    """PNG: `training_curves` (RMSE per epoch), `error_histogram` (prediction minus target on
    the version's dataset), `response_surface` (predicted sag over a horizontal plane)."""
    image = artifacts.plot(
        session, principal, name, version, kind=kind, cable=cable, split=split, z=z
    )
    return Response(image, media_type="image/png")


@router.put("/{name}/aliases/{alias}", response_model=AliasPublic, responses=_WRITE)
def set_alias(
    name: ModelNamePath,
    alias: AliasPath,
    body: AliasSet,
    principal: WritePrincipal,
    session: WriteSessionDep,
) -> FastJSONResponse:
    """Point `alias` at a version (one version per alias; moving it is one atomic update).
    409 naming `force` if the version is worse than straight cables at the effector (its
    `gate`) or the move changes the physics the alias's clients get; `"force": true` moves it
    anyway and records who and when with the alias (`forced_aliases` of the model)."""
    return FastJSONResponse(
        aliases.put_alias(session, principal, name, alias, body.version, force=body.force)
    )


@router.delete(
    "/{name}/aliases/{alias}", status_code=204, response_class=Response, responses=_WRITE
)
def delete_alias(
    name: ModelNamePath, alias: AliasPath, principal: WritePrincipal, session: WriteSessionDep
) -> Response:
    """Remove an alias (the version it pointed at stays); 204."""
    aliases.delete_alias(session, principal, name, alias)
    return Response(status_code=204)


@router.get(
    "/{name}/compare/training_curves",
    response_class=Response,
    responses={
        **_READ,
        **_CONFLICT,
        200: {"description": "The figure", "content": {"image/png": {}}},
    },
)
def compare_training_curves(
    name: ModelNamePath, versions: VersionsQuery, principal: ReadPrincipal, session: SessionDep
) -> Response:
    """PNG: the training and checking RMSE per epoch (mean over cables) of several versions
    overlaid (`?versions=1,2`); imports, which have no history, are left out."""
    numbers = [int(part) for part in versions.split(",")]
    return Response(
        artifacts.compared_curves(session, principal, name, numbers), media_type="image/png"
    )


@router.get("/{name}/compare", response_model=Comparison, responses=_READ)
def compare_versions(
    name: ModelNamePath, versions: VersionsQuery, principal: ReadPrincipal, session: SessionDep
) -> FastJSONResponse:
    """Metrics of several versions side by side (`?versions=1,2`)."""
    numbers = [int(part) for part in versions.split(",")]
    return FastJSONResponse(comparison.compare(session, principal, name, numbers))
