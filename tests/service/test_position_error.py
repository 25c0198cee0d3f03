"""Positioning error over HTTP: trajectory evaluation and batches (`position_error`), and the
workspace map (`quantity=position_error`), equal to the core's; bad combinations are 422s."""

from __future__ import annotations

import csv
import io
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.positioning import workspace_map
from cdpr.trajectory import ellipse, evaluate
from service.db.engine import Database
from service.kit.security import Principal
from tests.service.conftest import JobQueue, Team, assert_problem
from tests.service.test_surrogates import fitted, register

EVALUATE = "/api/v1/robots/{}/trajectories/evaluate"
ELLIPSE = {"type": "ellipse", "nodes": 24}


@pytest.fixture
def paper_id(client: TestClient, team: Team) -> str:
    response = client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    return str(response.json()["id"])


def _array(column: list[Any]) -> np.ndarray:
    return np.array(
        [
            [np.nan if v is None else v for v in row]
            if isinstance(row, list)
            else (np.nan if row is None else row)
            for row in column
        ],
        dtype=float,
    )


def test_evaluation_reports_each_models_error_as_the_core(
    client: TestClient, team: Team, paper_id: str
) -> None:
    models = ["straight", "decoupled", "coupled"]
    response = client.post(
        EVALUATE.format(paper_id),
        json={"path": ELLIPSE, "position_error": models},
        headers=team.headers("read"),
    )
    assert response.status_code == 200, response.text
    data = response.json()
    with np.errstate(all="ignore"):
        expected = evaluate(presets.paper(), ellipse(nodes=24), position_error=models)
    assert list(data["position_error"]) == models
    for model in models:
        column = data["position_error"][model]
        assert_allclose(
            _array(column["position_error"]),
            expected.position_error[model],
            rtol=0,
            atol=0,
            equal_nan=True,
        )
        assert_allclose(
            _array(column["offset"]),
            expected.position_offset[model],
            rtol=0,
            atol=0,
            equal_nan=True,
        )
        assert column["status"] == expected.positioning.status[model].tolist()  # type: ignore[union-attr]
    summary = data["summary"]["position_error"]
    assert summary == expected.summary["position_error"]
    # Straight cables put the effector millimetres off; the exact model nowhere.
    assert summary["straight"]["max"] > 1e-3 > 1e-6 > summary["coupled"]["max"]
    assert summary["decoupled"]["rmse"] > 0
    # Without the parameter nothing changes.
    plain = client.post(
        EVALUATE.format(paper_id), json={"path": ELLIPSE}, headers=team.headers("read")
    ).json()
    assert "position_error" not in plain and "position_error" not in plain["summary"]


def test_position_error_plot(client: TestClient, team: Team, paper_id: str) -> None:
    url = EVALUATE.format(paper_id)
    image = client.post(
        url,
        params={"format": "png", "plot": "position_error"},
        json={"path": ELLIPSE, "position_error": ["straight"]},
        headers=team.headers("read"),
    )
    assert image.status_code == 200, image.text
    assert image.content.startswith(b"\x89PNG\r\n\x1a\n")
    assert_problem(
        client.post(
            url,
            params={"format": "png", "plot": "position_error"},
            json={"path": ELLIPSE},
            headers=team.headers("read"),
        ),
        422,
        field="plot",
    )


@pytest.mark.parametrize(
    ("models", "field"),
    [
        (["surrogate"], "position_error"),
        (["straight", "straight"], "position_error"),
        (["rubber"], "position_error[0]"),
        ("straight", "position_error"),
    ],
)
def test_bad_models_are_422(
    client: TestClient, team: Team, paper_id: str, models: Any, field: str
) -> None:
    response = client.post(
        EVALUATE.format(paper_id),
        json={"path": ELLIPSE, "position_error": models},
        headers=team.headers("read"),
    )
    assert_problem(response, 422, field=field)
    batch = client.post(
        f"/api/v1/robots/{paper_id}/trajectories/batches",
        json={"paths": [{"path": ELLIPSE}], "position_error": models},
        headers=team.headers("write"),
    )
    assert_problem(batch, 422, field=field)


@pytest.fixture
def surrogate(client: TestClient, team: Team, database: Database, paper_id: str) -> str:
    from service.db.tables import RobotRevision

    with database.read_session() as session:
        row = session.get(RobotRevision, paper_id)
        assert row is not None
        principal = Principal(
            team_id=row.team_id, team_name=team.name, scope="read", key_id=paper_id
        )
    return f"sag/{register(database, principal, seed=3)}"


