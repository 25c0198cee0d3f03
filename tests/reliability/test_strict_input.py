"""Smaller input holes of issue 15, item 9: numbers are JSON numbers (not `"1.5"`, not `true`),
JSON is UTF-8 without a byte-order mark, a JSON body needs its Content-Type (415), a large body
is validated off the event loop with the same 422, and messages show plain numbers (not
`np.float64(100.0)`). (The `.fis` rule index and the CSV digits are in test_model_files.py and
test_upload_names.py.)"""

from __future__ import annotations

import codecs
from typing import Any

import orjson
import pytest
from starlette.testclient import TestClient

from service.kit import routing
from service.kit.errors import plain_numbers
from tests.service.conftest import Team, assert_problem

IK = "/api/v1/robots/paper/ik"


@pytest.fixture
def paper(client: TestClient, team: Team) -> None:
    assert (
        client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).status_code
        == 201
    )


def post(
    client: TestClient, team: Team, content: bytes, content_type: str | None = "application/json"
) -> Any:
    headers = team.headers("read")
    if content_type is not None:
        headers["Content-Type"] = content_type
    return client.post(IK, content=content, headers=headers)


@pytest.mark.parametrize("value", ['"1.5"', "true", "false", "null", '"0"'])
def test_a_coordinate_must_be_a_json_number(
    client: TestClient, team: Team, paper: None, value: str
) -> None:
    response = post(client, team, f'{{"poses": [[{value}, 0, 1]]}}'.encode())
    assert_problem(response, 422, field="poses[0][0]")


def test_integers_are_numbers(client: TestClient, team: Team, paper: None) -> None:
    response = post(client, team, b'{"poses": [[0, 0, 1]]}')
    assert response.status_code == 200, response.text
    assert response.json()["status"] == ["ok"]


def test_strict_numbers_in_robot_bodies(
    client: TestClient, team: Team, robot_body: dict[str, Any]
) -> None:
    # A new list: the fixture's copy is shallow, and its inner lists are shared.
    robot_body["anchors"] = [["4", 4, 4], [-4, 4, 4], [-4, -4, 4], [4, -4, 4]]
    response = client.post("/api/v1/robots", json=robot_body, headers=team.headers("write"))
    assert_problem(response, 422, field="anchors[0][0]")


@pytest.mark.parametrize(
    "encoded",
    [
        codecs.BOM_UTF8 + b'{"poses": [[0, 0, 1]]}',
        '{"poses": [[0, 0, 1]]}'.encode("utf-16"),
        '{"poses": [[0, 0, 1]]}'.encode("utf-16-le"),
        '{"poses": [[0, 0, 1]]}'.encode("utf-32"),
    ],
    ids=["utf-8-bom", "utf-16", "utf-16-le", "utf-32"],
)
def test_json_must_be_utf8_without_a_bom(
    client: TestClient, team: Team, paper: None, encoded: bytes
) -> None:
    assert_problem(post(client, team, encoded), 400)


def test_json_without_a_content_type_is_415(client: TestClient, team: Team, paper: None) -> None:
    body = assert_problem(post(client, team, b'{"poses": [[0, 0, 1]]}', content_type=None), 415)
    assert "Content-Type" in body["detail"]


def test_a_large_body_is_validated_off_the_loop_with_the_same_errors(
    client: TestClient, team: Team, paper: None
) -> None:
    poses: list[Any] = [[0.1, 0.2, 1.0]] * 30_000
    poses[12_345] = [0.1, "0.2", 1.0]
    content = orjson.dumps({"poses": poses})
    assert len(content) > routing.OFF_LOOP_BYTES  # parsed in a thread, validated in slices
    body = assert_problem(post(client, team, content), 422, field="poses[12345][1]")
    assert [entry["field"] for entry in body["errors"]] == ["poses[12345][1]"]
    poses[12_345] = [0.1, 0.2, 1.0]
    ok = post(
        client,
        team,
        orjson.dumps({"poses": poses, "fields": ["cable_length"], "statics": "decoupled"}),
    )
    assert ok.status_code == 200, ok.text
    assert ok.json()["n_poses"] == 30_000
    wrong = post(client, team, orjson.dumps({"poses": poses, "statics": "exact"}))
    assert_problem(wrong, 422, field="statics")


def test_messages_show_plain_numbers(
    client: TestClient, team: Team, robot_body: dict[str, Any]
) -> None:
    robot_body["tension_limits"] = [100, 100]
    response = client.post("/api/v1/robots", json=robot_body, headers=team.headers("write"))
    body = assert_problem(response, 422, field="tension_limits")
    assert "np." not in response.text
    assert "100.0, 100.0" in body["detail"]
    assert plain_numbers("got np.float64(1e-05) and np.int64(3)") == "got 1e-05 and 3"
