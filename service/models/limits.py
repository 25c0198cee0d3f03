"""What a model may be to be imported or used: the limits of training, applied everywhere.

A training request asks for at most :data:`~service.models.schemas.MAX_MFS_PER_INPUT`
membership functions per input of the 3 inputs (x, y, z), so at most :data:`MAX_RULES` rules.
An imported ``.fis`` file is held to the same limits before anything is built from it, and so is
every stored version each time it is used (the sag surrogate of IK and trajectories, plots,
``.fis`` export): its document is checked on its sizes first, then rebuilt, checked whole
(ranges, parameters) and made to predict once; a version that fails is refused with a message
(:class:`UnusableModel`) that the caller turns into a 4xx, never a 500 nor an out-of-memory.

Prediction runs in blocks of rows (:func:`predict`): ``ANFIS.predict`` may hold a few
(outputs, rules, rows) float64 arrays at once (the general kernel, which a model whose rules are
not a full grid uses, e.g. an imported ``.fis``; a grid model's fast path,
``cdpr.anfis.predictor``, holds far less), so a block of :func:`prediction_rows` rows keeps
them under :data:`PREDICTION_BLOCK_BYTES` whatever the request's number of poses; memory is then
the block and the (rows, outputs) result.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cdpr.anfis import ANFIS
from cdpr.types import FloatArray
from service.models.schemas import MAX_MFS_PER_INPUT

N_INPUTS = 3
MAX_RULES = MAX_MFS_PER_INPUT**N_INPUTS
MAX_OUTPUTS = 64  # cables; a robot has no more (service.robots.schemas)
PREDICTION_BLOCK_BYTES = 32 * 1024**2
# Peak bytes of ANFIS.predict per row, per rule and output: three (outputs, rules, rows)
# float64 arrays, rounded up so that the traced peak stays below it (docs/benchmarks.md); and
# per row and output for what does not grow with the rules.
PREDICTION_ROW_RULE_BYTES = 32
PREDICTION_ROW_BYTES = 8 * (4 * N_INPUTS + 8)
PROBES_PER_AXIS = 3  # a 3 x 3 x 3 grid over a box: corners, edge and face centres, centre


class UnusableModel(ValueError):
    """A model (or stored version) that this service refuses to use; the message says why."""


def _count(value: Any) -> int:
    return len(value) if isinstance(value, list) else -1


def input_count(columns: Any) -> int | None:
    """The inputs of a model reading ``columns`` of the pose (None: x, y, z): 3, or 3 to 6
    for a platform robot's model (x, y, z and increasing angle columns among 3, 4, 5); None
    for columns no surrogate reads."""
    if columns is None:
        return N_INPUTS
    chosen = [int(c) for c in columns] if isinstance(columns, list | tuple) else []
    angles = chosen[N_INPUTS:]
    valid = chosen[:N_INPUTS] == [0, 1, 2] and angles == sorted(set(angles))
    return len(chosen) if valid and all(3 <= c <= 5 for c in angles) else None


def document_problem(document: Any) -> str | None:
    """Why a stored parameters document (``ANFIS.to_dict`` without history) cannot be used,
    judged on its list lengths only (nothing is built), or None."""
    if not isinstance(document, dict):
        return "its parameters are not a JSON object"
    premise, rules = document.get("premise"), document.get("rules")
    consequents = document.get("consequents")
    n_inputs = input_count(document.get("input_columns"))
    if n_inputs is None:
        return "its `input_columns` are not x, y, z and increasing angle columns (3 to 5)"
    if _count(premise) != n_inputs:
        return f"it has {_count(premise)} inputs; a sag surrogate of them has {n_inputs}"
    n_rules = _count(rules)
    if not 1 <= n_rules <= MAX_RULES:
        return f"it has {n_rules} rules; at most {MAX_RULES} (the training limit)"
    n_outputs = _count(consequents)
    if not 1 <= n_outputs <= MAX_OUTPUTS:
        return f"it has {n_outputs} outputs; 1 to {MAX_OUTPUTS}"
    for j, per_output in enumerate(premise or []):
        functions = _count(per_output[0]) if _count(per_output) >= 1 else -1
        if functions < 0:
            return f"its premise of input {j + 1} is not a list of membership functions"
        if not 1 <= functions <= MAX_MFS_PER_INPUT:
            return (
                f"input {j + 1} has {functions} membership functions; at most "
                f"{MAX_MFS_PER_INPUT} (the training limit)"
            )
    return None


def model_problem(model: ANFIS) -> str | None:
    """Why a built model cannot be used (sizes, ranges, predictions over its own input
    range), or None."""
    n_inputs = input_count(model.input_columns_)
    if n_inputs is None or model.n_features_in_ != n_inputs:
        return f"it has {model.n_features_in_} inputs; a sag surrogate of them has {n_inputs}"
    if model.n_rules_ > MAX_RULES:
        return f"it has {model.n_rules_} rules; at most {MAX_RULES} (the training limit)"
    counts = [int(p.shape[1]) for p in model.premise_]
    if max(counts) > MAX_MFS_PER_INPUT:
        return (
            f"it has {counts} membership functions per input; at most "
            f"{MAX_MFS_PER_INPUT} (the training limit)"
        )
    inputs, outputs = np.asarray(model.input_range_), np.asarray(model.output_range_)
    if (
        inputs.shape != (n_inputs, 2)
        or not np.isfinite(inputs).all()
        or np.any(inputs[:, 0] >= inputs[:, 1])
    ):
        return f"its input ranges must be {n_inputs} finite [low high], low < high"
    if (
        outputs.shape != (model.n_outputs_, 2)
        or not np.isfinite(outputs).all()
        or np.any(outputs[:, 0] > outputs[:, 1])
    ):
        return "its output ranges must be finite [low high], low <= high, one per output"
    return prediction_problem(model, inputs[:, 0], inputs[:, 1], "its input range")


def probes(low: ArrayLike, high: ArrayLike) -> FloatArray:
    """(27, 3) points of a box: a 3 x 3 x 3 grid from ``low`` to ``high`` (3^d, d) for a box
    of d inputs."""
    axes = [
        np.linspace(a, b, PROBES_PER_AXIS)
        for a, b in zip(np.asarray(low, dtype=float), np.asarray(high, dtype=float), strict=True)
    ]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes))


def prediction_problem(model: ANFIS, low: ArrayLike, high: ArrayLike, where: str) -> str | None:
    """None if the model predicts finite values on a grid of the box [low, high]."""
    points = probes(low, high)
    with np.errstate(all="ignore"):
        predicted = predict(model, points)
    bad = ~np.isfinite(predicted).all(axis=1)
    if bad.any():
        point = ", ".join(f"{value:g}" for value in points[np.argmax(bad)])
        return (
            f"it predicts a value that is not finite at ({point}) m, in {where} (a "
            "coefficient or membership parameter too large for float64)"
        )
    return None


def rebuild(document: Any) -> ANFIS:
    """The model of a stored document, checked (:func:`document_problem`, then
    :func:`model_problem`); UnusableModel saying why not."""
    problem = document_problem(document)
    if problem is not None:
        raise UnusableModel(problem)
    try:
        model = ANFIS.from_dict(document)
    except (ValueError, KeyError, TypeError, IndexError) as error:
        reason = str(error) if isinstance(error, ValueError) else f"missing {error}"
        raise UnusableModel(f"its parameters cannot be read: {reason}") from None
    problem = model_problem(model)
    if problem is not None:
        raise UnusableModel(problem)
    return model


def prediction_rows(model: ANFIS, budget: int | None = None) -> int:
    """Rows per block so that one block of ``model.predict`` stays under ``budget`` bytes
    (default :data:`PREDICTION_BLOCK_BYTES`); at least 1."""
    per_row = model.n_outputs_ * (PREDICTION_ROW_RULE_BYTES * model.n_rules_ + PREDICTION_ROW_BYTES)
    return max(1, int(budget if budget is not None else PREDICTION_BLOCK_BYTES) // per_row)


def predict(model: ANFIS, X: ArrayLike) -> FloatArray:
    """``model.predict(X)`` as (n, outputs), block by block (:func:`prediction_rows`). X is
    the model's inputs, or a platform robot's 6-number poses (n, 6), of which a model with
    ``input_columns_`` reads its columns."""
    points = np.asarray(X, dtype=np.float64)
    columns = model.input_columns_
    if columns is not None and points.ndim == 2 and points.shape[1] == 6:
        points = points[:, list(columns)]
    rows = prediction_rows(model)
    if points.ndim != 2 or points.shape[0] <= rows:
        out = np.asarray(model.predict(points), dtype=np.float64)
        return np.ascontiguousarray(out.reshape(out.shape[0], -1))
    result = np.empty((points.shape[0], model.n_outputs_))
    for start in range(0, points.shape[0], rows):
        block = np.asarray(model.predict(points[start : start + rows]), dtype=np.float64)
        result[start : start + rows] = block.reshape(block.shape[0], -1)
    return result


class Blocked:
    """A model whose ``predict`` runs in blocks (:func:`predict`), for code that takes any
    ``cdpr.surrogate.SagModel`` (the plots)."""

    def __init__(self, model: ANFIS) -> None:
        self.model = model

    @property
    def input_columns_(self) -> tuple[int, ...] | None:
        """The pose columns the model reads (``cdpr.surrogate.model_inputs``)."""
        return self.model.input_columns_

    def predict(self, X: ArrayLike) -> FloatArray:
        return predict(self.model, X)
