"""A fitted Sugeno rule base as one value: what the estimator learns and a ``.fis`` file holds.

:class:`RuleBase` is the public hand-off between :class:`cdpr.anfis.ANFIS` (``rule_base()``,
``ANFIS.from_rule_base``) and the ``.fis`` reader and writer (:mod:`cdpr.anfis.fis`), so that
neither reaches into the other's private state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cdpr.anfis.membership import MembershipFamily, get_family
from cdpr.types import FloatArray


@dataclass(frozen=True)
class RuleBase:
    """The learned parameters of a first-order Sugeno system with k outputs.

    Attributes
    ----------
    premise : list of (k, M_j, n_params) arrays
        Membership parameters of each input j, per output.
    consequents : (k, R, d + 1) array
        Linear consequents of each rule, per output.
    rules : (R, d) int array
        The membership function of each input in each rule.
    input_range, output_range : (d, 2), (k, 2) arrays
        The span of the training inputs and outputs.
    single_output : bool
        Fitted on a 1-D ``y`` (predictions are then (n,)).
    mf_type : str
        The membership family (:data:`cdpr.anfis.membership.MF_TYPES`).
    """

    premise: list[FloatArray]
    consequents: FloatArray
    rules: NDArray[np.int64]
    input_range: FloatArray
    output_range: FloatArray
    single_output: bool
    mf_type: str

    @property
    def family(self) -> MembershipFamily:
        return get_family(self.mf_type)

    @property
    def n_inputs(self) -> int:
        return int(self.rules.shape[1])

    @property
    def n_outputs(self) -> int:
        return int(self.consequents.shape[0])

    @property
    def n_rules(self) -> int:
        return int(self.rules.shape[0])

    def check(self) -> None:
        """ValueError unless premise, consequents and rules describe one consistent system."""
        check_structure(self.family.n_params, self.premise, self.consequents, self.rules)


def check_structure(
    n_params: int, premise: list[FloatArray], consequents: FloatArray, rules: NDArray[np.int64]
) -> None:
    """ValueError unless premise, consequents and rules describe one consistent system."""

    d = len(premise)
    if d == 0 or consequents.ndim != 3:
        raise ValueError("a model needs at least one input and (k, R, d + 1) consequents")
    k, n_rules, width = consequents.shape
    if width != d + 1 or rules.shape != (n_rules, d):
        raise ValueError(
            f"consequents {consequents.shape} and rules {rules.shape} do not fit {d} inputs"
        )
    for j, p in enumerate(premise):
        if p.ndim != 3 or p.shape[0] != k or p.shape[2] != n_params:
            raise ValueError(f"premise of input {j} must be (k, M, {n_params}), got {p.shape}")
        if rules[:, j].min() < 0 or rules[:, j].max() >= p.shape[1]:
            raise ValueError(f"rules refer to a membership function input {j} does not have")
    if not all(np.isfinite(p).all() for p in premise) or not np.isfinite(consequents).all():
        raise ValueError("model parameters must be finite")
