"""``WS /api/v1/robots/{robot_id}/stream``: each message answered as ``POST …/ik`` answers
it, in order; errors as messages; refusals before the handshake; the idle close."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from typing import Any

import pytest
from starlette.testclient import TestClient, WebSocketDenialResponse
from starlette.websockets import WebSocketDisconnect

from tests.service.conftest import Team

MESSAGES: list[dict[str, Any]] = [
    {"poses": [[0.5, 0.2, 1.0]]},
    {"poses": [[0, 0, 1], [2.8, 0, 1], [3.4, 3.4, 0.3]], "fields": ["cable_length", "sag_length"]},
    {"poses": [[1, 1, 1]], "cable_model": "straight"},
    {"poses": [[1, 1, 1]], "statics": "coupled", "tension_method": "min_norm"},
    {"poses": [[4, 4, 4]]},  # on an anchor: a per-pose status
]


@pytest.fixture
def paper(client: TestClient, team: Team) -> dict[str, Any]:
    response = client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    assert response.status_code == 201, response.text
    return dict(response.json())


def _stream(client: TestClient, reference: str, team: Team | None, scope: str = "read") -> Any:
    headers = {} if team is None else team.headers(scope)
    return client.websocket_connect(f"/api/v1/robots/{reference}/stream", headers=headers)


@pytest.mark.parametrize("by", ["name", "name@revision", "id"])
def test_each_answer_is_the_ik_answer(
    client: TestClient, team: Team, paper: dict[str, Any], by: str
) -> None:
    reference = {"name": "paper", "name@revision": "paper@1", "id": paper["id"]}[by]
    expected = []
    for message in MESSAGES:
        response = client.post(
            f"/api/v1/robots/{reference}/ik", json=message, headers=team.headers("read")
        )
        assert response.status_code == 200, response.text
        expected.append(response.text)
    with _stream(client, reference, team) as ws:
        for message in MESSAGES:  # all sent first: answered in order
            ws.send_text(json.dumps(message))
        answers = [ws.receive_text() for _ in MESSAGES]
    assert [json.loads(a) for a in answers] == [json.loads(e) for e in expected]
    assert answers == expected  # byte for byte: one serialisation


def test_a_bad_message_gets_a_problem_and_the_stream_goes_on(
    make_client: Callable[..., TestClient], team: Team
) -> None:
    client = make_client(max_poses=3)
    assert client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).is_success
    with _stream(client, "paper", team) as ws:
        cases: list[tuple[str, int, str | None]] = [
            ('{"poses": [[0, 0, 1]', 400, "body"),
            ('{"posse": [[0, 0, 1]]}', 422, "poses"),
            ('{"poses": [[0, 0, NaN]]}', 422, "poses[0][2]"),
            ('{"poses": [[0, 0, 1]], "statics": "loose"}', 422, "statics"),
            ("[[0, 0, 1]]", 422, "body"),
            ('{"poses": [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1]]}', 413, None),
            ('{"poses": [[0, 0, 1]], "surrogate": "no-such-model"}', 404, None),
        ]
        for text, status, field in cases:
            ws.send_text(text)
            problem = json.loads(ws.receive_text())
            assert problem["status"] == status, problem
            assert problem["type"].startswith("/problems/") and problem["detail"]
            if field is not None:
                assert field in [error["field"] for error in problem["errors"]], problem
            ws.send_text('{"poses": [[0.5, 0.2, 1.0]]}')  # the stream goes on
            assert json.loads(ws.receive_text())["status"] == ["ok"]


@pytest.mark.parametrize(
    ("reference", "scope", "status"),
    [("paper", None, 401), ("paper", "bad", 401), ("no-such-robot", "read", 404)],
)
def test_refused_before_the_handshake(
    client: TestClient,
    team: Team,
    paper: dict[str, Any],
    reference: str,
    scope: str | None,
    status: int,
) -> None:
    headers = {}
    if scope == "read":
        headers = team.headers("read")
    elif scope == "bad":
        headers = {"Authorization": "Bearer cdpr_not-a-token"}
    with pytest.raises(WebSocketDenialResponse) as refused:
        with client.websocket_connect(f"/api/v1/robots/{reference}/stream", headers=headers):
            pass
    assert refused.value.status_code == status
    assert refused.value.headers["content-type"].startswith("application/problem+json")
    assert refused.value.json()["status"] == status


def test_an_idle_stream_is_closed(make_client: Callable[..., TestClient], team: Team) -> None:
    client = make_client(stream_idle_seconds=0.3)
    assert client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).is_success
    with _stream(client, "paper", team) as ws:
        ws.send_text('{"poses": [[0.5, 0.2, 1.0]]}')
        assert json.loads(ws.receive_text())["status"] == ["ok"]
        started = time.monotonic()
        with pytest.raises(WebSocketDisconnect) as closed:
            ws.receive_text()
    assert closed.value.code == 1000 and closed.value.reason == "idle"
    assert 0.2 < time.monotonic() - started < 5
