"""The dashboard in a real browser: headless Chromium (Debian's ``chromium``) driven by
Playwright, against a real API process and worker (tests/e2e/harness.py).

Skipped, with the reason, where ``/usr/bin/chromium`` or the ``playwright`` package is missing
(``.ci/run`` installs both). A screenshot of each test's last page is written under
``test-artifacts/dashboard/`` (git-ignored; ``CDPR_TEST_ARTIFACTS`` moves it).
"""

from __future__ import annotations

import json
import os
import re
import time
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import httpx
import pytest

from tests.e2e.harness import Stack

if TYPE_CHECKING:
    from playwright.sync_api import Browser, Locator, Page, Route

CHROMIUM = Path(os.environ.get("CDPR_TEST_CHROMIUM", "/usr/bin/chromium"))
ARTIFACTS = Path(
    os.environ.get("CDPR_TEST_ARTIFACTS", Path(__file__).resolve().parents[2] / "test-artifacts")
)
TIMEOUT_MS = 30_000
# A script that would run if any of these strings were parsed as HTML anywhere on the page.
PAYLOAD = '<img src=x onerror="window.__xss=1"><b>bold</b>'

# The browser tests need one deployment only: the embedded default (SQLite + SqliteHuey).
pytestmark = [pytest.mark.e2e, pytest.mark.parametrize("stack_env", ["sqlite"], indirect=True)]


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    if not CHROMIUM.exists():
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    sync_api = pytest.importorskip(
        "playwright.sync_api",
        reason="the playwright package is not installed (pip install -e '.[dev]')",
    )
    with sync_api.sync_playwright() as playwright:
        # --no-sandbox: CI runs as root, where Chromium's sandbox refuses to start.
        browser = playwright.chromium.launch(
            executable_path=str(CHROMIUM), headless=True, args=["--no-sandbox"]
        )
        yield browser
        browser.close()


@pytest.fixture
def page(browser: Browser, request: pytest.FixtureRequest) -> Iterator[Page]:
    """A fresh browser context; page errors fail the test; a screenshot is kept at the end."""
    context = browser.new_context(viewport={"width": 1400, "height": 1000}, accept_downloads=True)
    context.set_default_timeout(TIMEOUT_MS)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    yield page
    snap(page, re.sub(r"[^A-Za-z0-9_.-]+", "_", request.node.name).strip("_"))
    context.close()
    assert not errors, f"errors in the page: {errors}"


def snap(page: Page, name: str) -> None:
    """A screenshot of the whole page, kept as a test artefact."""
    ARTIFACTS.joinpath("dashboard").mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "dashboard" / f"{name}.png"), full_page=True)


def sign_in(page: Page, stack: Stack) -> None:
    page.goto(stack.base_url + "/")
    page.get_by_label("API token").fill(stack.token)
    page.get_by_role("button", name="Sign in").click()
    assert_text(page.get_by_test_id("who"), "team default · admin")


def expect(locator: Locator) -> Any:
    from playwright.sync_api import expect as playwright_expect

    return playwright_expect(locator)


def assert_text(locator: Locator, pattern: str | re.Pattern[str]) -> None:
    expect(locator).to_contain_text(pattern, timeout=TIMEOUT_MS)


def open_view(page: Page, name: str) -> Locator:
    page.get_by_role("navigation", name="Sections").get_by_role("link", name=name).click()
    view = page.locator(f"#view-{name.lower()}")
    view.wait_for(state="visible")
    return view


def activity(page: Page, label: str) -> Locator:
    return page.locator("#activity li").filter(has_text=label).first


def wait_job_on_page(page: Page, label: str) -> Locator:
    """The activity line of the job labelled ``label``, once it shows 100 % and succeeded."""
    item = activity(page, label)
    assert_text(item.get_by_test_id("job-percent"), "100 %")
    assert_text(item.locator(".badge"), "succeeded")
    return item


def image_loaded(page: Page, selector: str) -> None:
    page.wait_for_function(
        "(s) => { const img = document.querySelector(s);"
        " return img !== null && img.complete && img.naturalWidth > 0; }",
        arg=selector,
        timeout=TIMEOUT_MS,
    )