def test_surrogate_positioning_error(
    client: TestClient, team: Team, paper_id: str, surrogate: str
) -> None:
    response = client.post(
        EVALUATE.format(paper_id),
        json={
            "path": ELLIPSE,
            "surrogate": surrogate,
            "position_error": ["surrogate", "decoupled"],
        },
        headers=team.headers("read"),
    )
    assert response.status_code == 200, response.text
    data = response.json()
    with np.errstate(all="ignore"):
        expected = evaluate(
            presets.paper(),
            ellipse(nodes=24),
            surrogate=fitted(3),
            position_error=("surrogate", "decoupled"),
        )
    assert_allclose(
        _array(data["position_error"]["surrogate"]["position_error"]),
        expected.position_error["surrogate"],
        rtol=1e-9,
        atol=1e-12,
        equal_nan=True,
    )


def test_batch_reports_position_error_in_summary_csv_and_json(
    client: TestClient, team: Team, paper_id: str, job_queue: JobQueue
) -> None:
    body = {"paths": [{"name": "e", "path": ELLIPSE}], "position_error": ["straight"]}
    job_id = client.post(
        f"/api/v1/robots/{paper_id}/trajectories/batches", json=body, headers=team.headers("write")
    ).json()["job_id"]
    assert job_queue.run() == {job_id: "succeeded"}
    result = client.get(f"/api/v1/jobs/{job_id}", headers=team.headers("read")).json()["result"]
    single = client.post(
        EVALUATE.format(paper_id),
        json={"path": ELLIPSE, "position_error": ["straight"]},
        headers=team.headers("read"),
    ).json()
    assert (
        result["summaries"][0]["summary"]["position_error"] == single["summary"]["position_error"]
    )
    text = client.get(result["artifacts"]["results.csv"], headers=team.headers("read")).text
    rows = list(csv.DictReader(io.StringIO(text)))
    column = np.array(
        [
            float(row["position_error_straight"]) if row["position_error_straight"] else np.nan
            for row in rows
        ]
    )
    assert_allclose(
        column,
        _array(single["position_error"]["straight"]["position_error"]),
        rtol=1e-15,
        equal_nan=True,
    )
    as_json = client.get(result["artifacts"]["results.json"], headers=team.headers("read"))
    assert as_json.json()["paths"][0]["position_error"] == single["position_error"]


def test_workspace_map_of_position_error(
    client: TestClient, team: Team, paper_id: str, surrogate: str
) -> None:
    url = f"/api/v1/robots/{paper_id}/workspace"
    grid = {"nx": 5, "ny": 4, "nz": 3}
    response = client.get(
        url,
        params={**grid, "quantity": "position_error", "model": "straight"},
        headers=team.headers("read"),
    )
    assert response.status_code == 200, response.text
    data = response.json()
    with np.errstate(all="ignore"):
        expected = workspace_map(presets.paper(), ("straight",), shape=(5, 4, 3))
    assert data["points"] == expected.points.tolist()
    assert data["feasible"] == expected.feasible.tolist()
    assert_allclose(
        _array(data["position_error"]),
        expected.result.error["straight"],
        rtol=0,
        atol=0,
        equal_nan=True,
    )
    assert data["summary"] == expected.summary()["straight"]
    assert data["summary"]["max"] > 1e-3 and data["model"] == "straight"
    image = client.get(
        url,
        params={
            **grid,
            "quantity": "position_error",
            "format": "png",
            "model": "decoupled",
            "z": 1.0,
        },
        headers=team.headers("read"),
    )
    assert image.status_code == 200 and image.content.startswith(b"\x89PNG\r\n\x1a\n")
    assert_problem(
        client.get(
            url,
            params={"quantity": "position_error", "model": "surrogate"},
            headers=team.headers("read"),
        ),
        422,
        field="surrogate",
    )
    assert_problem(
        client.get(url, params={"quantity": "colour"}, headers=team.headers("read")),
        422,
        field="quantity",
    )
    with_surrogate = client.get(
        url,
        params={**grid, "quantity": "position_error", "model": "surrogate", "surrogate": surrogate},
        headers=team.headers("read"),
    )
    assert with_surrogate.status_code == 200, with_surrogate.text
    assert with_surrogate.json()["summary"]["nodes"] == sum(expected.feasible)
    # The default quantity is unchanged.
    plain = client.get(url, params=grid, headers=team.headers("read")).json()
    assert "position_error" not in plain
