"""Property-based checks over the app's own OpenAPI schema: no input produces a 500, and every
answer conforms to the schema (status codes, media types, bodies). Bounded: a few dozen
examples per operation, so the suite stays fast.

The examples are drawn from one seed per run (random, or CDPR_SCHEMATHESIS_SEED to replay a
run; printed in the header), so that with CDPR_TEST_POSTGRES_URL set the very same cases are
replayed against SQLite and PostgreSQL (issue 23: PostgreSQL-only 500s such as jsonb's big
integers or a NUL in stored text), while each run still draws new ones."""

from __future__ import annotations

import os
import random
import zlib
from collections.abc import Callable
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, seed, settings
from schemathesis.generation import GenerationMode
from schemathesis.specs.openapi.checks import positive_data_acceptance
from starlette.testclient import TestClient
from starlette.types import ASGIApp, Receive, Scope, Send

from service.app import create_app
from service.kit.settings import Settings

MAX_EXAMPLES = 40
# One seed for the run: the same cases for every backend (see the module docstring).
RUN_SEED = int(os.environ.get("CDPR_SCHEMATHESIS_SEED") or random.SystemRandom().randrange(2**32))
TOKEN = "cdpr_schemathesis-bootstrap-token-0123456789"


class _AppUnderTest:
    """The schema is loaded at collection time; the app on the test database comes later."""

    def __init__(self) -> None:
        # Only the OpenAPI document is asked of this first app; it never touches a database.
        self.target: ASGIApp = create_app(Settings(database_url="sqlite://", auth="off"))
        self.context: dict[str, Any] = {}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        await self.target(scope, receive, send)


APP = _AppUnderTest()
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


@schema.auth(refresh_interval=None)
class _BearerToken:
    """Given to schemathesis, so that it also knows which cases omit it on purpose.

    Some cases are built at collection time, so the token is fixed: the bootstrap token.
    """

    def get(self, case: Any, context: Any) -> str:
        return TOKEN

    def set(self, case: Any, data: str, context: Any) -> None:
        case.headers = {**(case.headers or {}), "Authorization": f"Bearer {data}"}


@pytest.fixture(autouse=True)
def _app_on_test_database(make_client: Callable[..., TestClient]) -> None:
    client = make_client(bootstrap_token=TOKEN)
    robot = client.post(
        "/api/v1/robots/presets/paper", headers={"Authorization": f"Bearer {TOKEN}"}
    ).json()
    APP.target = client.app
    APP.context = {"robot_id": robot["id"]}


@schema.parametrize()
@settings(
    max_examples=MAX_EXAMPLES,
    deadline=None,
    suppress_health_check=list(HealthCheck),
    database=None,
)
@seed(RUN_SEED)
def test_no_input_gives_a_server_error_and_answers_conform(case: Any) -> None:
    positive = case.meta is None or case.meta.generation.mode == GenerationMode.POSITIVE
    real_robot = zlib.crc32(repr(case.body).encode()) % 2 == 1
    if positive and real_robot and "robot_id" in (case.path_parameters or {}):
        # Half of the valid cases address the real robot, so that the solver itself is exercised.
        case.path_parameters["robot_id"] = APP.context["robot_id"]
    excluded = []
    trajectories = case.operation.path in (
        "/api/v1/robots/{robot_id}/trajectories/evaluate",
        "/api/v1/robots/{robot_id}/trajectories/batches",
    )
    if trajectories:
        # Nor can it say "exactly one of step and nodes_per_segment", "times increase" or how
        # many nodes a step makes (413 beyond the limit): checked in test_trajectories.py.
        excluded.append(positive_data_acceptance)
    if case.operation.path == "/api/v1/robots/{robot_id}/fk":
        # Nor "one length per cable of the robot" or "one start per set of lengths": 422s
        # naming `cable_lengths[i]` and `initial_poses` (checked in test_fk.py).
        excluded.append(positive_data_acceptance)
    if case.operation.path == "/api/v1/robots/{robot_id}/ik":
        # Nor "6-number poses for a robot with a platform only": a 422 naming `poses[i]`
        # (checked in test_platform_http.py).
        excluded.append(positive_data_acceptance)
    if case.operation.method.upper() in ("PUT", "PATCH") and case.operation.path == (
        "/api/v1/robots/{robot_id}"
    ):
        # As for POST below, and a schema cannot say "`name` is the path's", nor which fields
        # a merge patch may hold (checked in test_archive.py).
        excluded.append(positive_data_acceptance)
    if case.operation.method.upper() == "POST" and case.operation.path == "/api/v1/robots":
        # A JSON schema cannot say "anchors must not coincide", "tau_min < tau_max" or "box
        # min < max": schema-valid robots can rightly be 422 (checked in test_robots.py).
        excluded.append(positive_data_acceptance)
    if case.operation.path in (
        "/api/v1/robots/{robot_id}/datasets",
        "/api/v1/robots/{robot_id}/datasets/upload",
        "/api/v1/robots/{robot_id}/workspace",
        "/api/v1/models/{name}/versions/import",
    ):
        # Nor "box min < max", nor which CSV rows or .fis files are valid, nor whether the
        # robot a case names (one schemathesis created) has a workspace box to sample or grid:
        # checked in test_datasets.py, test_robots.py and test_models.py.
        excluded.append(positive_data_acceptance)
    try:
        case.call_and_validate(excluded_checks=excluded)
    except Exception as error:
        error.add_note(f"replay the run's cases with CDPR_SCHEMATHESIS_SEED={RUN_SEED}")
        raise
