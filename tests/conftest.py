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
def _no_storage_fault_left_behind() -> Iterator[None]:
    """The last storage fault is process state (service.kit.storage.faults, shown by /readyz
    for CDPR_STORAGE_FAULT_SECONDS): a test that fills a disk must not make the next test's
    app look unready."""
    yield
    storage = sys.modules.get("service.kit.storage")
    if storage is not None:
        storage.faults.clear()


@pytest.fixture(autouse=True, scope="session")
def _compiled_kernels_ready() -> None:
    """Compile the numba kernels (or load them from their cache) once, before any test: as
    `cdpr-sag serve` and the worker do at start-up, so that no test's first solve pays the
    compile (tens of seconds on a cold cache) inside a deadline it checks."""
    from cdpr import compiled

    compiled.warm()
