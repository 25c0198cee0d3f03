"""The FastAPI application factory."""

from __future__ import annotations

import gc
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from pydantic import BaseModel, Field
from starlette.concurrency import run_in_threadpool

from cdpr import compiled
from service.dashboard.docs import router as docs_router
from service.dashboard.routes import router as dashboard_router
from service.datasets.routes import router as datasets_router
from service.db.deps import DATABASE
from service.db.engine import Database
from service.health.routes import router as health_router
from service.jobs.deps import ENQUEUE
from service.jobs.queue import Enqueue, make_enqueue
from service.jobs.routes import router as jobs_router
from service.keys import service as keys_service
from service.keys.deps import DEFAULT_PRINCIPAL, PRINCIPAL_CACHE, DefaultPrincipal
from service.keys.routes import router as keys_router
from service.kinematics.deps import KINEMATICS, KinematicsServices
from service.kinematics.fk.routes import router as forward_router
from service.kinematics.fk.service import fk_batcher
from service.kinematics.ik.routes import router as kinematics_router
from service.kinematics.ik.service import ik_batcher
from service.kinematics.stream import router as stream_router
from service.kit.compute import COMPUTE, ComputePool
from service.kit.deps import SETTINGS
from service.kit.errors import install_error_handlers
from service.kit.limits import BodyLimitMiddleware, NoSniffMiddleware
from service.kit.prometheus import MetricsMiddleware
from service.kit.responses import FastJSONResponse
from service.kit.security import PrincipalCache
from service.kit.settings import Settings
from service.kit.state import AppState, install
from service.models.deps import SURROGATES
from service.models.routes import router as models_router
from service.models.surrogates import Surrogates
from service.robots.cache import RobotCache
from service.robots.deps import ROBOT_CACHE
from service.robots.routes import router as robots_router
from service.trajectories.batch_routes import router as trajectory_batches_router
from service.trajectories.routes import router as trajectories_router
from service.workspace.routes import router as workspace_router

API_VERSION = "1.0.0"


class ProblemField(BaseModel):
    loc: list[str | int] = Field(
        description="Where: `body`, `query` or `path` first, then keys and 0-based indices"
    )
    field: str = Field(description="The same path written `a.b[0][1]`")
    message: str = Field(description="What is wrong with it")
    type: str = Field(description="The kind of error, e.g. `missing`, `less_than_equal`")


class Problem(BaseModel):
    """RFC 9457 problem details."""

    type: str = Field(description="`/problems/<slug>` (see docs/api.md) or `about:blank`")
    title: str = Field(description="Short summary of the problem type")
    status: int = Field(description="The HTTP status code")
    detail: str = Field(description="What went wrong with this request")
    instance: str | None = Field(default=None, description="The path of the request")
    errors: list[ProblemField] | None = Field(
        default=None, description="For validation errors: each bad field"
    )


logger = logging.getLogger(__name__)


def _startup(settings: Settings, db: Database) -> None:
    # The compiled kernels (cdpr.compiled) are compiled, or loaded from their cache, before
    # the first request, so that no request pays for the compile.
    seconds = compiled.warm()
    logger.info("compiled kernels ready in %.2f s (enabled: %s)", seconds, compiled.enabled())
    if settings.bootstrap_token is not None:
        keys_service.ensure_bootstrap_token(db, settings.bootstrap_token.get_secret_value())


def _custom_openapi(app: FastAPI) -> dict[str, Any]:
    if app.openapi_schema is None:
        schema = get_openapi(
            title=app.title, version=app.version, description=app.description, routes=app.routes
        )
        schemas = schema.setdefault("components", {}).setdefault("schemas", {})
        problem = Problem.model_json_schema(ref_template="#/components/schemas/{model}")
        schemas.update(problem.pop("$defs", {}))
        schemas["Problem"] = problem
        schema["components"]["securitySchemes"] = {"bearer": {"type": "http", "scheme": "bearer"}}
        # Everything under /api needs a token; the probes (/healthz, /readyz, /metrics) do not.
        for path, operations in schema.get("paths", {}).items():
            if path.startswith("/api/"):
                for operation in operations.values():
                    operation["security"] = [{"bearer": []}]
        app.openapi_schema = schema
    return app.openapi_schema


def create_app(
    settings: Settings | None = None,
    *,
    database: Database | None = None,
    enqueue: Enqueue | None = None,
) -> FastAPI:
    """Build the service. Migrations are not run here (``cdpr-sag serve`` runs them first).

    ``enqueue(job_id)`` puts a job on the queue (default: the huey queue of ``settings``).
    """
    settings = settings if settings is not None else Settings()
    db = database if database is not None else Database.from_settings(settings)
    robot_cache = RobotCache()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        await run_in_threadpool(_startup, settings, db)
        # Objects alive after startup (modules, the app) never become garbage: keep them out of
        # the cyclic collector's scans, which large batches (100k lists) trigger often.
        gc.freeze()
        try:
            yield
        finally:
            robot_cache.close()
            if database is None:
                db.dispose()

    app = FastAPI(
        title="CDPR-Sag",
        version=API_VERSION,
        description="Inverse kinematics with cable sag for cable-driven parallel robots. "
        "SI units; errors are RFC 9457 problem+json. See docs/api.md.",
        lifespan=lifespan,
        default_response_class=FastJSONResponse,
        # /docs and /redoc are served from the package (service/dashboard/docs.py), not a CDN.
        docs_url=None,
        redoc_url=None,
    )
    # Read by the typed dependencies in each layer's deps.py; the routes never read the state.
    surrogates = Surrogates(db)
    state = AppState()
    state.put(SETTINGS, settings)
    state.put(DATABASE, db)
    state.put(COMPUTE, ComputePool.from_settings(settings))
    state.put(PRINCIPAL_CACHE, PrincipalCache(settings.auth_cache_seconds))
    state.put(DEFAULT_PRINCIPAL, DefaultPrincipal())
    state.put(ROBOT_CACHE, robot_cache)
    state.put(SURROGATES, surrogates)
    state.put(
        KINEMATICS,
        KinematicsServices(
            settings=settings,
            ik_batcher=ik_batcher(),
            fk_batcher=fk_batcher(),
            surrogates=surrogates,
        ),
    )
    state.put(ENQUEUE, enqueue if enqueue is not None else make_enqueue(settings))
    install(app, state)
    install_error_handlers(app)
    app.add_middleware(
        BodyLimitMiddleware,
        max_body_bytes=settings.max_body_bytes,
        body_timeout=settings.body_timeout_seconds,
    )
    app.add_middleware(MetricsMiddleware)
    app.add_middleware(NoSniffMiddleware)
    # The hot route first: routes are matched in order.
    app.include_router(kinematics_router)
    app.include_router(stream_router)
    app.include_router(forward_router)
    app.include_router(robots_router)
    app.include_router(workspace_router)
    app.include_router(trajectories_router)
    app.include_router(trajectory_batches_router)
    app.include_router(datasets_router)
    app.include_router(models_router)
    app.include_router(jobs_router)
    app.include_router(keys_router)
    app.include_router(health_router)
    app.include_router(dashboard_router)
    app.include_router(docs_router)
    app.openapi = lambda: _custom_openapi(app)  # type: ignore[method-assign]
    return app