def generate_dataset(page: Page, *, n_train: int, n_check: int) -> None:
    view = open_view(page, "Datasets")
    view.get_by_label("Robot").select_option("paper")
    view.get_by_label("Training points").fill(str(n_train))
    view.get_by_label("Checking points").fill(str(n_check))
    view.get_by_label("Seed").fill("7")
    view.get_by_role("button", name="Generate").click()
    wait_job_on_page(page, "Dataset for paper")
    assert_text(view.locator("table"), "ready")


def start_training(page: Page, name: str, *, epochs: int, mfs: int) -> Locator:
    view = open_view(page, "Models")
    form = view.locator("form[data-slot=train-form]")
    form.get_by_label("Model name").fill(name)
    form.get_by_label("Robot").select_option("paper")
    page.wait_for_function(
        "() => document.querySelector('#tr-dataset').value !== ''", timeout=TIMEOUT_MS
    )
    form.get_by_label("Epochs").fill(str(epochs))
    form.get_by_label("Membership functions per input").fill(str(mfs))
    form.get_by_role("button", name="Start training").click()
    return view


def test_dashboard_end_to_end(make_stack: Callable[..., Stack], page: Page) -> None:
    stack = make_stack(workers=1)
    sign_in(page, stack)

    # Robots: create the paper robot from its preset; its configuration and workspace show.
    view = open_view(page, "Robots")
    view.get_by_label("Preset").select_option("paper")
    view.get_by_role("button", name="Create robot").click()
    assert_text(page.locator("#status"), re.compile(r"Robot paper revision \d+ created"))
    detail = view.locator("[data-slot=detail]")
    assert_text(detail, "Tension limits")
    # Its physics report: `paper` keeps the decoupled statics (small, far below straight).
    assert_text(detail.get_by_test_id("physics-report"), "decoupled (chosen by the report)")
    assert_text(detail.locator("table"), "Anchors")
    workspace = detail.get_by_role("img", name=re.compile("Workspace slice at z = 1 m"))
    label = workspace.get_attribute("aria-label") or ""
    feasible, total = map(int, re.findall(r"(\d+) of (\d+) poses", label)[0])
    assert 0 < feasible < total == 41 * 41
    # The map of a cable model's positioning error over the same slice (the workspace route).
    detail.get_by_label("Show").select_option("straight")
    detail.get_by_role("button", name="Plot workspace").click()
    expect(
        detail.get_by_role(
            "img", name=re.compile("Positioning error of straight cables at z ≈ 1 m")
        )
    ).to_be_attached()
    image_loaded(page, "img[data-testid=position-error-map]")
    snap(page, "robots")

    # Datasets: generate a small one; the job is followed on the page until it ends.
    generate_dataset(page, n_train=300, n_check=60)

    # Models: train two versions, watching each job's progress reach 100 %.
    start_training(page, "paper-sag", epochs=4, mfs=2)
    wait_job_on_page(page, "Training paper-sag")
    # A screen reader hears the job's changes (status and quarters of progress).
    assert_text(page.locator("#activity [aria-live=polite]"), "Training paper-sag: succeeded")
    view = start_training(page, "paper-sag", epochs=8, mfs=2)
    page.wait_for_function(
        "() => [...document.querySelectorAll('#activity li')].filter("
        "li => li.textContent.includes('Training paper-sag')).length === 2"
    )
    first = page.locator("#activity li").filter(has_text="Training paper-sag").first
    assert_text(first.get_by_test_id("job-percent"), "100 %")
    assert_text(first.locator(".badge"), "succeeded")
    detail = view.locator("[data-slot=detail]")
    assert_text(detail.locator("table"), "Version 2")
    assert_text(detail.locator("table"), "Version 1")
    assert_text(detail.locator("table"), "RMSE (mm)")
    epochs_row = detail.locator("tbody tr").filter(has_text="Epochs")
    assert [cell.strip() for cell in epochs_row.locator("td").all_inner_texts()] == [
        "Epochs",
        "8",
        "4",
    ]
    # Each version's dataset and physics; the best value of each metric marked.
    physics_row = detail.locator("tbody tr").filter(has_text="Physics")
    assert_text(physics_row, "lp tensions · catenary · decoupled · uniform sampling")
    assert detail.locator(".metric.best").count() >= 4
    image_loaded(page, "img[data-plot=training_curves]")
    image_loaded(page, "img[data-plot=error_histogram]")
    image_loaded(page, "img[data-plot=compared_curves]")
    image_loaded(page, "img[data-plot=response_surface]")
    # The response surface of another cable and height.
    detail.get_by_label("Cable", exact=True).select_option("2")
    detail.get_by_label("Height z (m)").fill("1.5")
    detail.get_by_role("button", name="Draw").click()
    expect(page.locator("img[data-plot=response_surface]")).to_have_attribute(
        "alt", re.compile("cable 2, z = 1.5 m")
    )
    image_loaded(page, "img[data-plot=response_surface]")
    # No broken-image icon: an image is shown only once it has loaded.
    assert (
        page.evaluate(
            "() => [...document.images].filter(i => !i.hidden && "
            "i.closest('[hidden]') === null && i.getAttribute('src') !== null && "
            "!(i.complete && i.naturalWidth > 0)).length"
        )
        == 0
    )
    # A plot enlarges in a dialog.
    page.get_by_role("button", name="Enlarge: Training curves of paper-sag version 2").click()
    zoom = page.locator("dialog#zoom")
    expect(zoom).to_be_visible()
    zoom.get_by_role("button", name="Close").click()
    expect(zoom).to_be_hidden()

    # Aliases: production on version 1, then moved to version 2 (a cancelled dialog changes
    # nothing). A version worse than straight cables at the effector (its gate, once its
    # scoring job ended) is refused first: the dialog says why and asks again.
    def gate(number: int) -> dict[str, Any]:
        deadline = time.monotonic() + 60
        while True:
            version = stack.call("GET", f"/api/v1/models/paper-sag/versions/{number}").json()
            if version["gate"] is not None:
                return dict(version["gate"])
            assert time.monotonic() < deadline, version["metrics"].get("position_error")
            time.sleep(0.2)

    gates = {number: gate(number) for number in (1, 2)}

    def past_the_gate(number: int) -> None:
        if gates[number]["worse_than_straight"]:
            assert_text(dialog, "worse than straight cables at the end effector")
            dialog.get_by_role("button", name="Move production anyway").click()

    dialog = page.locator("dialog#confirm")
    detail.get_by_test_id("promote-1").click()
    assert_text(dialog, "Point production of paper-sag at version 1?")
    dialog.get_by_role("button", name="Set production").click()
    past_the_gate(1)
    assert_text(page.locator("#status"), "paper-sag@production is now version 1")
    detail.get_by_test_id("promote-2").click()
    assert_text(dialog, "Move production of paper-sag from version 1 to version 2?")
    dialog.get_by_role("button", name="Cancel").click()
    assert stack.call("GET", "/api/v1/models/paper-sag").json()["aliases"] == {"production": 1}
    detail.get_by_test_id("promote-2").click()
    dialog.get_by_role("button", name="Set production").click()
    past_the_gate(2)
    assert_text(page.locator("#status"), "paper-sag@production is now version 2")
    assert stack.call("GET", "/api/v1/models/paper-sag").json()["aliases"] == {"production": 2}

    # Exports: the JSON and the FIS zip of the selected version (production: 2).
    with page.expect_download() as download_info:
        detail.get_by_role("button", name="Download JSON").click()
    exported: Any = json.loads(Path(download_info.value.path()).read_text())
    assert isinstance(exported, dict)
    with page.expect_download() as download_info:
        detail.get_by_role("button", name="Download FIS (zip)").click()
    assert zipfile.is_zipfile(download_info.value.path())
    with zipfile.ZipFile(download_info.value.path()) as archive:
        first = archive.read(sorted(archive.namelist())[0]).decode()
    # The default model learns ln H per cable (docs/api.md, "What a surrogate predicts").
    assert "Name='x'" in first and "Name='ln_H_1'" in first
    assert_text(page.locator("#status"), "Downloaded")
    for kind in ("training_curves", "error_histogram", "response_surface", "compared_curves"):
        image_loaded(page, f"img[data-plot={kind}]")
    snap(page, "models")

    # Trajectories: the closed curve with the production surrogate, plot and summary. The
    # "Downloaded" notice does not follow to another section.
    view = open_view(page, "Trajectories")
    expect(page.locator("#status .notice")).to_have_count(0)
    view.get_by_label("Robot").select_option("paper")
    view.get_by_label("Surrogate (optional)").select_option("paper-sag@production")
    view.get_by_label("straight cables", exact=True).check()
    view.get_by_label("the surrogate", exact=True).check()
    view.get_by_role("button", name="Evaluate").click()
    image_loaded(page, "#view-trajectories img[data-slot=plot]")
    # The positioning error of the models ticked, in mm.
    positioning = view.locator("[data-slot=position-summary]")
    assert_text(positioning, "Positioning error")
    straight_row = positioning.locator("tbody tr").filter(has_text="Straight cables")
    assert re.fullmatch(r"\d+(\.\d+)?", straight_row.locator("td").nth(1).inner_text())
    assert_text(positioning.locator("tbody"), "Surrogate")
    summary = view.locator("[data-slot=summary]")
    assert_text(summary, "Nodes")
    assert_text(summary.locator("tr").filter(has_text="RMSE per cable"), re.compile(r"\d mm"))
    assert_text(view.locator("figcaption"), "360 nodes")
    assert_text(view.locator("figcaption"), "surrogate paper-sag@production")
    snap(page, "trajectories")

    # Table II waypoints, exact model only, the tensions plot.
    view.get_by_label("Table II waypoints").check()
    view.get_by_label("Surrogate (optional)").select_option("")
    view.get_by_label("the surrogate", exact=True).uncheck()  # it needs a surrogate
    view.get_by_label("Plot", exact=True).select_option("tensions")
    view.get_by_role("button", name="Evaluate").click()
    expect(
        view.get_by_role("img", name=re.compile("tensions plot along the Table II path"))
    ).to_be_visible()
    image_loaded(page, "#view-trajectories img[data-slot=plot]")
    # The positioning error along the path, plotted.
    view.get_by_label("Plot", exact=True).select_option("position_error")
    view.get_by_role("button", name="Evaluate").click()
    expect(
        view.get_by_role("img", name=re.compile("position_error plot along the Table II path"))
    ).to_be_visible()
    image_loaded(page, "#view-trajectories img[data-slot=plot]")
    assert_text(view.locator("[data-slot=position-summary] tbody"), "Straight cables")

    # Jobs: every job of the team, with its status, its full id a link to its details.
    view = open_view(page, "Jobs")
    assert_text(view.locator("table"), "training")
    assert_text(view.locator("table"), "dataset")
    assert_text(view.locator("table"), "scoring")
    # A dataset, two trainings and the two scoring jobs that followed them.
    assert view.locator("tbody tr").filter(has_text="succeeded").count() == 5
    training_id = stack.call("GET", "/api/v1/jobs", params={"kind": "training"}).json()["items"][0][
        "id"
    ]
    view.get_by_role("link", name=training_id).click()
    detail = view.locator("[data-slot=detail]")
    assert_text(detail, training_id)
    assert_text(detail, "made paper-sag version 2")
    assert re.search(rf"#jobs/{training_id}$", page.url)


