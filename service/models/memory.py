"""How much memory a training job's fit takes, estimated before it is queued.

``cdpr.anfis.ANFIS.fit`` runs every pass over the data block by block
(``cdpr.anfis.training.block_rows``: as many rows as keep one block's arrays under
``cdpr.anfis.training.BLOCK_BYTES``, 64 MiB, or all rows if fewer), so its peak is

- one block: ``training.row_bytes`` per row (firing strengths, rule outputs, the design matrix
  of the consequents, memberships and derivatives of one block), times 0.9 with ``hybrid``,
  1.3 with ``lm`` (its Jacobian and its projection), 0.7 with ``backprop``;
- the normal equations of the consequents, per output three (4 rules)² float64 matrices (the
  sum, the ridged system, the solver's copy), none with ``backprop``; with ``lm`` also its
  (4 rules x parameters) and (parameters)² products;
- the dataset's own arrays as loaded (every row, 3 + outputs float64, about 3 copies: the
  arrays, the fit's transposed targets, the metrics' predictions);
- ``init="fcm"``: 512 bytes per training row (fuzzy c-means, once for every output).

So it grows with the rows only through the data itself, not with the rules times the rows.
The factors are rounded up from the peak of traced allocations, so that the estimate stays
above it (tests/service/test_models.py holds it there; bench/anfis.py measures the fit's
peak, docs/benchmarks.md has the figures).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from cdpr.anfis import training
from cdpr.anfis.membership import get_family
from service.models.schemas import AnfisSettings

BLOCK_FACTOR = {"hybrid": 0.9, "lm": 1.3, "backprop": 0.7}
NORMAL_COPIES = {"hybrid": 3, "lm": 3, "backprop": 0}
LM_COPIES = 4  # (size x P) products and (P x P) systems of the Levenberg–Marquardt step
DATA_COPIES = 3
FCM_ROW_BYTES = 512


def mfs_of(mfs_per_input: int | Sequence[int], n_inputs: int = 3) -> list[int]:
    """The count of membership functions of every input."""
    if isinstance(mfs_per_input, int):
        return [mfs_per_input] * n_inputs
    return [int(count) for count in mfs_per_input]


def training_bytes(
    *,
    n_train: int,
    n_check: int,
    n_outputs: int,
    mfs_per_input: int | Sequence[int],
    mf_type: str,
    method: str,
    init: str = "grid",
) -> int:
    """Estimated peak memory of fitting on ``n_train`` rows (checking on ``n_check``), bytes."""
    counts = mfs_of(mfs_per_input)
    n_params = get_family(mf_type).n_params
    rows = min(max(n_train, n_check, 1), training.block_rows(n_outputs, counts, n_params))
    block = BLOCK_FACTOR[method] * rows * training.row_bytes(n_outputs, counts, n_params)
    size = (len(counts) + 1) * math.prod(counts)  # unknowns of one output's least squares
    premise = n_params * sum(counts)
    normal = NORMAL_COPIES[method] * size * size
    if method == "lm":
        normal += LM_COPIES * (size * premise + premise * premise)
    data = DATA_COPIES * 8 * (n_train + n_check) * (3 + n_outputs)
    fcm = FCM_ROW_BYTES * n_train if init == "fcm" else 0
    return int(block + 8 * n_outputs * normal + data + fcm)


def human(n_bytes: float) -> str:
    """``4.0 GiB``, ``912.5 MiB``, ``64.0 KiB``: what a message shows."""
    for unit, size in (("GiB", 1024**3), ("MiB", 1024**2)):
        if n_bytes >= size:
            return f"{n_bytes / size:.1f} {unit}"
    return f"{n_bytes / 1024:.1f} KiB"


def training_memory(anfis: AnfisSettings, *, n_train: int, n_check: int, n_outputs: int) -> int:
    """Estimated peak bytes of the fit of ``anfis``."""
    return training_bytes(
        n_train=n_train,
        n_check=n_check,
        n_outputs=n_outputs,
        mfs_per_input=anfis.mfs_per_input,
        mf_type=anfis.mf_type,
        method=anfis.method,
        init=anfis.init,
    )


def memory_problem(
    anfis: AnfisSettings, *, n_train: int, n_check: int, n_outputs: int, limit: int
) -> str | None:
    """Why the fit of ``anfis`` on such a dataset is refused, or None if it fits ``limit``."""
    needed = training_memory(anfis, n_train=n_train, n_check=n_check, n_outputs=n_outputs)
    if needed <= limit:
        return None
    rules = math.prod(mfs_of(anfis.mfs_per_input))
    return (
        f"`anfis.mfs_per_input` = {anfis.mfs_per_input} gives {rules} rules; fitting "
        f"them ({anfis.method}, {anfis.mf_type}) on {n_train:,} training + "
        f"{n_check:,} checking rows of {n_outputs} cables needs about "
        f"{human(needed)} ({needed:,} bytes), more than the limit of "
        f"{human(limit)} ({limit:,} bytes, CDPR_MAX_TRAINING_BYTES): use fewer "
        f"membership functions or a smaller dataset"
    )
