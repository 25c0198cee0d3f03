"""The training-memory estimate follows the blocked fit: a million rows train under the
default limit, the estimate grows with the rows only through the data's own arrays, and it
stays above what a fit in several blocks allocates."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from cdpr.anfis import ANFIS
from service.kit.settings import Settings
from service.models import memory
from service.models.schemas import AnfisSettings


def _paper(n_train: int, method: str = "hybrid", mfs: int = 3) -> int:
    return memory.training_bytes(
        n_train=n_train, n_check=0, n_outputs=4, mfs_per_input=mfs, mf_type="gauss", method=method
    )


@pytest.mark.parametrize("method", ["hybrid", "lm", "backprop"])
def test_a_million_rows_of_the_paper_train_under_the_default_limit(method: str) -> None:
    default = Settings.model_fields["max_training_bytes"].default
    assert _paper(1_000_000, method) < 1024**3 < default
    anfis = AnfisSettings(mfs_per_input=3, mf_type="gauss", method=method, init="grid")
    assert (
        memory.memory_problem(anfis, n_train=1_000_000, n_check=100_000, n_outputs=4, limit=default)
        is None
    )


def test_the_estimate_grows_with_the_rows_only_through_the_data() -> None:
    per_row = memory.DATA_COPIES * 8 * (3 + 4)
    grown = _paper(1_000_000) - _paper(100_000)
    assert grown == pytest.approx(900_000 * per_row, rel=1e-6)


def test_the_estimate_is_above_a_fit_in_several_blocks() -> None:
    n = 40_000  # 27 rules, 4 outputs: 7 blocks
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (n, 3))
    Y = np.sin(X @ rng.normal(size=(3, 4)))
    tracemalloc.start()
    try:
        ANFIS(mfs_per_input=3, mf_type="gauss", epochs=2).fit(X, Y)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    estimate = _paper(n)
    assert 0.4 * estimate < peak < estimate, (peak, estimate)
