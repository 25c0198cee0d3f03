"""Robot registration checks physics (cdpr.checks): 422 naming the field, or `warnings`."""

from __future__ import annotations

import copy
from typing import Any

from starlette.testclient import TestClient

from tests.service.conftest import Team, assert_problem

RIG: dict[str, Any] = {
    "name": "field-rig",
    "anchors": [[10, 7.5, 10], [-10, 7.5, 10], [-10, -7.5, 10], [10, -7.5, 10]],
    "cable": {"linear_density": 0.3, "axial_stiffness": 8e6},
    "tension_limits": [100, 5000],
    "end_effector_mass": 15,
    "workspace_box": {"min": [-9, -6.5, 0.5], "max": [9, 6.5, 9]},
}


def _rig(**changes: Any) -> dict[str, Any]:
    body = copy.deepcopy(RIG)
    body.update(changes)
    return body


def test_a_density_in_g_per_m_is_422_naming_the_cable(client: TestClient, team: Team) -> None:
    body = _rig(cable={"linear_density": 300, "axial_stiffness": 8e6})
    response = client.post("/api/v1/robots", json=body, headers=team.headers("write"))
    problem = assert_problem(response, 422, field="cable.linear_density")
    assert "g/m" in problem["detail"]


def test_a_box_beyond_the_anchors_is_422(client: TestClient, team: Team) -> None:
    body = _rig(workspace_box={"min": [-9, -6.5, 0.5], "max": [29, 6.5, 9]})
    response = client.post("/api/v1/robots", json=body, headers=team.headers("write"))
    assert_problem(response, 422, field="workspace_box.max")


def test_a_mass_in_grams_is_422(client: TestClient, team: Team) -> None:
    response = client.post(
        "/api/v1/robots", json=_rig(end_effector_mass=15000), headers=team.headers("write")
    )
    assert_problem(response, 422, field="end_effector_mass")


def test_a_high_tension_floor_is_a_warning_with_the_feasible_fraction(
    client: TestClient, team: Team
) -> None:
    response = client.post("/api/v1/robots", json=_rig(), headers=team.headers("write"))
    assert response.status_code == 201, response.text
    (warning,) = response.json()["warnings"]
    assert warning["field"] == "tension_limits" and warning["code"] == "mostly_infeasible"
    assert "% of" in warning["message"] and "nothing below z = " in warning["message"]
    assert "tau_min binds" in warning["message"]
    # A lower tension floor: no warning (at 10 N the cables would sag onto the ground).
    lower = client.post(
        "/api/v1/robots", json=_rig(tension_limits=[30, 5000]), headers=team.headers("write")
    )
    assert lower.status_code == 201 and "warnings" not in lower.json()


def test_without_a_box_a_mostly_infeasible_robot_is_still_warned(
    client: TestClient, team: Team
) -> None:
    for name, limits, says in (
        ("boxless-rig", [100, 5000], "nothing below z = 6.43 m"),
        ("boxless-slack-rig", [10, 5000], "a cable would dip below the floor (z = 0 m)"),
    ):
        body = _rig(name=name, tension_limits=limits, workspace_box=None)
        response = client.post("/api/v1/robots", json=body, headers=team.headers("write"))
        assert response.status_code == 201, response.text
        (warning,) = response.json()["warnings"]
        assert warning["code"] == "mostly_infeasible" and warning["field"] == "tension_limits"
        assert "no `workspace_box` is set: x -10..10, y -7.5..7.5, z 0..10 m" in warning["message"]
        assert says in warning["message"]


def test_anchors_in_mm_are_a_warning_or_an_error_that_says_so(
    client: TestClient, team: Team
) -> None:
    anchors = [[x * 1000 for x in row] for row in RIG["anchors"]]
    box = {"min": [-9000, -6500, 500], "max": [9000, 6500, 9000]}
    response = client.post(
        "/api/v1/robots",
        json=_rig(anchors=anchors, workspace_box=box),
        headers=team.headers("write"),
    )
    # The cable cannot hold itself across 12.5 km: an error, which says mm.
    problem = assert_problem(response, 422, field="cable.linear_density")
    assert "mm" in problem["detail"]
    light = _rig(
        anchors=anchors,
        workspace_box=None,
        cable={"linear_density": 0.0},
        name="mm-weightless",
    )
    response = client.post("/api/v1/robots", json=light, headers=team.headers("write"))
    assert response.status_code == 201, response.text
    # With no box, the region under the anchors is sampled too: tau_min = 100 N is too high
    # for the 15 kg camera there, whatever the unit.
    assert [w["code"] for w in response.json()["warnings"]] == [
        "anchors_in_mm",
        "mostly_infeasible",
    ]