def test_dashboard_cancels_a_running_job(make_stack: Callable[..., Stack], page: Page) -> None:
    stack = make_stack(workers=1)
    sign_in(page, stack)
    generate_dataset(page, n_train=400, n_check=50)
    start_training(page, "slow", epochs=10_000, mfs=4)
    item = activity(page, "Training slow")
    assert_text(item.locator(".badge"), "running")
    page.wait_for_function(
        "() => { const li = [...document.querySelectorAll('#activity li')].find("
        "li => li.textContent.includes('Training slow'));"
        " return li && /epoch [1-9]/.test(li.textContent); }",
        timeout=TIMEOUT_MS,
    )
    item.get_by_role("button", name=re.compile("Cancel job")).click()
    assert_text(item.locator(".badge"), "cancelled")
    job_id = item.get_attribute("data-job-id")
    assert stack.job(str(job_id))["status"] == "cancelled"
    # The Jobs view shows it too, without a Cancel button (its scoring job, cancelled with it,
    # is a row of its own).
    view = open_view(page, "Jobs")
    row = view.get_by_role("row", name=re.compile(rf"^{job_id} training cancelled"))
    expect(row).to_be_visible()
    assert row.get_by_role("button").count() == 0


def test_dashboard_escapes_what_the_api_returns(
    make_stack: Callable[..., Stack], page: Page
) -> None:
    """Names and descriptions are shown as text: markup in them creates no element."""
    stack = make_stack(workers=1)
    submitted = stack.call(
        "POST",
        "/api/v1/robots/paper/datasets",
        expect=202,
        json={"n_train": 200, "n_check": 20, "seed": 1, "name": PAYLOAD},
    ).json()
    stack.wait_job(submitted["job_id"], ["succeeded"])
    training = stack.call(
        "POST",
        "/api/v1/models",
        expect=202,
        json={
            "name": "escaped",
            "robot_id": "paper",
            "dataset_id": submitted["dataset_id"],
            "anfis": {"epochs": 2, "mfs_per_input": 2},
            "description": PAYLOAD,
        },
    ).json()
    stack.wait_job(training["job_id"], ["succeeded"])
    stack.call("PATCH", "/api/v1/models/escaped", json={"description": PAYLOAD})

    sign_in(page, stack)
    view = open_view(page, "Datasets")
    assert_text(view.get_by_test_id("dataset-name"), PAYLOAD)
    view = open_view(page, "Models")
    assert_text(view.locator("[data-slot=detail] .description"), PAYLOAD)
    assert_text(view.locator("[data-slot=detail] table"), PAYLOAD)
    assert_text(view.locator("#tr-dataset"), PAYLOAD)
    image_loaded(page, "img[data-plot=training_curves]")
    assert page.evaluate("() => window.__xss") is None
    assert page.locator("img[src='x']").count() == 0
    assert page.locator("b").count() == 0


