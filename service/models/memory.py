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

So it no longer grows with the rules times the rows, only with the rows through the data
itself. The factors are rounded up from the peak of traced allocations (tracemalloc, 2 epochs,
2,000 to 60,000 rows, 8 to 216 rules, 2 to 4 outputs, every method and family: the estimate is
1.1 to 2.4 times it; tests/service/test_models.py); the peak RSS of 1,000,000 rows of 27 rules
and 4 outputs rose by 66 MB during the fit (bench/anfis.py measures it). For example (gbell,
hybrid, 4 cables): 1,000,000 rows of 27 rules are estimated at 230 MB (9.4 GB measured before
fits ran in blocks), 20,000 rows of 216 rules at 135 MB, 1,000,000 rows of 1,000 rules at
1.8 GB; the paper's dataset (3,998 + 1,001 rows, 27 rules) at 42 MB.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from cdpr.anfis import training
from cdpr.anfis.membership import get_family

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