def test_presets_register_without_warnings(client: TestClient, team: Team) -> None:
    for preset in ("paper", "paper-elastic"):
        response = client.post(f"/api/v1/robots/presets/{preset}", headers=team.headers("write"))
        assert response.status_code == 201, response.text
        assert "warnings" not in response.json()


def _registered(client: TestClient, team: Team, **changes: Any) -> str:
    response = client.post("/api/v1/robots", json=_rig(**changes), headers=team.headers("write"))
    assert response.status_code == 201, response.text
    return str(response.json()["id"])


def test_ik_says_why_per_pose_and_hints_at_mm(client: TestClient, team: Team) -> None:
    robot = _registered(client, team)
    poses = [[0, 0, 8000]] * 37 + [[0, 0, 2], [0, 0, 8], [30, 0, 5]]
    for statics in ("decoupled", "coupled"):
        answer = client.post(
            f"/api/v1/robots/{robot}/ik",
            json={"poses": poses, "statics": statics},
            headers=team.headers("read"),
        )
        assert answer.status_code == 200, answer.text
        body = answer.json()
        assert body["reason"][:37] == ["outside_frame"] * 37
        assert body["reason"][39] == "outside_frame"
        assert body["status"][38] == "ok" and body["reason"][38] is None
        assert body["reason"][37] == "tension_infeasible"  # z = 2 m: under tau_min = 100 N
        (hint,) = body["hints"]
        assert hint.startswith("38 of 40 poses are outside the frame") and "mm?" in hint


def test_the_issue_robot_coupled_answers_statuses_not_singular_matrix(
    client: TestClient, team: Team
) -> None:
    robot = _registered(client, team, tension_limits=[1, 5000], name="slack-rig")
    answer = client.post(
        f"/api/v1/robots/{robot}/ik",
        json={"poses": [[0, -7, 0.5], [0, 0, 5]], "statics": "coupled"},
        headers=team.headers("read"),
    )
    assert answer.status_code == 200, answer.text
    assert len(answer.json()["status"]) == 2


def test_cable_below_floor_and_the_sag_split(client: TestClient, team: Team) -> None:
    robot = _registered(client, team, tension_limits=[10, 5000], name="low-floor-rig")
    answer = client.post(
        f"/api/v1/robots/{robot}/ik",
        json={"poses": [[-9, 6, 2], [0, 0, 5]]},
        headers=team.headers("read"),
    ).json()
    assert answer["status"] == ["infeasible", "ok"]
    assert answer["reason"] == ["cable_below_floor", None]
    assert answer["cable_length"][0] == [None] * 4
    stretch, curve, sag = (answer[k][1] for k in ("elastic_stretch", "sag_curve", "sag_length"))
    for e, c, s in zip(stretch, curve, sag, strict=True):
        assert e > 0 and c > 0 and abs((c - e) - s) < 1e-12


def test_a_waypoints_path_in_mm_is_422(client: TestClient, team: Team) -> None:
    robot = _registered(client, team, name="path-rig")
    body = {"path": {"type": "waypoints", "points": [[0, 0, 8000], [5000, 0, 8000]], "step": 0.1}}
    answer = client.post(
        f"/api/v1/robots/{robot}/trajectories/evaluate", json=body, headers=team.headers("read")
    )
    problem = assert_problem(answer, 422, field="path.points")
    assert "mm?" in problem["detail"]


def test_fk_of_lengths_in_mm_says_so(client: TestClient, team: Team) -> None:
    robot = _registered(client, team, name="fk-rig")
    answer = client.post(
        f"/api/v1/robots/{robot}/fk",
        json={"cable_lengths": [[13000, 13000, 13000, 13000]]},
        headers=team.headers("read"),
    )
    assert answer.status_code == 200, answer.text
    body = answer.json()
    assert body["reason"] == ["below_floor"]
    assert any("mm?" in hint for hint in body["hints"])