def test_dashboard_files_are_served_by_the_app(make_stack: Callable[..., Stack]) -> None:
    """Every file the page loads (links, scripts, module imports) comes from the app, with the
    Content-Security-Policy; no CDN, no inline script, no HTML parsing of strings in the
    scripts; the allow-list holds exactly what is loaded; unknown assets are 404."""
    from service.dashboard.routes import ASSETS

    stack = make_stack(workers=0)
    page = httpx.get(stack.base_url + "/", timeout=30)  # the page itself needs no token
    assert page.status_code == 200
    assert page.headers["content-type"].startswith("text/html")
    csp = page.headers["content-security-policy"]
    assert "script-src 'self'" in csp and "default-src 'none'" in csp
    html = page.text
    assert not re.search(r"<script(?![^>]*\bsrc=)", html), "inline script"
    assert not re.search(r"""(?:src|href)=["']?(?:https?:)?//""", html), "an external asset"
    wanted = set(re.findall(r'"/dashboard/([^"]+)"', html))
    seen: set[str] = set()
    while wanted - seen:
        name = sorted(wanted - seen)[0]
        seen.add(name)
        answer = stack.call("GET", f"/dashboard/{name}")
        assert answer.headers["content-security-policy"] == csp
        assert answer.headers["x-content-type-options"] == "nosniff"
        if name.endswith(".js"):
            assert answer.headers["content-type"].startswith("text/javascript")
            assert "innerHTML" not in answer.text and "insertAdjacentHTML" not in answer.text
            assert "//" not in "".join(re.findall(r'from\s+"([^"]+)"', answer.text))
            wanted |= {m.removeprefix("./") for m in re.findall(r'from\s+"([^"]+)"', answer.text)}
    assert seen == ASSETS, f"on the allow-list but never loaded: {ASSETS - seen}"
    etag = stack.call("GET", "/dashboard/app.js").headers["etag"]
    stack.call("GET", "/dashboard/app.js", expect=304, headers={"If-None-Match": etag})
    for bad in ("nope.js", "..%2Fapp.py", "index.html.bak"):
        assert (
            stack.call("GET", f"/dashboard/{bad}", expect=404)
            .headers["content-type"]
            .startswith("application/problem+json")
        )


