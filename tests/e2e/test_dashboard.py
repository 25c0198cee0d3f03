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
    from playwright.sync_api import Browser, Locator, Page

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
    assert "Name='x'" in first and "Name='sag_1'" in first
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
    # The Jobs view shows it too, without a Cancel button.
    view = open_view(page, "Jobs")
    row = view.locator("tbody tr").filter(has_text="cancelled")
    assert_text(row, "training")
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
