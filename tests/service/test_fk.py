"""POST /robots/{id}/fk: a round trip with `ik`, answers equal the core's, bad lengths are 422s
naming the set, scopes, `fields`, limits and micro-batching."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

import httpx
import numpy as np
import pytest
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.forward import forward_kinematics
from service.kinematics.forward_schemas import FKRequest
from tests.service.conftest import Team, assert_problem

POSES = [[0.0, 0.0, 1.0], [2.0, -1.0, 1.5], [-1.5, 2.0, 2.5], [1.0, 1.0, 0.5]]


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


def _coupled_lengths(client: TestClient, team: Team, robot_id: str) -> list[list[float]]:
    response = client.post(
        f"/api/v1/robots/{robot_id}/ik",
        json={"poses": POSES, "statics": "coupled"},
        headers=team.headers("read"),
    )
    assert response.status_code == 200, response.text
    answer = response.json()
    assert answer["status"] == ["ok"] * len(POSES)
    return list(answer["cable_length"])


def test_round_trip_with_coupled_ik(client: TestClient, team: Team, paper_id: str) -> None:
    ik = client.post(
        f"/api/v1/robots/{paper_id}/ik",
        json={"poses": POSES, "statics": "coupled"},
        headers=team.headers("read"),
    ).json()
    response = client.post(
        f"/api/v1/robots/{paper_id}/fk",
        json={"cable_lengths": ik["cable_length"]},
        headers=team.headers("read"),
    )
    assert response.status_code == 200, response.text
    answer = response.json()
    assert answer["status"] == ["ok"] * len(POSES)
    assert answer["n_poses"] == len(POSES) and answer["robot_id"] == paper_id
    assert answer["cable_model"] == "catenary"
    assert_allclose(_array(answer["poses"]), POSES, rtol=0, atol=1e-6)
    for name in ("tension_anchor", "tension_effector", "horizontal_tension", "vertical_force"):
        assert_allclose(_array(answer[name]), _array(ik[name]), rtol=1e-6, atol=1e-6, err_msg=name)
    assert_allclose(_array(answer["cable_length"]), _array(ik["cable_length"]), rtol=0, atol=0)
    assert max(answer["residual_force"]) < 1e-6
    assert answer["within_limits"] == ik["tensions_within_limits"]


@pytest.mark.parametrize("cable_model", ["catenary", "straight"])
def test_answers_equal_the_core(
    client: TestClient, team: Team, paper_id: str, cable_model: str
) -> None:
    lengths = [*_coupled_lengths(client, team, paper_id), [0.5, 0.5, 0.5, 0.5]]
    starts = [*POSES, [0.0, 0.0, 1.0]]
    response = client.post(
        f"/api/v1/robots/{paper_id}/fk",
        json={"cable_lengths": lengths, "initial_poses": starts, "cable_model": cable_model},
        headers=team.headers("read"),
    )
    assert response.status_code == 200, response.text
    answer = response.json()
    with np.errstate(all="ignore"):
        expected = forward_kinematics(
            presets.paper(),
            np.array(lengths),
            cable_model=cable_model,
            initial_poses=np.array(starts),
        )
    assert answer["status"] == expected.status.tolist()
    assert answer["status"][-1] != "ok"  # half-metre cables meet nowhere
    for name in (
        "poses",
        "chord_length",
        "sag_length",
        "length_residual",
        "tension_anchor",
        "tension_effector",
        "residual_force",
    ):
        assert_allclose(
            _array(answer[name]),
            getattr(expected, name),
            rtol=0,
            atol=0,
            equal_nan=True,
            err_msg=name,
        )
    assert answer["within_limits"][-1] is None
    assert answer["within_limits"][:-1] == expected.within_limits[:-1].tolist()


def test_fields_select_columns(client: TestClient, team: Team, paper_id: str) -> None:
    lengths = _coupled_lengths(client, team, paper_id)
    response = client.post(
        f"/api/v1/robots/{paper_id}/fk",
        json={"cable_lengths": lengths, "fields": ["poses", "within_limits"]},
        headers=team.headers("read"),
    )
    assert response.status_code == 200, response.text
    answer = response.json()
    assert set(answer) == {
        "robot_id",
        "n_poses",
        "cable_model",
        "status",
        "reason",
        "hints",
        "poses",
        "within_limits",
    }
    bad = client.post(
        f"/api/v1/robots/{paper_id}/fk",
        json={"cable_lengths": lengths, "fields": ["colour"]},
        headers=team.headers("read"),
    )
    assert_problem(bad, 422, field="fields[0]")


@pytest.mark.parametrize(
    ("lengths", "field"),
    [
        ([[6.4, 6.4, 6.4, 6.4], [6.4, 6.4, 6.4]], "cable_lengths[1]"),
        ([[6.4, 6.4, 6.4, 6.4, 6.4]], "cable_lengths[0]"),
        ([[6.4, 6.4, 6.4, 6.4], [6.4, -1.0, 6.4, 6.4]], "cable_lengths[1][1]"),
        ([[6.4, 6.4, 0.0, 6.4]], "cable_lengths[0][2]"),
        ([[6.4, 6.4, 6.4, "x"]], "cable_lengths[0][3]"),
        ([[6.4, 6.4, 6.4, 1e300]], "cable_lengths[0][3]"),
        ([], "cable_lengths"),
    ],
)
def test_bad_lengths_are_422_naming_the_set(
    client: TestClient, team: Team, paper_id: str, lengths: list[Any], field: str
) -> None:
    response = client.post(
        f"/api/v1/robots/{paper_id}/fk",
        json={"cable_lengths": lengths},
        headers=team.headers("read"),
    )
    assert_problem(response, 422, field=field)


@pytest.mark.parametrize("text", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_length_is_422(client: TestClient, team: Team, paper_id: str, text: str) -> None:
    raw = f'{{"cable_lengths": [[6.4, 6.4, 6.4, 6.4], [6.4, 6.4, {text}, 6.4]]}}'
    response = client.post(
        f"/api/v1/robots/{paper_id}/fk",
        content=raw,
        headers={**team.headers("read"), "content-type": "application/json"},
    )
    assert_problem(response, 422, field="cable_lengths[1][2]")


@pytest.mark.parametrize(
    ("starts", "field"),
    [
        ([[0.0, 0.0]], "initial_poses[0]"),
        ([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]], "initial_poses"),
        ([[0.0, 1e9, 1.0]], "initial_poses[0][1]"),
    ],
)
def test_bad_initial_poses_are_422(
    client: TestClient, team: Team, paper_id: str, starts: list[Any], field: str
) -> None:
    response = client.post(
        f"/api/v1/robots/{paper_id}/fk",
        json={"cable_lengths": [[6.4] * 4], "initial_poses": starts},
        headers=team.headers("read"),
    )
    assert_problem(response, 422, field=field)


def test_unknown_cable_model_is_422(client: TestClient, team: Team, paper_id: str) -> None:
    response = client.post(
        f"/api/v1/robots/{paper_id}/fk",
        json={"cable_lengths": [[6.4] * 4], "cable_model": "rubber"},
        headers=team.headers("read"),
    )
    assert_problem(response, 422, field="cable_model")


def test_scopes(
    client: TestClient, team: Team, paper_id: str, make_team: Callable[[], Team]
) -> None:
    url = f"/api/v1/robots/{paper_id}/fk"
    body = {"cable_lengths": [[6.4] * 4]}
    assert_problem(client.post(url, json=body), 401)
    assert_problem(client.post(url, json=body, headers={"Authorization": "Bearer nope"}), 401)
    for scope in ("read", "write", "admin"):
        assert client.post(url, json=body, headers=team.headers(scope)).status_code == 200
    assert_problem(client.post(url, json=body, headers=make_team().headers("read")), 404)


def test_too_many_sets_is_413(make_client: Callable[..., TestClient], team: Team) -> None:
    client = make_client(max_poses=3)
    robot_id = client.post("/api/v1/robots/presets/paper", headers=team.headers()).json()["id"]
    problem = assert_problem(
        client.post(
            f"/api/v1/robots/{robot_id}/fk",
            json={"cable_lengths": [[6.4] * 4] * 4},
            headers=team.headers(),
        ),
        413,
    )
    assert "3" in problem["detail"]


def test_every_example_of_the_schema_works(client: TestClient, team: Team, paper_id: str) -> None:
    extra: Any = FKRequest.model_config["json_schema_extra"]
    examples: list[dict[str, Any]] = extra["examples"]
    assert examples
    for example in examples:
        response = client.post(
            f"/api/v1/robots/{paper_id}/fk", json=example, headers=team.headers("read")
        )
        assert response.status_code == 200, response.text
        assert response.json()["status"] == ["ok"] * len(example["cable_lengths"])
    schema = client.get("/openapi.json").json()
    operation = schema["paths"]["/api/v1/robots/{robot_id}/fk"]["post"]
    assert operation["summary"] and operation["description"]


def test_large_request_runs_off_the_loop_and_equals_the_small_ones(
    client: TestClient, team: Team, paper_id: str
) -> None:
    lengths = _coupled_lengths(client, team, paper_id) * 25  # 100 sets: the thread-pool path
    url = f"/api/v1/robots/{paper_id}/fk"
    big = client.post(
        url, json={"cable_lengths": lengths, "fields": ["poses"]}, headers=team.headers("read")
    ).json()
    small = client.post(
        url, json={"cable_lengths": lengths[:4], "fields": ["poses"]}, headers=team.headers("read")
    ).json()
    assert big["status"] == ["ok"] * 100
    assert_allclose(_array(big["poses"])[:4], _array(small["poses"]), rtol=0, atol=1e-12)


def test_concurrent_requests_share_core_calls_and_get_their_own_rows(
    client: TestClient, team: Team, paper_id: str
) -> None:
    lengths = _coupled_lengths(client, team, paper_id)
    app = client.app
    batcher = app.state.fk_batcher  # type: ignore[attr-defined]
    url = f"/api/v1/robots/{paper_id}/fk"

    async def burst() -> list[httpx.Response]:
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://test") as http:
            bodies: list[dict[str, Any]] = [{"cable_lengths": [row]} for row in lengths]
            bodies[1]["initial_poses"] = [POSES[1]]  # a warm start in the same batch
            return list(
                await asyncio.gather(
                    *(http.post(url, json=body, headers=team.headers("read")) for body in bodies)
                )
            )

    before = batcher.calls
    responses = asyncio.run(burst())
    assert batcher.calls - before < len(lengths)
    for response, pose in zip(responses, POSES, strict=True):
        assert response.status_code == 200, response.text
        assert_allclose(response.json()["poses"][0], pose, rtol=0, atol=1e-6)


def test_round_trip_on_the_elastic_robot(client: TestClient, team: Team) -> None:
    robot_id = client.post(
        "/api/v1/robots/presets/paper-elastic", headers=team.headers("write")
    ).json()["id"]
    ik = client.post(
        f"/api/v1/robots/{robot_id}/ik",
        json={"poses": POSES, "statics": "coupled"},
        headers=team.headers("read"),
    ).json()
    assert ik["status"] == ["ok"] * len(POSES)
    answer = client.post(
        f"/api/v1/robots/{robot_id}/fk",
        json={"cable_lengths": ik["cable_length"]},
        headers=team.headers("read"),
    ).json()
    assert answer["status"] == ["ok"] * len(POSES)
    assert_allclose(_array(answer["poses"]), POSES, rtol=0, atol=1e-6)
    assert_allclose(_array(answer["tension_effector"]), _array(ik["tension_effector"]), rtol=1e-6)


def test_unknown_field_is_422(client: TestClient, team: Team, paper_id: str) -> None:
    response = client.post(
        f"/api/v1/robots/{paper_id}/fk",
        json={"cable_lengths": [[6.4] * 4], "poses": [[0, 0, 1]]},
        headers=team.headers("read"),
    )
    assert_problem(response, 422, field="poses")
