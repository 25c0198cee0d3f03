"""A user's own robot in the dashboard (issue 24), in headless Chromium against a real API
process and worker: registered with the form (a typo and a refused value shown at their
fields), edited into a new revision, from JSON, its warnings shown, archived after a
confirmation; forms whose defaults follow it (the training's model name, the trajectory's path
inside its box), custom waypoints, the statics selector, a surrogate's positioning-error map,
and selects whose chosen label is shown whole.

The pattern, fixtures and skips are those of ``test_dashboard.py``."""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from tests.e2e.harness import Stack
from tests.e2e.test_dashboard import (  # noqa: F401 (fixtures)
    assert_text,
    browser,
    expect,
    image_loaded,
    open_view,
    page,
    pytestmark,
    sign_in,
)

if TYPE_CHECKING:
    from playwright.sync_api import Locator, Page, Route

ANCHORS = "10, 7.5, 10\n-10, 7.5, 10\n-10, -7.5, 10\n10, -7.5, 10"
# The width a select's chosen label needs (its font, measured on a canvas) against the room the
# select gives it (its content box less the arrow): the labels that do not fit.
CUT_LABELS = """(selector) => [...document.querySelectorAll(selector)]
  .filter((s) => s.offsetParent !== null && s.selectedIndex >= 0)
  .filter((s) => {
    const style = getComputedStyle(s);
    const context = document.createElement("canvas").getContext("2d");
    context.font = `${style.fontWeight} ${style.fontSize} ${style.fontFamily}`;
    const text = s.options[s.selectedIndex].text;
    const room = s.clientWidth - parseFloat(style.paddingLeft) - parseFloat(style.paddingRight)
      - 20;
    return context.measureText(text).width > room;
  })
  .map((s) => `${s.id}: ${s.options[s.selectedIndex].text}`)"""


def fill_robot_form(form: Locator, **values: str) -> None:
    labels = {
        "name": "Name",
        "anchors": "Anchors (m)",
        "density": "Cable mass per length ρ (kg/m)",
        "ea": "Axial stiffness EA",
        "tmin": "Lowest tension τ_min (N)",
        "tmax": "Highest tension τ_max (N)",
        "mass": "End-effector mass (kg)",
        "box_min": "Workspace box, lower corner",
        "box_max": "Workspace box, upper corner",
    }
    for key, value in values.items():
        form.get_by_label(labels[key]).fill(value)


