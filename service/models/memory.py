"""How much memory a training job's fit takes, estimated before it is queued.

``cdpr.anfis.ANFIS.fit`` holds several (outputs, rules, rows) float64 arrays at once (the
normalised firing strengths, the rule outputs, the (outputs, 4 rules, rows) design matrix of
the consequents' least squares, one grid contraction of the Jacobian), per-membership-function
arrays of (outputs, functions, rows) (memberships, their derivatives, the Jacobian) and, with
the least squares, two (outputs, 4 rules, 4 rules) normal-equation matrices. Its peak is linear
in the training rows and in the outputs. The factors below are bytes per output, measured as
the peak RSS increase of ``fit`` (``resource.getrusage``, a fresh process per run, 2–5 epochs,
5,000–1,000,000 rows, 8–1,000 rules, 1–8 outputs, every method and membership family) and
rounded up so that the estimate is above every measurement (1.1–1.5 times it with ``hybrid``
and ``lm``, up to 1.8 times with ``backprop``):

- per row and rule: 52 bytes (6.5 float64) with ``hybrid`` and ``lm``, 26 with ``backprop``;
- per row and membership function (3 M of them for M per input): 32 + 32 p bytes with
  ``hybrid``, 64 + 40 p with ``lm``, 48 + 20 p with ``backprop``, p the function's parameters
  (2 ``gauss``, 3 ``gbell``, 4 ``gauss2``);
- per rule squared: 272 bytes with ``hybrid`` and ``lm`` (the normal equations), none with
  ``backprop``;
- the evaluation of checking rows and of the metrics, in blocks of 8,192 rows: 16 bytes per
  rule and block row;
- the dataset's own arrays as loaded (every row, 3 + outputs float64, about 3 copies);
- ``init="fcm"``: 512 bytes per training row (fuzzy c-means, once for every output).

For example (gbell, hybrid, 4 cables, no checking rows): 20,000 rows of 27 rules measured
190 MB (estimate 223 MB), of 216 rules 1.05 GB (1.25 GB), of 1,000 rules 5.1 GB (6.1 GB);
1,000,000 rows of 27 rules 9.4 GB (10.4 GB). The dataset of the paper (3,998 + 1,001 rows,
27 rules) is estimated at 49 MB.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from cdpr.anfis.membership import get_family

ROW_RULE_BYTES = {"hybrid": 52, "lm": 52, "backprop": 26}
ROW_MF_BYTES = {"hybrid": (32, 32), "lm": (64, 40), "backprop": (48, 20)}  # base, per parameter
RULE_SQUARED_BYTES = {"hybrid": 272, "lm": 272, "backprop": 0}
EVALUATION_BLOCK = 8192  # rows per block of cdpr.anfis.engine.evaluate
EVALUATION_BYTES = 16  # per rule and block row
DATA_COPIES = 3
FCM_ROW_BYTES = 512


def mfs_of(mfs_per_input: int | Sequence[int], n_inputs: int = 3) -> list[int]:
    """The count of membership functions of every input."""
    if isinstance(mfs_per_input, int):
        return [mfs_per_input] * n_inputs
    return [int(count) for count in mfs_per_input]


def training_bytes(*, n_train: int, n_check: int, n_outputs: int,
                   mfs_per_input: int | Sequence[int], mf_type: str, method: str,
                   init: str = "grid") -> int:
    """Estimated peak memory of fitting on ``n_train`` rows (checking on ``n_check``), bytes."""
    counts = mfs_of(mfs_per_input)
    rules = math.prod(counts)
    functions = sum(counts)
    base, per_parameter = ROW_MF_BYTES[method]
    per_function = base + per_parameter * get_family(mf_type).n_params
    per_output = (n_train * (ROW_RULE_BYTES[method] * rules + per_function * functions)
                  + RULE_SQUARED_BYTES[method] * rules * rules
                  + EVALUATION_BYTES * rules * min(EVALUATION_BLOCK, max(n_train, n_check)))
    data = DATA_COPIES * 8 * (n_train + n_check) * (3 + n_outputs)
    fcm = FCM_ROW_BYTES * n_train if init == "fcm" else 0
    return int(n_outputs * per_output + data + fcm)


def human(n_bytes: float) -> str:
    """``4.0 GiB``, ``912.5 MiB``, ``64.0 KiB``: what a message shows."""
    for unit, size in (("GiB", 1024**3), ("MiB", 1024**2)):
        if n_bytes >= size:
            return f"{n_bytes / size:.1f} {unit}"
    return f"{n_bytes / 1024:.1f} KiB"
