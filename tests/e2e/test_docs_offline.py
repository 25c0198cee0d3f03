"""/docs (Swagger UI) and /redoc (ReDoc) render on a machine without internet: every asset
comes from the service, under a Content-Security-Policy, with the browser's network limited to
the service (Playwright routes abort every other request)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import TYPE_CHECKING

import pytest

from service.dashboard.docs import DOCS_CSP
from tests.e2e.harness import Stack
from tests.e2e.test_dashboard import TIMEOUT_MS, browser, snap  # noqa: F401 (fixture)

if TYPE_CHECKING:
    from playwright.sync_api import Browser

# ReDoc shows Redocly's logo from its CDN in the menu's footer; the CSP refuses it (the request
# never leaves the browser) and ReDoc drops the image on the error: the one message expected.
REDOC_LOGO = "https://cdn.redoc.ly/redoc/logo-mini.svg"

pytestmark = pytest.mark.e2e


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    """One API (embedded SQLite, no worker) for the file: its tests only read."""
    served = Stack(tmp_path_factory.mktemp("docs-stack"))
    try:
        served.start_api()
        yield served
    finally:
        served.stop()


@pytest.mark.parametrize(
    ("path", "rendered"),
    [
        ("/docs", ".swagger-ui .opblock-summary-path"),
        ("/redoc", "[role=navigation] li, .api-content h2"),
    ],
)
def test_the_api_docs_render_offline(
    stack: Stack,
    browser: Browser,  # noqa: F811
    path: str,
    rendered: str,
) -> None:
    context = browser.new_context(viewport={"width": 1300, "height": 900})
    context.set_default_timeout(TIMEOUT_MS)
    outside: list[str] = []

    def only_the_service(route: object) -> None:
        url = route.request.url  # type: ignore[attr-defined]
        if url.startswith(stack.base_url) or url.startswith(("blob:", "data:")):
            route.continue_()  # type: ignore[attr-defined]
        else:
            outside.append(url)
            route.abort()  # type: ignore[attr-defined]

    context.route("**/*", only_the_service)
    page = context.new_page()
    problems: list[str] = []
    page.on("pageerror", lambda error: problems.append(str(error)))
    page.on(
        "console",
        lambda message: (
            problems.append(message.text)
            if message.type == "error" and REDOC_LOGO not in message.text
            else None
        ),
    )
    response = page.goto(stack.base_url + path)
    assert response is not None and response.status == 200
    assert response.headers["content-security-policy"] == DOCS_CSP
    page.locator(rendered).first.wait_for(state="visible")
    assert page.get_by_text(re.compile("/api/v1/robots/\\{robot_id\\}/ik")).count() > 0 or (
        page.get_by_text("Inverse Kinematics").count() > 0
    )
    snap(page, f"docs{path.replace('/', '_')}")
    context.close()
    assert outside == [], f"requests outside the service: {outside}"
    assert problems == [], problems


def test_the_docs_assets_are_an_allow_list(stack: Stack) -> None:
    for name in (
        "swagger-ui-bundle.js",
        "swagger-ui.css",
        "redoc.standalone.js",
        "swagger-init.js",
    ):
        answer = stack.call("GET", f"/docs/assets/{name}")
        assert answer.headers["content-security-policy"] == DOCS_CSP
        assert len(answer.content) > 100
    stack.call("GET", "/docs/assets/..%2Fcore.py", expect=404)
    page = stack.call("GET", "/docs").text
    assert not re.search(r"<script(?![^>]*\bsrc=)", page), "inline script"
    assert not re.search(r"""(?:src|href)=["']?(?:https?:)?//""", page), "an external asset"
