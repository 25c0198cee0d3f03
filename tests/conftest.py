"""Shared by every test package."""

from __future__ import annotations

import sys
from collections.abc import Iterator

import pytest


def pytest_configure(config: pytest.Config) -> None:
    # Starlette's TestClient drives apps through httpx and now suggests httpx2 instead; httpx is
    # what the project depends on, so the suggestion is noise.
    config.addinivalue_line("filterwarnings", "ignore:Using `httpx` with `starlette.testclient`")


@pytest.fixture(autouse=True)
def _no_storage_fault_left_over() -> Iterator[None]:
    """A full storage a test simulated (``service.kit.storage.faults``, this process's record of
    a refused write) ends with the test: else `/readyz` of the next tests says `full`."""
    yield
    storage = sys.modules.get("service.kit.storage")
    if storage is not None:
        storage.faults.clear()
