"""The one exception handler: every error is problem+json."""

from __future__ import annotations

from collections.abc import Callable

from starlette.testclient import TestClient

from tests.service.conftest import Team, assert_problem


def test_unexpected_exception_is_a_logged_500_problem(
    make_client: Callable[..., TestClient],
) -> None:
    client = make_client()

    async def broken() -> None:
        raise RuntimeError("boom")

    client.app.add_api_route("/boom", broken)  # type: ignore[attr-defined]
    problem = assert_problem(client.get("/boom"), 500)
    assert problem["type"] == "/problems/internal-error"
    assert "boom" not in problem["detail"]  # internals are logged, not answered


def test_method_not_allowed_lists_every_method_of_the_path(client: TestClient, team: Team) -> None:
    response = client.put("/api/v1/robots", headers=team.headers())
    assert_problem(response, 405)
    assert response.headers["allow"] == "GET, POST"


def test_control_characters_never_reach_the_database(client: TestClient, team: Team) -> None:
    """PostgreSQL rejects NUL in text: such input must be a 422, not a driver error."""
    headers = team.headers()
    assert_problem(
        client.get("/api/v1/robots", params={"name": "a\x00b"}, headers=headers), 422, field="name"
    )
    assert_problem(client.get("/api/v1/robots/a%00b", headers=headers), 422, field="robot_id")
    assert_problem(
        client.post("/api/v1/robots/a%00b/ik", json={"poses": [[0, 0, 1]]}, headers=headers),
        422,
        field="robot_id",
    )
    assert_problem(client.delete("/api/v1/keys/a%00b", headers=headers), 422, field="key_id")
    assert_problem(
        client.post("/api/v1/keys", json={"label": "a\x00b"}, headers=headers), 422, field="label"
    )


def test_an_error_at_a_location_names_its_field_as_validation_errors_do() -> None:
    from service.kit.errors import InvalidInput, NotFound

    error = InvalidInput.at(("body", "paths", 3, "path", "step"), "`step` must be > 0")
    assert error.status == 422 and error.detail == "`step` must be > 0"
    assert error.errors == [
        {
            "loc": ["body", "paths", 3, "path", "step"],
            "field": "paths[3].path.step",
            "message": "`step` must be > 0",
            "type": "value_error",
        }
    ]
    row = InvalidInput.at(("body", "lines", 7), "line 7: bad", error_type="csv_row", line=7)
    assert row.errors == [
        {
            "loc": ["body", "lines", 7],
            "field": "lines[7]",
            "message": "line 7: bad",
            "type": "csv_row",
            "line": 7,
        }
    ]
    missing = NotFound.at(("body", "surrogate"), "unknown", error_type="unknown_model")
    assert missing.status == 404 and missing.errors is not None
    assert missing.errors[0]["field"] == "surrogate"
    assert InvalidInput.at(("body",), "empty").errors == [
        {"loc": ["body"], "field": "body", "message": "empty", "type": "value_error"}
    ]
