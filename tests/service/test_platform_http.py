"""Robots with a rigid platform over HTTP: registration (the `cogiro` preset and a custom
8-cable robot), `ik` on 3- and 6-number poses, `fk` recovering them, the stream, and the 422s
of pose sizes; point-mass answers keep their columns."""

from __future__ import annotations

import asyncio
import json
from typing import Any

import httpx
import numpy as np
import pytest
from numpy.testing import assert_allclose
from starlette.testclient import TestClient

from cdpr import presets
from cdpr.forward import forward_kinematics
from cdpr.robot import Robot
from cdpr.statics import inverse_kinematics
from tests.service.conftest import PAPER_BODY, Team, assert_problem


def _box8() -> dict[str, Any]:
    """Eight cables, two from each top corner of an 8 x 6 x 4 m frame, to the top and the
    bottom corners of a 0.6 x 0.6 x 0.3 m platform."""
    anchors, attachments = [], []
    for sx, sy in [(1, 1), (-1, 1), (-1, -1), (1, -1)]:
        anchors += [[4.0 * sx, 3.0 * sy, 4.0], [3.8 * sx, 3.0 * sy, 4.0]]
        attachments += [[0.3 * sx, 0.3 * sy, 0.3], [0.3 * sx, -0.3 * sy, 0.0]]
    return {
        "name": "box8",
        "anchors": anchors,
        "cable": {"linear_density": 0.05},
        "tension_limits": [5, 2000],
        "end_effector_mass": 20,
        "platform": {"attachments": attachments, "center_of_mass": [0, 0, 0.1]},
    }


BOX8_POSES = [[0.0, 0.0, 1.5], [0.5, -0.3, 2.0, 0.05, -0.05, 0.1], [1.0, 1.0, 1.0, 0, 0, 0]]
COGIRO_POSES = [[0.0, 0.0, 2.0], [1.0, -0.5, 2.5, 0.05, -0.03, 0.2], [-2.0, 1.0, 1.5, 0, 0, 0]]


def _array(column: list[Any]) -> np.ndarray:
    return np.array([[np.nan if v is None else v for v in row] for row in column], dtype=float)


def _six(poses: list[list[float]]) -> np.ndarray:
    return np.array([[*p, 0.0, 0.0, 0.0][:6] if len(p) == 3 else p for p in poses], dtype=float)


@pytest.fixture
def cogiro(client: TestClient, team: Team) -> dict[str, Any]:
    response = client.post("/api/v1/robots/presets/cogiro", headers=team.headers("write"))
    assert response.status_code == 201, response.text
    return dict(response.json())


@pytest.fixture
def box8(client: TestClient, team: Team) -> dict[str, Any]:
    response = client.post("/api/v1/robots", json=_box8(), headers=team.headers("write"))
    assert response.status_code == 201, response.text
    return dict(response.json())


def test_cogiro_preset_is_stored_with_its_platform_and_report(cogiro: dict[str, Any]) -> None:
    robot = presets.get("cogiro")
    assert cogiro["platform"] == robot.platform.to_dict()  # type: ignore[union-attr]
    assert cogiro["anchors"] == robot.anchors.tolist()
    report = cogiro["physics_report"]
    assert report is not None, "the report of a platform robot is computed"
    assert report["sample"]["feasible"] > 0
    assert set(report["orientation_error"]) == {"straight", "decoupled"}
    assert (
        report["orientation_error"]["decoupled"]["n"] == report["position_error"]["straight"]["n"]
    )
    assert cogiro["statics"] == report["recommended_statics"]


def test_custom_platform_robot_round_trips(
    client: TestClient, team: Team, box8: dict[str, Any]
) -> None:
    assert box8["platform"] == {
        "attachments": [[float(v) for v in row] for row in _box8()["platform"]["attachments"]],
        "center_of_mass": [0.0, 0.0, 0.1],
    }
    got = client.get("/api/v1/robots/box8", headers=team.headers("read")).json()
    assert got["platform"] == box8["platform"]


