"""Issue 23, items 6, 7 and 11 (storage side): text a backend cannot store (NUL) or that is
unsafe in CSV and terminals (control characters) is a 422 naming the field on both backends;
counts and seeds are JSON numbers, never `true`; a CSV upload is `text/csv`; the workspace PNG
of a robot without a box is the JSON form's 422."""

from __future__ import annotations

import copy
from typing import Any

import pytest
from starlette.testclient import TestClient

from tests.service.conftest import PAPER_BODY, Team, assert_problem


@pytest.fixture
def paper(client: TestClient, team: Team) -> str:
    response = client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    return str(response.json()["id"])


@pytest.mark.parametrize("name", ["a\x00b", "esc\x1b[2J", "line\nbreak", "c1\x9b"])
def test_a_batch_path_name_with_a_control_character_is_422(
    client: TestClient, team: Team, paper: str, name: str
) -> None:
    response = client.post(
        f"/api/v1/robots/{paper}/trajectories/batches",
        json={"paths": [{"name": name, "path": {"type": "ellipse", "nodes": 4}}]},
        headers=team.headers("write"),
    )
    assert_problem(response, 422, field="paths[0].name")


@pytest.mark.parametrize("cell", ["sag\x00_4", "sag\x1b_4"])
def test_a_csv_header_cell_with_a_control_character_is_422(
    client: TestClient, team: Team, paper: str, cell: str
) -> None:
    rows = "\n".join(f"0.{i},0.5,1.0,0.01,0.01,0.01,0.01" for i in range(3))
    response = client.post(
        f"/api/v1/robots/{paper}/datasets/upload",
        content=f"x,y,z,sag_1,sag_2,sag_3,{cell}\n{rows}\n".encode(),
        headers={"Content-Type": "text/csv", **team.headers("write")},
    )
    assert_problem(response, 422, field="header")


def test_a_csv_upload_must_be_text_csv(client: TestClient, team: Team, paper: str) -> None:
    rows = "\n".join(f"0.{i},0.5,1.0,0.01,0.01,0.01,0.01" for i in range(3))
    body = f"x,y,z,sag_1,sag_2,sag_3,sag_4\n{rows}\n".encode()
    url = f"/api/v1/robots/{paper}/datasets/upload"
    plain = client.post(
        url, content=body, headers={"Content-Type": "text/plain", **team.headers("write")}
    )
    assert_problem(plain, 415)
    csv = client.post(url, content=body, headers={"Content-Type": "text/csv", **team.headers()})
    assert csv.status_code == 201, csv.text


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"n_train": 10, "seed": True}, "seed"),
        ({"n_train": True}, "n_train"),
        ({"n_train": 10, "n_check": "2"}, "n_check"),
    ],
)
def test_counts_and_seeds_are_json_numbers(
    client: TestClient, team: Team, paper: str, body: dict[str, Any], field: str
) -> None:
    response = client.post(
        f"/api/v1/robots/{paper}/datasets", json=body, headers=team.headers("write")
    )
    assert_problem(response, 422, field=field)


def test_an_ellipse_node_count_is_a_json_number(client: TestClient, team: Team, paper: str) -> None:
    response = client.post(
        f"/api/v1/robots/{paper}/trajectories/evaluate",
        json={"path": {"type": "ellipse", "nodes": True}},
        headers=team.headers("read"),
    )
    assert_problem(response, 422, field="path.ellipse.nodes")


def test_the_workspace_png_of_a_robot_without_a_box_is_422(client: TestClient, team: Team) -> None:
    body = copy.deepcopy(PAPER_BODY)
    body["name"] = "boxless"
    body.pop("workspace_box")
    created = client.post("/api/v1/robots", json=body, headers=team.headers("write")).json()
    for fmt in ("json", "png"):
        response = client.get(
            f"/api/v1/robots/{created['id']}/workspace",
            params={"format": fmt, "nx": 3, "ny": 3, "nz": 2},
            headers=team.headers("read"),
        )
        assert_problem(response, 422, field="robot_id")