# A user's own robot (issue 24): registered with the form (a typo and a refused value shown at
# their fields), edited into a new revision, from JSON with its warnings shown, archived after
# a confirmation; forms whose defaults follow it (the training's model name, the trajectory's
# path inside its box), custom waypoints, the statics selector, a surrogate's positioning-error
# map, and selects whose chosen label is shown whole.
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
        "floor": "Floor z (m",
    }
    for key, value in values.items():
        form.get_by_label(labels[key]).fill(value)


def import_surrogate(stack: Stack, robot_name: str, name: str) -> None:
    """Version 1 of ``name``: an ANFIS of the robot's sag fitted in this process on a few
    points of its box, registered through the .fis import route."""
    import numpy as np

    from cdpr.anfis import ANFIS
    from cdpr.robot import Robot
    from cdpr.workspace import sample_workspace

    described = stack.call("GET", f"/api/v1/robots/{robot_name}").json()
    robot = Robot.from_dict(
        {key: described[key] for key in ("name", "anchors", "cable", "tension_limits",
                                         "end_effector_mass", "workspace_box")}
    )  # fmt: skip
    data = sample_workspace(robot, 80, sampling="uniform", seed=1)
    ok = np.all(np.isfinite(data.ik.sag_length), axis=1)
    model = ANFIS(mfs_per_input=2, epochs=2).fit(data.points[ok], data.ik.sag_length[ok])
    files = [
        ("files", (f"{name}_out{cable + 1}.fis", text.encode(), "text/plain"))
        for cable, text in enumerate(model.to_fis(name))
    ]
    stack.call(
        "POST", f"/api/v1/models/{name}/versions/import", expect=201,
        data={"robot_id": robot_name}, files=files,
    )  # fmt: skip


