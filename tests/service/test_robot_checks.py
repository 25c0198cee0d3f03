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
    # A lower floor: no warning.
    lower = client.post(
        "/api/v1/robots", json=_rig(tension_limits=[10, 5000]), headers=team.headers("write")
    )
    assert lower.status_code == 201 and "warnings" not in lower.json()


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
    assert [w["code"] for w in response.json()["warnings"]] == ["anchors_in_mm"]


def test_presets_register_without_warnings(client: TestClient, team: Team) -> None:
    for preset in ("paper", "paper-elastic"):
        response = client.post(f"/api/v1/robots/presets/{preset}", headers=team.headers("write"))
        assert response.status_code == 201, response.text
        assert "warnings" not in response.json()
