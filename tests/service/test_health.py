"""Liveness, readiness (database and queue) and Prometheus metrics."""

from __future__ import annotations

from collections.abc import Callable

from starlette.testclient import TestClient

from tests.service.conftest import Team, assert_problem


def test_healthz_needs_no_token(client: TestClient) -> None:
    response = client.get("/healthz")
    assert response.status_code == 200 and response.json() == {"status": "ok"}


def test_readyz_reports_database_and_queue(client: TestClient) -> None:
    response = client.get("/readyz")
    assert response.status_code == 200, response.text
    assert response.json() == {
        "status": "ready",
        "checks": {"database": "ok", "queue": "ok", "storage": "ok", "compute": "ok"},
    }


def test_readyz_is_503_when_the_queue_is_unreachable(
    make_client: Callable[..., TestClient],
) -> None:
    client = make_client(queue_url="redis://127.0.0.1:1/0")
    problem = assert_problem(client.get("/readyz"), 503)
    assert problem["checks"]["database"] == "ok"
    assert problem["checks"]["queue"].startswith("unreachable")


def test_metrics_count_requests_per_route_template(client: TestClient, team: Team) -> None:
    robot = client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()
    for _ in range(2):
        client.post(
            f"/api/v1/robots/{robot['id']}/ik", json={"poses": [[0, 0, 1]]}, headers=team.headers()
        )
    client.get(f"/api/v1/robots/{robot['id']}", headers=team.headers())
    response = client.get("/metrics")
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/plain")
    text = response.text
    assert 'route="/api/v1/robots/{robot_id}/ik",status="200"' in text
    assert "cdpr_http_request_duration_seconds_bucket" in text
    assert robot["id"] not in text  # templates, never raw paths


def test_openapi_documents_problems(client: TestClient) -> None:
    schema = client.get("/openapi.json").json()
    assert "Problem" in schema["components"]["schemas"]
    ik = schema["paths"]["/api/v1/robots/{robot_id}/ik"]["post"]
    assert "application/problem+json" in ik["responses"]["413"]["content"]
    assert "application/problem+json" in ik["responses"]["422"]["content"]