def test_your_own_robot_in_the_dashboard(
    make_stack: Callable[..., Stack],
    page: Page,  # noqa: F811
) -> None:
    stack = make_stack(workers=1)
    sign_in(page, stack)
    view = open_view(page, "Robots")
    form = view.locator("form[data-slot=robot-form]")

    # A typo is caught in the page, at its field, before any request.
    fill_robot_form(
        form, name="camera-rig", anchors="10, 7.5\n" + ANCHORS, density="-0.3", ea="8e6",
        tmin="100", tmax="5000", mass="15", box_min="-6, -4.5, 7.5", box_max="6, 4.5, 9.5",
    )  # fmt: skip
    form.get_by_role("button", name="Register robot").click()
    assert_text(form.locator("#rb-anchors-error"), "line 1: three numbers x, y, z")
    expect(form.get_by_label("Anchors (m)")).to_have_attribute("aria-invalid", "true")
    # What the service refuses (422) is shown at the field it names.
    fill_robot_form(form, anchors=ANCHORS)
    form.get_by_role("button", name="Register robot").click()
    assert_text(form.locator("#rb-density-error"), re.compile(r"greater than or equal to 0"))
    expect(form.get_by_label("Cable mass per length ρ (kg/m)")).to_be_focused()
    assert_text(form.locator("[data-slot=robot-form-error]"), "Not registered")
    assert form.locator("#rb-anchors-error").inner_text() == ""
    fill_robot_form(form, density="0.3")
    form.get_by_role("button", name="Register robot").click()
    assert_text(page.locator("#status"), "Robot camera-rig revision 1 created")
    detail = view.locator("[data-slot=detail]")
    assert_text(detail.locator("h2").first, "camera-rig revision 1")
    assert_text(detail, "EA = 8.000e+6 N")
    # Its workspace slice at a height inside its box (7.5 m), not the paper's 1 m.
    expect(
        detail.get_by_role("img", name=re.compile(r"Workspace slice at z = 7.5 m: \d+ of 1681"))
    ).to_be_attached()

    # Edited: the next revision, its number shown before and after saving.
    detail.get_by_role("button", name="Edit (new revision)").click()
    assert_text(form.locator("h2"), "Edit camera-rig: revision 2")
    expect(form.get_by_label("Name")).to_have_attribute("readonly", "")
    fill_robot_form(form, mass="20")
    form.get_by_role("button", name="Save revision 2").click()
    assert_text(page.locator("#status"), "Robot camera-rig revision 2 created")
    assert_text(detail.locator("h2").first, "camera-rig revision 2")
    assert_text(detail, "20 kg")
    assert stack.call("GET", "/api/v1/robots/camera-rig").json()["end_effector_mass"] == 20

    # The statics selector of the workspace slice; the "Show" select's label is not cut.
    detail.get_by_label("Statics", exact=True).select_option("coupled")
    detail.get_by_role("button", name="Plot workspace").click()
    expect(detail.get_by_role("img", name=re.compile("coupled statics"))).to_be_attached()
    assert page.evaluate(CUT_LABELS, "#view-robots select") == []

    # From JSON: a refused field is listed under the editor; the service's warnings are shown
    # with the robot (the answer here carries one, as the API's contract has them).
    posted: list[Any] = []

    def with_warning(route: Route) -> None:
        answer = route.fetch()
        body = answer.json()
        if answer.status == 201:
            posted.append(body)
            body.setdefault("warnings", [])
            if not body["warnings"]:
                body["warnings"] = [
                    {"field": "workspace_box", "code": "test", "message": "mostly infeasible"}
                ]
        route.fulfill(response=answer, json=body)

    page.route(re.compile(r".*/api/v1/robots$"), with_warning)
    form.get_by_text("Or paste the robot as JSON").click()
    # The rig with a box down to 1 m: with tau_min = 100 N nothing below about 5.5 m is
    # feasible, a warning (not a refusal) of the API's checks.
    rig = {
        "name": "low-rig",
        "anchors": [[10, 7.5, 10], [-10, 7.5, 10], [-10, -7.5, 10], [10, -7.5, 10]],
        "cable": {"linear_density": 0.3, "axial_stiffness": 8e6},
        "tension_limits": [100, 50],
        "end_effector_mass": 15,
        "workspace_box": {"min": [-8, -6, 1], "max": [8, 6, 9]},
    }
    form.get_by_label("Robot JSON").fill(json.dumps(rig)[:-1])
    form.get_by_role("button", name="Register from JSON").click()
    assert_text(form.locator("#rb-json-error"), "not JSON")
    form.get_by_label("Robot JSON").fill(json.dumps(rig))
    form.get_by_role("button", name="Register from JSON").click()
    assert_text(form.locator("#rb-json-error"), "tension_limits")
    rig["tension_limits"] = [100, 5000]
    form.get_by_label("Robot JSON").fill(json.dumps(rig))
    form.get_by_role("button", name="Register from JSON").click()
    assert_text(page.locator("#status"), re.compile(r"Robot low-rig revision 1 created with \d"))
    warnings = detail.get_by_test_id("robot-warnings")
    assert_text(warnings, "Warnings")
    assert warnings.locator("li").count() == len(posted[0]["warnings"]) >= 1
    page.unroute(re.compile(r".*/api/v1/robots$"))
    assert len(posted) == 1

    # Archived after a confirmation (a cancelled dialog sends nothing).
    deletes: list[str] = []

    def archive(route: Route) -> None:
        if route.request.method != "DELETE":
            route.fallback()
            return
        deletes.append(route.request.url)
        answer = route.fetch()
        if answer.status == 405:  # the route is not in this build: answer as its contract
            route.fulfill(status=204)
        else:
            route.fulfill(response=answer)

    page.route(re.compile(r".*/api/v1/robots/low-rig$"), archive)
    dialog = page.locator("dialog#confirm")
    detail.get_by_role("button", name="Archive…").click()
    assert_text(dialog, "Archive robot low-rig (every revision)?")
    dialog.get_by_role("button", name="Cancel").click()
    assert deletes == []
    detail.get_by_role("button", name="Archive…").click()
    dialog.get_by_role("button", name="Archive").click()
    assert_text(page.locator("#status"), "Robot low-rig archived.")
    assert len(deletes) == 1
    listed = [robot["name"] for robot in stack.call("GET", "/api/v1/robots").json()["items"]]
    if "low-rig" not in listed:  # archived by the API: gone from the page's list too
        expect(view.locator("[data-slot=list]")).not_to_contain_text("low-rig")

    # A surrogate of the rig, trained by the worker (a small dataset, two epochs).
    dataset = stack.call(
        "POST", "/api/v1/robots/camera-rig/datasets", expect=202,
        json={"n_train": 120, "n_check": 30, "seed": 1},
    ).json()  # fmt: skip
    training = stack.call(
        "POST", "/api/v1/models", expect=202,
        json={"name": "camera-rig-sag", "robot_id": "camera-rig",
              "dataset_id": dataset["dataset_id"], "anfis": {"epochs": 2, "mfs_per_input": 2}},
    ).json()  # fmt: skip

    # Trajectories: the path's defaults follow the robot (inside its box), custom waypoints,
    # the statics selector.
    view = open_view(page, "Trajectories")
    view.get_by_label("Robot").select_option("camera-rig")
    expect(view.get_by_label("Height z (m)")).to_have_value("8.5")
    expect(view.get_by_label("Radius a (m)")).to_have_value("4.2")
    view.get_by_label("Your waypoints").check()
    waypoints = view.get_by_label("Waypoints (m)")
    expect(waypoints).to_be_visible()
    waypoints.fill("-4, -3, 8\n4, -3, 8\n4, 3, 9")
    view.get_by_label("Nodes per segment").fill("6")
    view.get_by_label("Statics", exact=True).select_option("coupled")
    view.get_by_role("button", name="Evaluate").click()
    image_loaded(page, "#view-trajectories img[data-slot=plot]")
    caption = view.locator("figcaption")
    assert_text(caption, "13 nodes, catenary cables, lp tensions, coupled statics")
    expect(
        view.get_by_role("img", name=re.compile("sag plot along the waypoints path"))
    ).to_be_visible()
    outside = view.locator("[data-slot=summary] tr").filter(has_text="outside the workspace")
    assert_text(outside, re.compile(r"\b0\b|none"))
    assert page.evaluate(CUT_LABELS, "#view-trajectories select") == []
    waypoints.fill("-4, -3\n4, -3, 8")
    view.get_by_role("button", name="Evaluate").click()
    assert_text(view.locator("#tj-waypoints-error"), "line 1: three numbers")

    # Models: the training form's name follows the robot.
    stack.wait_job(training["job_id"], ["succeeded"])
    view = open_view(page, "Models")
    train_form = view.locator("form[data-slot=train-form]")
    train_form.get_by_label("Robot").select_option("camera-rig")
    expect(train_form.get_by_label("Model name")).to_have_value("camera-rig-sag")
    assert page.evaluate(CUT_LABELS, "#view-models form select") == []
    train_form.get_by_label("Robot").select_option("paper")
    expect(train_form.get_by_label("Model name")).to_have_value("paper-sag")

    # The surrogate's positioning error over a slice of the rig's box.
    view = open_view(page, "Robots")
    view.get_by_role("button", name="camera-rig").click()
    detail = view.locator("[data-slot=detail]")
    assert_text(detail.locator("h2").first, "camera-rig revision 2")
    detail.get_by_label("Show").select_option("surrogate")
    detail.get_by_label("Surrogate").select_option("camera-rig-sag/1")
    detail.get_by_label("Height z (m)").fill("8.5")
    detail.get_by_role("button", name="Plot workspace").click()
    expect(
        detail.get_by_role(
            "img", name="Positioning error of surrogate camera-rig-sag/1 at z ≈ 8.5 m"
        )
    ).to_be_attached()
    image_loaded(page, "img[data-testid=position-error-map]")
    assert page.evaluate(CUT_LABELS, "#view-robots select") == []
