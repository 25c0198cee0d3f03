"""POST /robots/{id}/ik: answers equal the core's, bad input is a 4xx naming the field."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.statics import inverse_kinematics
from service.kinematics.deps import KINEMATICS
from service.kit.deps import SETTINGS
from tests.cdpr import test_linalg_failures as linalg_failures
from tests.service.conftest import Team, assert_problem

PER_CABLE = (
    "chord_length",
    "cable_length",
    "sag_length",
    "max_deflection",
    "horizontal_tension",
    "vertical_force",
    "tension_anchor",
    "tension_effector",
)
# Solvable poses, one outside the wrench-feasible workspace (near a corner, low), one on an anchor.
POSES = [[0.0, 0.0, 1.0], [2.8, 0.0, 1.0], [-1.5, 2.0, 2.5], [3.99, 3.99, 0.05], [4.0, 4.0, 4.0]]


@pytest.fixture
def paper_id(client: TestClient, team: Team) -> str:
    response = client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    return str(response.json()["id"])


def test_method_choices_are_the_cores_with_one_set_of_defaults() -> None:
    from typing import get_args

    from cdpr.options import CABLE_MODELS, STATICS, TENSION_METHODS, IKOptions
    from service.datasets.schemas import DatasetCreate
    from service.kinematics.ik.schemas import IKRequest
    from service.kit.schemas import CableModel, Statics, TensionMethod
    from service.robots.defaults import IKMethods
    from service.trajectories.schemas import TrajectoryBatchRequest, TrajectoryRequest
    from service.workspace.schemas import WorkspaceQuery

    assert set(get_args(CableModel)) == set(CABLE_MODELS)
    assert set(get_args(TensionMethod)) == set(TENSION_METHODS)
    assert set(get_args(Statics)) == set(STATICS)
    core = IKOptions()
    defaults = {
        "cable_model": core.cable_model,
        "tension_method": core.tension_method,
        "statics": core.statics,
    }
    assert defaults == {"cable_model": "catenary", "tension_method": "lp", "statics": "decoupled"}
    assert IKMethods().model_dump() == defaults
    for request in (IKRequest, TrajectoryRequest, TrajectoryBatchRequest, DatasetCreate):
        assert issubclass(request, IKMethods), request
        fields = request.model_fields
        assert {
            name: fields[name].get_default(call_default_factory=True) for name in defaults
        } == defaults
    # The workspace route keeps its straight-cable default (docs/api.md).
    assert issubclass(WorkspaceQuery, IKMethods)
    assert WorkspaceQuery().model_dump(include=set(defaults)) == {
        **defaults,
        "cable_model": "straight",
    }


def _as_array(column: list[Any]) -> np.ndarray:
    return np.array(
        [
            [np.nan if v is None else v for v in row]
            if isinstance(row, list)
            else (np.nan if row is None else row)
            for row in column
        ],
        dtype=float,
    )


@pytest.mark.parametrize(
    ("cable_model", "tension_method", "statics"),
    list(
        itertools.product(
            ("straight", "catenary"), ("lp", "min_norm", "closed_form"), ("decoupled", "coupled")
        )
    ),
)
def test_answers_equal_the_core(
    client: TestClient,
    team: Team,
    paper_id: str,
    cable_model: str,
    tension_method: str,
    statics: str,
) -> None:
    body = {
        "poses": POSES,
        "cable_model": cable_model,
        "tension_method": tension_method,
        "statics": statics,
    }
    response = client.post(f"/api/v1/robots/{paper_id}/ik", json=body, headers=team.headers("read"))
    assert response.status_code == 200, response.text
    answer = response.json()
    with np.errstate(all="ignore"):  # as the service calls the core
        expected = inverse_kinematics(
            presets.paper(),
            np.array(POSES),
            cable_model=cable_model,
            tension_method=tension_method,
            statics=statics,
        )
    assert answer["status"] == list(expected.status)
    assert answer["n_poses"] == len(POSES) and answer["robot_id"] == paper_id
    for name in PER_CABLE:
        assert_allclose(
            _as_array(answer[name]),
            getattr(expected, name),
            rtol=0,
            atol=0,
            equal_nan=True,
            err_msg=name,
        )
    assert_allclose(
        _as_array(answer["residual_force"]), expected.residual_force, rtol=0, atol=0, equal_nan=True
    )
    # Unsolvable rows are nulls, not errors.
    for index, status in enumerate(answer["status"]):
        if status != "ok":
            assert all(value is None for value in answer["cable_length"][index])


def test_defaults_and_reference_by_name(client: TestClient, team: Team, paper_id: str) -> None:
    response = client.post(
        "/api/v1/robots/paper/ik", json={"poses": [[0, 0, 1]]}, headers=team.headers("read")
    )
    assert response.status_code == 200, response.text
    answer = response.json()
    assert (answer["cable_model"], answer["tension_method"], answer["statics"]) == (
        "catenary",
        "lp",
        "decoupled",
    )
    assert answer["robot_id"] == paper_id and answer["status"] == ["ok"]
    assert all(sag > 0 for sag in answer["sag_length"][0])


def test_elastic_robot_over_http(client: TestClient, team: Team) -> None:
    created = client.post("/api/v1/robots/presets/paper-elastic", headers=team.headers("write"))
    robot_id = created.json()["id"]
    response = client.post(
        f"/api/v1/robots/{robot_id}/ik", json={"poses": POSES[:3]}, headers=team.headers("read")
    )
    expected = inverse_kinematics(presets.paper_elastic(), np.array(POSES[:3]))
    assert_allclose(
        _as_array(response.json()["cable_length"]), expected.cable_length, rtol=0, atol=0
    )


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"poses": []}, "poses"),
        ({"poses": [[0, 0]]}, "poses[0]"),
        ({"poses": [[0, 0, 1, 2]]}, "poses[0]"),
        ({"poses": [0, 0, 1]}, "poses[0]"),
        ({"poses": [[0, 0, "up"]]}, "poses[0][2]"),
        ({"poses": [[0, 0, 1e300]]}, "poses[0][2]"),
        ({"poses": [[0, 0, 1]], "tension_method": "simplex"}, "tension_method"),
        ({"poses": [[0, 0, 1]], "cable_model": "parabola"}, "cable_model"),
        ({"poses": [[0, 0, 1]], "statics": "exact"}, "statics"),
        ({"poses": [[0, 0, 1]], "surrogate": "no version"}, "surrogate"),
        ({"poses": [[0, 0, 1]], "units": "mm"}, "units"),
        ({}, "poses"),
    ],
)
def test_bad_requests_are_422_naming_the_field(
    client: TestClient, team: Team, paper_id: str, body: dict[str, Any], field: str
) -> None:
    response = client.post(f"/api/v1/robots/{paper_id}/ik", json=body, headers=team.headers("read"))
    assert_problem(response, 422, field=field)


def test_nan_pose_is_422(client: TestClient, team: Team, paper_id: str) -> None:
    response = client.post(
        f"/api/v1/robots/{paper_id}/ik",
        content=b'{"poses": [[0, NaN, 1]]}',
        headers={**team.headers("read"), "Content-Type": "application/json"},
    )
    assert_problem(response, 422, field="poses[0][1]")


def test_unknown_surrogate_is_404_naming_the_field(
    client: TestClient, team: Team, paper_id: str
) -> None:
    response = client.post(
        f"/api/v1/robots/{paper_id}/ik",
        json={"poses": [[0, 0, 1]], "surrogate": "sag@production"},
        headers=team.headers("read"),
    )
    assert_problem(response, 404, field="surrogate")


def test_unknown_robot_is_404(client: TestClient, team: Team) -> None:
    response = client.post(
        "/api/v1/robots/12345678-1234-1234-1234-123456789abc/ik",
        json={"poses": [[0, 0, 1]]},
        headers=team.headers("read"),
    )
    assert_problem(response, 404)


def test_too_many_poses_is_413(make_client: Callable[..., TestClient], team: Team) -> None:
    client = make_client(max_poses=10)
    robot_id = client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()[
        "id"
    ]
    ok = client.post(
        f"/api/v1/robots/{robot_id}/ik",
        json={"poses": [[0, 0, 1]] * 10},
        headers=team.headers("read"),
    )
    assert ok.status_code == 200
    problem = assert_problem(
        client.post(
            f"/api/v1/robots/{robot_id}/ik",
            json={"poses": [[0, 0, 1]] * 11},
            headers=team.headers("read"),
        ),
        413,
    )
    assert "10" in problem["detail"]


def test_poses_times_cables_limit_is_413(
    make_client: Callable[..., TestClient], team: Team
) -> None:
    client = make_client(max_pose_cables=40)
    robot_id = client.post("/api/v1/robots/presets/paper", headers=team.headers("write")).json()[
        "id"
    ]
    url = f"/api/v1/robots/{robot_id}/ik"
    assert (
        client.post(url, json={"poses": [[0, 0, 1]] * 10}, headers=team.headers()).status_code
        == 200
    )
    problem = assert_problem(
        client.post(url, json={"poses": [[0, 0, 1]] * 11}, headers=team.headers()), 413
    )
    assert "CDPR_MAX_POSE_CABLES" in problem["detail"]


def test_default_limit_is_200000_poses(client: TestClient, team: Team, paper_id: str) -> None:
    assert SETTINGS.of(client.app).max_poses == 200_000
    text = b'{"poses": [' + b",".join([b"[0,0,1]"] * 200_001) + b"]}"
    response = client.post(
        f"/api/v1/robots/{paper_id}/ik",
        content=text,
        headers={**team.headers("read"), "Content-Type": "application/json"},
    )
    assert_problem(response, 413)


def test_body_over_the_byte_limit_is_413(
    make_client: Callable[..., TestClient], team: Team
) -> None:
    client = make_client(max_body_bytes=2048)
    response = client.post(
        "/api/v1/robots/paper/ik", json={"poses": [[0, 0, 1]] * 400}, headers=team.headers("read")
    )
    assert_problem(response, 413)


def test_large_batch_round_trip(client: TestClient, team: Team, paper_id: str) -> None:
    rng = np.random.default_rng(7)
    poses = rng.uniform([-3.5, -3.5, 0.2], [3.5, 3.5, 3.0], size=(5000, 3))
    response = client.post(
        f"/api/v1/robots/{paper_id}/ik",
        json={"poses": poses.tolist()},
        headers=team.headers("read"),
    )
    assert response.status_code == 200
    expected = inverse_kinematics(presets.paper(), poses)
    assert_allclose(
        _as_array(response.json()["cable_length"]),
        expected.cable_length,
        rtol=0,
        atol=0,
        equal_nan=True,
    )


def test_fields_selects_columns(client: TestClient, team: Team, paper_id: str) -> None:
    response = client.post(
        f"/api/v1/robots/{paper_id}/ik",
        json={"poses": POSES[:2], "fields": ["cable_length", "sag_length"]},
        headers=team.headers("read"),
    )
    assert response.status_code == 200, response.text
    answer = response.json()
    assert set(answer) == {
        "robot_id",
        "n_poses",
        "cable_model",
        "tension_method",
        "statics",
        "status",
        "reason",
        "hints",
        "cable_length",
        "sag_length",
    }
    bad = client.post(
        f"/api/v1/robots/{paper_id}/ik",
        json={"poses": POSES[:2], "fields": ["colour"]},
        headers=team.headers(),
    )
    assert_problem(bad, 422, field="fields[0]")


def test_chunked_body_over_the_byte_limit_is_413(
    make_client: Callable[..., TestClient], team: Team
) -> None:
    client = make_client(max_body_bytes=2048)

    def chunks() -> Any:
        yield b'{"poses": ['
        for _ in range(400):
            yield b"[0, 0, 1],"
        yield b"[0, 0, 1]]}"

    response = client.post(
        "/api/v1/robots/paper/ik",
        content=chunks(),
        headers={**team.headers("read"), "Content-Type": "application/json"},
    )
    assert_problem(response, 413)


def test_concurrent_small_requests_share_core_calls_and_get_their_own_rows(
    client: TestClient, team: Team, paper_id: str
) -> None:
    import asyncio

    import httpx

    app = client.app
    batcher = KINEMATICS.of(app).ik_batcher
    robot = presets.paper()
    rng = np.random.default_rng(5)
    bodies: list[dict[str, Any]] = []
    for k in range(24):
        poses = rng.uniform([-3, -3, 0.3], [3, 3, 2.8], size=(1 + k % 3, 3)).tolist()
        method = ("lp", "min_norm")[k % 2]
        bodies.append({"poses": poses, "tension_method": method})
    bodies.append({"poses": [[4.0, 4.0, 4.0], [0.0, 0.0, 1.0]], "tension_method": "lp"})
    bodies.append({"poses": [[1.0, 2.0]], "tension_method": "lp"})

    async def run() -> list[httpx.Response]:
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://test") as http:
            return await asyncio.gather(
                *[
                    http.post(
                        f"/api/v1/robots/{paper_id}/ik", json=body, headers=team.headers("read")
                    )
                    for body in bodies
                ]
            )

    calls_before = batcher.calls
    responses = asyncio.run(run())
    calls = batcher.calls - calls_before
    for body, response in zip(bodies[:-1], responses[:-1], strict=True):
        assert response.status_code == 200, response.text
        data = response.json()
        expected = inverse_kinematics(
            robot, np.array(body["poses"]), tension_method=body["tension_method"]
        )
        assert data["tension_method"] == body["tension_method"]
        assert data["n_poses"] == len(body["poses"])
        assert data["status"] == expected.status.tolist()
        assert_allclose(_as_array(data["cable_length"]), expected.cable_length, rtol=0, atol=0)
        assert_allclose(
            _as_array(data["tension_effector"]), expected.tension_effector, rtol=0, atol=0
        )
    # a pose on an anchor is a status in its row; a malformed pose is refused at the edge,
    # alone, without failing its neighbours
    assert responses[-2].json()["status"] == ["invalid", "ok"]
    assert_problem(responses[-1], 422, field="poses[0]")
    # the 24 requests (two method groups) took fewer core calls than requests
    assert 2 <= calls < 24


def test_coupled_pose_whose_svd_fails_is_a_status_not_a_500(
    client: TestClient, team: Team, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A NaN reaching the coupled solver's SVD for one pose (issues 23/24): 200, that pose
    # not_converged with NaN lengths, the others as the core solves them.
    robot = linalg_failures.ROBOT
    body = {
        "name": "twelve",
        "anchors": robot.anchors.tolist(),
        "cable": {"linear_density": robot.cable.linear_density},
        "tension_limits": robot.tension_limits.tolist(),
        "end_effector_mass": robot.end_effector_mass,
    }
    created = client.post("/api/v1/robots", json=body, headers=team.headers("write"))
    assert created.status_code == 201, created.text
    linalg_failures.poison_linearisation(monkeypatch)
    response = client.post(
        f"/api/v1/robots/{created.json()['id']}/ik",
        json={"poses": linalg_failures.POSES.tolist(), "statics": "coupled"},
        headers=team.headers("read"),
    )
    assert response.status_code == 200, response.text
    answer = response.json()
    expected = ["ok"] * len(linalg_failures.POSES)
    expected[linalg_failures.POISONED] = "not_converged"
    assert answer["status"] == expected
    assert all(x is None for x in answer["cable_length"][linalg_failures.POISONED])