def test_your_own_robot_in_the_dashboard(
    make_stack: Callable[..., Stack],
    page: Page,
) -> None:
    stack = make_stack(workers=0)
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
    assert_text(detail, "not set (z = 0 m: min(0, lowest anchor, box bottom))")
    fill_robot_form(form, mass="20", floor="0.5")
    form.get_by_role("button", name="Save revision 2").click()
    assert_text(page.locator("#status"), "Robot camera-rig revision 2 created")
    assert_text(detail.locator("h2").first, "camera-rig revision 2")
    assert_text(detail, "20 kg")
    assert_text(detail, "z = 0.5 m")
    stored = stack.call("GET", "/api/v1/robots/camera-rig").json()
    assert stored["end_effector_mass"] == 20 and stored["floor"] == 0.5

    # The statics selector of the workspace slice; the "Show" select's label is not cut.
    detail.get_by_label("Statics", exact=True).select_option("coupled")
    detail.get_by_role("button", name="Plot workspace").click()
    expect(detail.get_by_role("img", name=re.compile("coupled statics"))).to_be_attached()
    assert page.evaluate(CUT_LABELS, "#view-robots select") == []

    # From JSON: a refused field is listed under the editor; the service's warnings (its
    # physics checks: this box is mostly infeasible) are shown with the robot.
    posted: list[Any] = []

    def record(route: Route) -> None:
        answer = route.fetch()
        if answer.status == 201:
            posted.append(answer.json())
        route.fulfill(response=answer)

    page.route(re.compile(r".*/api/v1/robots$"), record)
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
        assert answer.ok, answer.text()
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
    assert "low-rig" not in listed  # archived by the API: gone from the page's list too
    expect(view.locator("[data-slot=list]")).not_to_contain_text("low-rig")

    # A surrogate of the rig: trained here (small, two epochs) and imported as .fis files, so
    # that no worker is needed.
    import_surrogate(stack, "camera-rig", "camera-rig-sag")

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
    # (decoupled: the rig's default statics is coupled, 20 times the cost over this grid)
    detail.get_by_label("Statics", exact=True).select_option("decoupled")
    detail.get_by_label("Height z (m)").fill("8.5")
    detail.get_by_role("button", name="Plot workspace").click()
    expect(
        detail.get_by_role(
            "img", name="Positioning error of surrogate camera-rig-sag/1 at z ≈ 8.5 m"
        )
    ).to_be_attached()
    image_loaded(page, "img[data-testid=position-error-map]")
    assert page.evaluate(CUT_LABELS, "#view-robots select") == []
