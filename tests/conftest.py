"""Shared by every test package."""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    # Starlette's TestClient drives apps through httpx and now suggests httpx2 instead; httpx is
    # what the project depends on, so the suggestion is noise.
    config.addinivalue_line("filterwarnings", "ignore:Using `httpx` with `starlette.testclient`")
