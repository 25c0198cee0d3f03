"""The dashboard with a platform robot: the `cogiro` preset created from the Robots view, its
anchors beside their attachments, and its platform and cables drawn on the workspace slice."""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TYPE_CHECKING

import pytest

from tests.e2e.harness import Stack
from tests.e2e.test_dashboard import (  # noqa: F401 (fixtures)
    assert_text,
    browser,
    open_view,
    page,
    sign_in,
)

if TYPE_CHECKING:
    from playwright.sync_api import Page

pytestmark = pytest.mark.e2e


def test_a_platform_robot_in_the_dashboard(
    make_stack: Callable[..., Stack],
    page: Page,  # noqa: F811
) -> None:
    stack = make_stack(workers=0)
    sign_in(page, stack)
    view = open_view(page, "Robots")
    view.get_by_label("Preset").select_option("cogiro")
    view.get_by_role("button", name="Create robot").click()
    assert_text(page.locator("#status"), re.compile(r"Robot cogiro revision \d+ created"))
    detail = view.locator("[data-slot=detail]")
    assert_text(detail, "rigid, 8 attachments")
    assert_text(detail.locator("table"), "attachments b_i")
    workspace = detail.get_by_role("img", name=re.compile("Workspace slice at z = "))
    assert "The platform is drawn" in (workspace.get_attribute("aria-label") or "")
    outline = workspace.get_by_test_id("platform-outline")
    points = (outline.get_attribute("points") or "").split()
    assert 4 <= len(points) <= 8  # the hull of the 8 attachment points seen from above
    assert workspace.locator("line.ws-cable").count() == 8
