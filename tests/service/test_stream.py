"""``WS /api/v1/robots/{robot_id}/stream``: each message answered as ``POST …/ik`` answers
it, in order; errors as messages; refusals before the handshake; the idle close."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from typing import Any

import httpx
import pytest
from starlette.testclient import TestClient, WebSocketDenialResponse
from starlette.websockets import WebSocketDisconnect
from websockets.exceptions import ConnectionClosed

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


@pytest.fixture
def served(
    make_settings: Callable[..., Any], database: Any, job_queue: Any
) -> Iterator[tuple[str, Any]]:
    """The app behind a real uvicorn on loopback (with serve's header-timeout guard, short),
    in a thread: (base URL, the uvicorn server)."""
    import socket
    import threading

    import uvicorn

    from service.app import create_app
    from service.kit.server import guarded_protocol

    app = create_app(make_settings(), database=database, enqueue=job_queue.enqueue)
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    config = uvicorn.Config(
        app, host="127.0.0.1", port=port, log_level="warning", http=guarded_protocol(0.3, 100)
    )
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 10
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.02)
    assert server.started
    try:
        yield f"http://127.0.0.1:{port}", server
    finally:
        server.should_exit = True
        thread.join(10)


def test_the_cli_client_and_the_server_closes_streams_on_shutdown(
    served: tuple[str, Any], team: Team
) -> None:
    from typer.testing import CliRunner
    from websockets.sync.client import connect

    from cdpr_cli import app as cli

    url, server = served
    token = team.tokens["write"]
    created = httpx.post(
        f"{url}/api/v1/robots/presets/paper", headers={"Authorization": f"Bearer {token}"}
    )
    assert created.status_code == 201, created.text
    expected = httpx.post(
        f"{url}/api/v1/robots/paper/ik",
        json={"poses": [[0.5, 0.2, 1.0], [4, 4, 4]], "fields": ["cable_length"]},
        headers={"Authorization": f"Bearer {token}"},
    ).json()
    lines = "# a comment\n0.5 0.2 1.0\n\n[[0.5, 0.2, 1.0], [4, 4, 4]]\n1 2\n"
    result = CliRunner().invoke(
        cli, ["stream", "--url", url, "--token", token], input=lines, catch_exceptions=False
    )
    assert result.exit_code == 1, result.output  # the bad line
    printed = result.stdout.splitlines()
    lengths = " ".join(repr(v) for v in expected["cable_length"][0])
    assert printed == [f"ok {lengths}", f"ok {lengths}", "invalid null null null null"]
    assert "line 5" in result.stderr and "three finite numbers" in result.stderr

    refused = CliRunner().invoke(cli, ["stream", "--url", url, "--token", "cdpr_nope"], input="")
    assert refused.exit_code == 1 and "HTTP 401" in refused.stderr

    with connect(
        f"{url.replace('http', 'ws')}/api/v1/robots/paper/stream",
        additional_headers={"Authorization": f"Bearer {token}"},
    ) as ws:
        time.sleep(0.6)  # past the server's header timeout: the stream stays open
        ws.send('{"poses": [[0.5, 0.2, 1.0]]}')
        assert json.loads(ws.recv())["status"] == ["ok"]
        server.should_exit = True
        with pytest.raises(ConnectionClosed) as closed:
            ws.recv(timeout=10)
    assert closed.value.rcvd is not None and closed.value.rcvd.code == 1012


def test_a_revoked_token_ends_the_stream(
    make_client: Callable[..., TestClient], database: Any, team: Team
) -> None:
    from service.keys import service as keys_service

    client = make_client(auth_cache_seconds=0)  # every message asks the database
    assert client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).is_success
    with database.write_session() as session:
        created = keys_service.create_key(session, team_name=team.name, scope="read")
    headers = {"Authorization": f"Bearer {created.token}"}
    with client.websocket_connect("/api/v1/robots/paper/stream", headers=headers) as ws:
        ws.send_text('{"poses": [[0.5, 0.2, 1.0]]}')
        assert json.loads(ws.receive_text())["status"] == ["ok"]
        assert keys_service.revoke_any_key(database, created.key.id)
        ws.send_text('{"poses": [[0.5, 0.2, 1.0]]}')
        assert json.loads(ws.receive_text())["status"] == 401
        with pytest.raises(WebSocketDisconnect) as closed:
            ws.receive_text()
    assert closed.value.code == 1008
