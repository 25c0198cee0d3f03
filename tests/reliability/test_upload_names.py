"""Dataset uploads (issue 15, item 5 and the CSV digits of item 9): a multipart file name is
held to the rules of `?name=` (no control characters, C0 or C1, so no terminal escapes; valid
UTF-8; 1 to 128 characters), and a CSV number is ASCII."""

from __future__ import annotations

import uuid
from typing import Any

import pytest
from starlette.testclient import TestClient

from tests.service.conftest import Team, assert_problem

CSV = b"x,y,z,sag_1,sag_2,sag_3,sag_4\n" + b"".join(
    f"{0.1 * i},{-0.1 * i},{1 + 0.05 * i},0.01,0.011,0.012,0.013\n".encode() for i in range(6)
)


def multipart(filename: bytes, content: bytes = CSV) -> tuple[bytes, str]:
    """A multipart/form-data body with one `file` part whose file name is these raw bytes."""
    boundary = uuid.uuid4().hex
    body = (
        f"--{boundary}\r\n".encode()
        + b'Content-Disposition: form-data; name="file"; filename="'
        + filename
        + b'"\r\n'
        + b"Content-Type: text/csv\r\n\r\n"
        + content
        + f"\r\n--{boundary}--\r\n".encode()
    )
    return body, f"multipart/form-data; boundary={boundary}"


def send(client: TestClient, team: Team, filename: bytes, **params: Any) -> Any:
    body, content_type = multipart(filename)
    return client.post(
        "/api/v1/robots/paper/datasets/upload",
        content=body,
        params=params,
        headers={**team.headers("write"), "Content-Type": content_type},
    )


@pytest.fixture
def paper(client: TestClient, team: Team) -> None:
    assert (
        client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).status_code
        == 201
    )


def stored_names(client: TestClient, team: Team) -> list[str]:
    listed = client.get("/api/v1/datasets", headers=team.headers("read")).json()["items"]
    return [item["name"] for item in listed]


BAD_NAMES = {
    "NUL": b"a\x00b.csv",
    "terminal escape": b"\x1b[31mred\x1b[0m.csv",
    "C1 control (CSI) in UTF-8": "a\u009b31m.csv".encode(),
    "invalid UTF-8": b"mesures-\xff\xfe.csv",
    "too long": b"a" * 125 + b".csv",
}


@pytest.mark.usefixtures("paper")
@pytest.mark.parametrize("case", sorted(BAD_NAMES))
def test_a_file_name_that_breaks_the_name_rules_is_422(
    client: TestClient, team: Team, case: str
) -> None:
    assert_problem(send(client, team, BAD_NAMES[case]), 422, field="file")
    assert stored_names(client, team) == []


@pytest.mark.usefixtures("paper")
def test_a_utf8_file_name_is_kept_as_written(client: TestClient, team: Team) -> None:
    response = send(client, team, "mesures-été.csv".encode())
    assert response.status_code == 201, response.text
    assert response.json()["name"] == "mesures-été.csv"
    assert response.json()["spec"]["filename"] == "mesures-été.csv"


@pytest.mark.usefixtures("paper")
def test_a_bad_file_name_is_refused_even_with_a_name_given(client: TestClient, team: Team) -> None:
    assert_problem(send(client, team, b"a\x1b]0;owned\x07.csv", name="ok"), 422, field="file")


@pytest.mark.usefixtures("paper")
def test_name_refuses_c1_controls_too(client: TestClient, team: Team) -> None:
    response = client.post(
        "/api/v1/robots/paper/datasets/upload",
        content=CSV,
        params={"name": "a\u009bb"},
        headers={**team.headers("write"), "Content-Type": "text/csv"},
    )
    assert_problem(response, 422, field="name")


@pytest.mark.usefixtures("paper")
@pytest.mark.parametrize("digits", ["\uff11.5", "\u0661.5", "1.\u0665", "\U0001d7ce"])
def test_a_csv_number_must_be_ascii(client: TestClient, team: Team, digits: str) -> None:
    lines = CSV.decode().splitlines()
    lines[3] = lines[3].replace("0.01,", f"{digits},", 1)
    response = client.post(
        "/api/v1/robots/paper/datasets/upload",
        content=("\n".join(lines) + "\n").encode(),
        headers={**team.headers("write"), "Content-Type": "text/csv"},
    )
    body = assert_problem(response, 422)
    assert [error["line"] for error in body["errors"]] == [4], body
    assert "sag_1" in body["errors"][0]["message"], body
    assert stored_names(client, team) == []
