"""Writing MATLAB ``.fis`` texts from a :class:`~cdpr.anfis.rule_base.RuleBase` (the format is
described in :mod:`cdpr.anfis.fis`, which also reads them)."""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from cdpr.anfis.rule_base import RuleBase


def _num(x: float) -> str:
    return repr(float(x))


def _vector(values: Sequence[float] | np.ndarray) -> str:
    return "[" + " ".join(_num(v) for v in values) + "]"


SAG_INPUTS = ("x", "y", "z")


def default_names(n_inputs: int, n_outputs: int) -> tuple[list[str], list[str]]:
    """Variable names of a ``.fis`` file: a sag surrogate's (3 inputs) are ``x``, ``y``, ``z``
    (the end effector's position, m) and ``sag_1``, ``sag_2``, … (m); other models get
    ``input1``, … and ``output1``, …"""
    if n_inputs == len(SAG_INPUTS):
        return list(SAG_INPUTS), [f"sag_{o + 1}" for o in range(n_outputs)]
    return [f"input{j + 1}" for j in range(n_inputs)], [f"output{o + 1}" for o in range(n_outputs)]


def write_texts(
    rule_base: RuleBase,
    name: str = "anfis",
    *,
    input_names: Sequence[str] | None = None,
    output_names: Sequence[str] | None = None,
    statics: str | None = None,
) -> list[str]:
    """The ``.fis`` text of each output of a rule base.

    Inputs and outputs are named by ``input_names`` and ``output_names`` (default
    :func:`default_names`: ``x``, ``y``, ``z`` and ``sag_<cable>`` for a sag surrogate); their
    ``Range`` is the span of the training data, in the data's units (metres for the sag).

    ``statics`` is given for a model with a target (:attr:`ANFIS.target_`,
    :mod:`cdpr.anfis.targets`: the statics of its data), whose rule base is exported: each file
    computes ln(H / 1 N) of its cable (outputs ``ln_H_<cable>`` by default), not the sag; the
    sag follows from H by the projection and catenary of
    :class:`~cdpr.anfis.targets.HorizontalForce`, which a ``.fis`` file cannot hold (a file
    read back is a rule base without a target).
    """
    family = rule_base.family
    d = rule_base.n_inputs
    n_rules = rule_base.n_rules
    n_outputs = rule_base.n_outputs
    inputs, outputs = default_names(d, n_outputs)
    if statics is not None:
        outputs = [f"ln_H_{o + 1}" for o in range(n_outputs)]
    inputs = list(input_names) if input_names is not None else inputs
    outputs = list(output_names) if output_names is not None else outputs
    if len(inputs) != d or len(outputs) != n_outputs:
        raise ValueError(
            f"`input_names` and `output_names` need {d} and {n_outputs} "
            f"names, got {len(inputs)} and {len(outputs)}"
        )
    for label in (*inputs, *outputs):
        if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", label):
            raise ValueError(
                f"a `.fis` variable name is a letter then letters, digits or `_`, got {label!r}"
            )
    texts = []
    for o in range(n_outputs):
        system = f"{name}_out{o + 1}" if n_outputs > 1 else name
        lines = (
            []
            if statics is None
            else [
                f"% The output is ln(H / 1 N), H the horizontal force of cable {o + 1} (N); its",
                "% sag follows from H through the catenary after H is projected onto the",
                "% equilibrium of the data's statics (cdpr.anfis.targets.HorizontalForce).",
                f"% statics: {statics}",
            ]
        )
        lines += [
            "[System]",
            f"Name='{system}'",
            "Type='sugeno'",
            "Version=2.0",
            f"NumInputs={d}",
            "NumOutputs=1",
            f"NumRules={n_rules}",
            "AndMethod='prod'",
            "OrMethod='probor'",
            "ImpMethod='prod'",
            "AggMethod='sum'",
            "DefuzzMethod='wtaver'",
        ]
        for j, params in enumerate(rule_base.premise):
            lines += [
                "",
                f"[Input{j + 1}]",
                f"Name='{inputs[j]}'",
                f"Range={_vector(rule_base.input_range[j])}",
                f"NumMFs={params.shape[1]}",
            ]
            for m, p in enumerate(params[o]):
                matlab = _vector(p[list(family.matlab_order)])
                lines.append(f"MF{m + 1}='in{j + 1}mf{m + 1}':'{family.matlab_name}',{matlab}")
        lines += [
            "",
            "[Output1]",
            f"Name='{outputs[o]}'",
            f"Range={_vector(rule_base.output_range[o])}",
            f"NumMFs={n_rules}",
        ]
        for r in range(n_rules):
            lines.append(
                f"MF{r + 1}='out1mf{r + 1}':'linear',{_vector(rule_base.consequents[o, r])}"
            )
        lines += ["", "[Rules]"]
        for r in range(n_rules):
            antecedent = " ".join(str(int(i) + 1) for i in rule_base.rules[r])
            lines.append(f"{antecedent}, {r + 1} (1) : 1")
        texts.append("\n".join(lines) + "\n")
    return texts
