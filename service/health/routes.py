"""GET /healthz, /readyz and /metrics."""

from __future__ import annotations

from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool
from starlette.responses import Response

from service.db.deps import DatabaseDep
from service.health import service as checks
from service.kit.compute import compute_of
from service.kit.deps import SettingsDep
from service.kit.errors import problem_response
from service.kit.prometheus import render
from service.kit.responses import FastJSONResponse

router = APIRouter(tags=["health"])


@router.get("/healthz", summary="The process is alive")
async def healthz() -> dict[str, str]:
    """Liveness: `{"status": "ok"}` while the process answers; checks nothing else and needs
    no token."""
    return {"status": "ok"}


@router.get(
    "/readyz",
    summary="The database and the queue are reachable, the storage has room, the compute pool "
    "is not jammed",
    responses={
        503: {
            "description": "Not ready (problem+json with `checks`)",
            "content": {
                "application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}
            },
        }
    },
)
async def readyz(db: DatabaseDep, settings: SettingsDep, request: Request) -> Response:
    """Readiness: `{"status": "ready", "checks": {...}}` when the database, the queue, the
    storage and the compute pool are fine, else 503 problem+json whose `checks` say which is
    not (`compute`: `jammed: …` while compute threads are stuck past their deadline); needs no
    token."""
    results = {
        "database": await run_in_threadpool(checks.check_database, db),
        "queue": await run_in_threadpool(checks.check_queue, settings),
        "storage": await run_in_threadpool(checks.check_storage, settings, db),
        "compute": compute_of(request).jammed() or "ok",
    }
    if all(value == "ok" for value in results.values()):
        return FastJSONResponse({"status": "ready", "checks": results})
    failing = "; ".join(f"{name} {value}" for name, value in results.items() if value != "ok")
    return problem_response(
        status=503,
        title="Not ready",
        detail=f"not ready: {failing}",
        slug="not-ready",
        instance="/readyz",
        extensions={"checks": results},
    )


@router.get(
    "/metrics",
    summary="Prometheus text format",
    responses={200: {"content": {"text/plain": {"schema": {"type": "string"}}}}},
)
async def metrics() -> Response:
    """Prometheus metrics of this process (requests, latencies, IK poses by method); needs no
    token."""
    body, content_type = render()
    return Response(body, media_type=content_type)