def test_point_mass_robot_has_no_platform_key(client: TestClient, team: Team) -> None:
    response = client.post("/api/v1/robots", json=PAPER_BODY, headers=team.headers("write"))
    assert response.status_code == 201, response.text
    assert "platform" not in response.json()
    assert "orientation_error" not in response.json()["physics_report"]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda b: b["platform"]["attachments"].pop(), "platform.attachments"),
        (lambda b: b["platform"]["attachments"][2].append(1.0), "platform.attachments.2"),
        (lambda b: b["platform"].update(center_of_mass=[0, 0]), "platform.center_of_mass"),
        (lambda b: b["platform"].update(mass=3), "platform.mass"),
    ],
)
def test_bad_platform_is_422_naming_the_field(
    client: TestClient, team: Team, change: Any, field: str
) -> None:
    body = _box8()
    change(body)
    response = client.post("/api/v1/robots", json=body, headers=team.headers("write"))
    problem = assert_problem(response, 422)
    fields = [error["field"] for error in problem["errors"]]
    assert any(f.replace("[", ".").replace("]", "").startswith(field) for f in fields), fields


def test_patch_checks_and_removes_the_platform(
    client: TestClient, team: Team, box8: dict[str, Any]
) -> None:
    write = team.headers("write")
    # Six-cable anchors with the platform's eight attachments: 422 naming the platform.
    six = {"anchors": _box8()["anchors"][:6]}
    cut = client.patch("/api/v1/robots/box8", json=six, headers=write)
    assert_problem(cut, 422, field="platform.attachments")
    gone = client.patch("/api/v1/robots/box8", json={"platform": None}, headers=write)
    assert gone.status_code == 201, gone.text
    assert "platform" not in gone.json() and gone.json()["revision"] == 2


@pytest.mark.parametrize("statics", ["decoupled", "coupled"])
def test_ik_takes_3_and_6_number_poses_as_the_core(
    client: TestClient, team: Team, cogiro: dict[str, Any], statics: str
) -> None:
    response = client.post(
        "/api/v1/robots/cogiro/ik",
        json={"poses": COGIRO_POSES, "statics": statics},
        headers=team.headers("read"),
    )
    assert response.status_code == 200, response.text
    body = response.json()
    expected = inverse_kinematics(presets.get("cogiro"), _six(COGIRO_POSES), statics=statics)
    assert body["status"] == expected.status.tolist() == ["ok"] * 3
    assert_allclose(np.array(body["poses"]), _six(COGIRO_POSES), rtol=0, atol=0)
    assert_allclose(_array(body["cable_length"]), expected.cable_length, rtol=1e-12, atol=1e-12)
    assert_allclose(body["residual_moment"], expected.residual_moment, rtol=1e-9, atol=1e-12)
    if statics == "coupled":
        assert max(body["residual_moment"]) < 1e-6


def test_fk_recovers_the_ik_poses(client: TestClient, team: Team, box8: dict[str, Any]) -> None:
    read = team.headers("read")
    ik = client.post(
        "/api/v1/robots/box8/ik", json={"poses": BOX8_POSES, "statics": "coupled"}, headers=read
    ).json()
    assert ik["status"] == ["ok"] * 3
    fk = client.post(
        "/api/v1/robots/box8/fk",
        json={"cable_lengths": ik["cable_length"], "initial_poses": BOX8_POSES},
        headers=read,
    )
    assert fk.status_code == 200, fk.text
    answer = fk.json()
    assert answer["status"] == ["ok"] * 3
    assert_allclose(np.array(answer["poses"]), _six(BOX8_POSES), rtol=0, atol=1e-8)
    assert max(answer["residual_moment"]) < 1e-6
    core = forward_kinematics(
        Robot.from_dict(_box8()), np.array(ik["cable_length"]), initial_poses=_six(BOX8_POSES)
    )
    assert_allclose(np.array(answer["poses"]), core.poses, rtol=0, atol=1e-12)


def test_fk_without_starts_answers_6_number_poses(
    client: TestClient, team: Team, cogiro: dict[str, Any]
) -> None:
    read = team.headers("read")
    ik = client.post(
        "/api/v1/robots/cogiro/ik",
        json={"poses": COGIRO_POSES, "statics": "coupled"},
        headers=read,
    ).json()
    fk = client.post(
        "/api/v1/robots/cogiro/fk", json={"cable_lengths": ik["cable_length"]}, headers=read
    ).json()
    assert fk["status"] == ["ok"] * 3
    assert_allclose(np.array(fk["poses"]), _six(COGIRO_POSES), rtol=0, atol=1e-8)


def test_pose_sizes_are_422_naming_the_pose(
    client: TestClient, team: Team, cogiro: dict[str, Any]
) -> None:
    read = team.headers("read")
    client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    six = [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 1, 0, 0, 0.1]]
    problem = assert_problem(
        client.post("/api/v1/robots/paper/ik", json={"poses": six}, headers=read),
        422,
        field="poses[3]",
    )
    assert "point mass" in problem["detail"] and "6 numbers" in problem["detail"]
    for robot in ("paper", "cogiro"):
        four = {"poses": [[0, 0, 1], [0, 0, 1, 0]]}
        bad = client.post(f"/api/v1/robots/{robot}/ik", json=four, headers=read)
        assert_problem(bad, 422, field="poses[1]")
    starts = {"cable_lengths": [[6.4] * 4], "initial_poses": [[0, 0, 1, 0, 0, 0]]}
    bad = client.post("/api/v1/robots/paper/fk", json=starts, headers=read)
    assert_problem(bad, 422, field="initial_poses[0]")


def test_point_mass_answers_keep_their_columns(client: TestClient, team: Team) -> None:
    client.post("/api/v1/robots/presets/paper", headers=team.headers("write"))
    read = team.headers("read")
    ik = client.post("/api/v1/robots/paper/ik", json={"poses": [[0, 0, 1]]}, headers=read).json()
    assert "poses" not in ik and "residual_moment" not in ik
    fk = client.post(
        "/api/v1/robots/paper/fk", json={"cable_lengths": ik["cable_length"]}, headers=read
    ).json()
    assert "residual_moment" not in fk and len(fk["poses"][0]) == 3


def test_stream_takes_6_number_poses(
    client: TestClient, team: Team, cogiro: dict[str, Any]
) -> None:
    message = {"poses": COGIRO_POSES, "fields": ["poses", "cable_length"]}
    posted = client.post("/api/v1/robots/cogiro/ik", json=message, headers=team.headers("read"))
    with client.websocket_connect(
        "/api/v1/robots/cogiro/stream", headers=team.headers("read")
    ) as ws:
        ws.send_text(json.dumps(message))
        assert json.loads(ws.receive_text()) == posted.json()
        ws.send_text(json.dumps({"poses": [[0, 0, 2, 0, 0]]}))
        problem = json.loads(ws.receive_text())
        assert problem["status"] == 422
        assert [e["field"] for e in problem["errors"]] == ["poses[0]"]


def test_small_requests_batched_together_mix_pose_sizes(
    client: TestClient, team: Team, cogiro: dict[str, Any]
) -> None:
    """Requests of 3-number and of 6-number poses solved in one core call (the batcher) each
    get their own rows."""

    async def both() -> list[dict[str, Any]]:
        transport = httpx.ASGITransport(app=client.app)
        async with httpx.AsyncClient(transport=transport, base_url="http://test") as http:
            answers = await asyncio.gather(
                *(
                    http.post(
                        "/api/v1/robots/cogiro/ik",
                        json={"poses": [pose], "statics": "decoupled"},
                        headers=team.headers("read"),
                    )
                    for pose in COGIRO_POSES
                )
            )
        return [a.json() for a in answers]

    answers = asyncio.run(both())
    expected = inverse_kinematics(presets.get("cogiro"), _six(COGIRO_POSES), statics="decoupled")
    for i, answer in enumerate(answers):
        assert answer["status"] == ["ok"], answer
        assert_allclose(_array(answer["cable_length"])[0], expected.cable_length[i], atol=1e-12)


def test_platform_poses_not_solved_say_why(
    client: TestClient, team: Team, cogiro: dict[str, Any]
) -> None:
    poses = [[0, 0, 2, 0, 0, 0.1], [20, 9, 1, 0, 0, 0], [0, 0, -3], [4.9, 3.4, 3.49, 0.3, 0, 0]]
    body = client.post(
        "/api/v1/robots/cogiro/ik", json={"poses": poses}, headers=team.headers("read")
    ).json()
    assert body["status"][:3] == ["ok", "infeasible", "infeasible"]
    assert body["reason"][:3] == [None, "outside_frame", "below_floor"]
    assert body["poses"][1] == [20, 9, 1, 0, 0, 0] and body["residual_moment"][1] is None
