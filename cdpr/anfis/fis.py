"""MATLAB Fuzzy Logic Toolbox ``.fis`` files: one first-order Sugeno system per output.

Written and read: ``[System]`` with ``Type='sugeno'``, product AND, weighted-average
defuzzification; ``[InputN]`` sections with ``gbellmf``, ``gaussmf`` or ``gauss2mf`` (one family
for the whole system, parameters in MATLAB's order); ``[Output1]`` with one ``linear`` (or
``constant``) function per rule; ``[Rules]`` lines ``i1 i2 ... , o (weight) : connection``.
Numbers are written with Python's shortest round-trip ``repr`` so a file read back is exact.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from cdpr.anfis.fis_checks import FisError, check_text
from cdpr.anfis.membership import FAMILIES
from cdpr.anfis.model import ANFIS
from cdpr.anfis.rule_base import RuleBase

_MATLAB_TO_FAMILY = {f.matlab_name: f for f in FAMILIES.values()}
_SECTION = re.compile(r"^\[(\w+)\]\s*$")
_MF = re.compile(r"^MF(\d+)\s*=\s*'([^']*)'\s*:\s*'([^']*)'\s*,\s*\[([^\]]*)\]\s*$")
_RULE = re.compile(r"^([-\d\s.]+),([-\d\s.]+)\(([-\d\s.eE+]+)\)\s*:\s*(\d+)\s*$")


def to_fis_texts(
    model: ANFIS,
    name: str = "anfis",
    *,
    input_names: Sequence[str] | None = None,
    output_names: Sequence[str] | None = None,
) -> list[str]:
    """The ``.fis`` text of each output of a fitted model: :meth:`ANFIS.to_fis`
    (:func:`cdpr.anfis.fis_text.write_texts` has the names and the target's export)."""
    return model.to_fis(name, input_names=input_names, output_names=output_names)


def write_fis(model: ANFIS, directory: str | Path, name: str = "anfis") -> list[Path]:
    """Write ``<name>.fis`` (one output) or ``<name>_out<i>.fis`` per output; return the paths."""
    folder = Path(directory)
    folder.mkdir(parents=True, exist_ok=True)
    texts = to_fis_texts(model, name=name)
    paths = []
    for o, text in enumerate(texts):
        path = folder / (f"{name}_out{o + 1}.fis" if len(texts) > 1 else f"{name}.fis")
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths


def read_fis(paths: str | Path | Sequence[str | Path]) -> ANFIS:
    """Load one ``.fis`` file (a single-output model) or several (one output each)."""
    if isinstance(paths, str | Path):
        return from_fis_texts([Path(paths).read_text(encoding="utf-8")], single_output=True)
    return from_fis_texts([Path(p).read_text(encoding="utf-8") for p in paths])


LN_H_OUTPUT = re.compile(r"^ln_H_[1-9][0-9]*$")


def output_names(texts: Sequence[str]) -> list[str]:
    """The name of each text's output (``[Output1] Name``; empty if it has none)."""
    return [_keys(_sections(text).get("Output1", [])).get("Name", "") for text in texts]


_STATICS_LINE = re.compile(r"^%\s*statics:\s*(decoupled|coupled)\s*$", re.MULTILINE)


def stated_statics(texts: Sequence[str]) -> str | None:
    """The statics a horizontal-force model's files say their data had (the ``% statics:``
    comment its export writes), if every file says the same; else None."""
    found = {match.group(1) for text in texts for match in _STATICS_LINE.finditer(text)}
    return found.pop() if len(found) == 1 else None


def is_horizontal_force(texts: Sequence[str]) -> bool:
    """True if every file's output is ``ln_H_<cable>``: the rule base of a model with the
    target ``horizontal_force`` (:mod:`cdpr.anfis.targets`), which a reader gives that target
    again from the robot and statics it is for."""
    names = output_names(texts)
    return bool(names) and all(LN_H_OUTPUT.match(name) for name in names)


def _sections(text: str) -> dict[str, list[str]]:
    sections: dict[str, list[str]] = {}
    current: list[str] | None = None
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith(("%", "#")):
            continue
        match = _SECTION.match(line)
        if match:
            current = sections.setdefault(match.group(1), [])
        elif current is None:
            raise ValueError(f"`.fis` line outside a section: {raw!r}")
        else:
            current.append(line)
    return sections


def _keys(lines: list[str]) -> dict[str, str]:
    out = {}
    for line in lines:
        if "=" in line and not _MF.match(line):
            key, value = line.split("=", 1)
            out[key.strip()] = value.strip().strip("'")
    return out


def _floats(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.replace(",", " ").split()], dtype=float)


_Parsed = tuple[str, list[np.ndarray], np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _parse(text: str, max_rules: int | None = None, max_mfs: int | None = None) -> _Parsed:
    """(family, premise per input (M_j, n_params), rules (R, d), consequents (R, d + 1),
    input ranges (d, 2), output range (2,)) of one ``.fis`` text, every field checked first
    (:func:`cdpr.anfis.fis_checks.check_text`)."""
    check_text(text, max_rules=max_rules, max_mfs=max_mfs)
    sections = _sections(text)
    if "System" not in sections or "Rules" not in sections:
        raise ValueError("a `.fis` file needs [System] and [Rules] sections")
    system = _keys(sections["System"])
    expected = {"Type": "sugeno", "NumOutputs": "1", "AndMethod": "prod", "DefuzzMethod": "wtaver"}
    for key, value in expected.items():
        if system.get(key, value).lower() != value:
            raise ValueError(f"`.fis` `{key}` must be {value!r}, got {system.get(key)!r}")
    n_inputs = int(system["NumInputs"])
    family_names: set[str] = set()
    premise: list[np.ndarray] = []
    ranges = []
    for j in range(n_inputs):
        lines = sections.get(f"Input{j + 1}")
        if lines is None:
            raise ValueError(f"`.fis` file lacks section [Input{j + 1}]")
        mfs = sorted(
            (int(m.group(1)), m.group(3), _floats(m.group(4))) for m in map(_MF.match, lines) if m
        )
        if len(mfs) != int(_keys(lines).get("NumMFs", len(mfs))):
            raise ValueError(f"[Input{j + 1}] `NumMFs` does not match its MF lines")
        params = []
        for _, kind, values in mfs:
            family = _MATLAB_TO_FAMILY.get(kind)
            if family is None:
                raise ValueError(
                    f"input MF type must be one of {sorted(_MATLAB_TO_FAMILY)}, got {kind!r}"
                )
            if values.size != family.n_params:
                raise ValueError(f"{kind} needs {family.n_params} parameters, got {values.size}")
            family_names.add(family.name)
            internal = np.empty(family.n_params)
            internal[list(family.matlab_order)] = values
            params.append(internal)
        premise.append(np.array(params))
        ranges.append(_floats(_keys(lines).get("Range", "[0 1]").strip("[]")))
    if len(family_names) != 1:
        raise ValueError(f"every input must use one MF type, got {sorted(family_names)}")
    outputs = []
    out_lines = sections.get("Output1", [])
    for m in sorted(
        (int(m.group(1)), m.group(3), _floats(m.group(4))) for m in map(_MF.match, out_lines) if m
    ):
        _, kind, values = m
        if kind == "constant" and values.size == 1:
            values = np.concatenate([np.zeros(n_inputs), values])
        elif kind != "linear" or values.size != n_inputs + 1:
            raise ValueError(
                f"output MFs must be linear with {n_inputs + 1} parameters, got {kind!r}"
            )
        outputs.append(values)
    rules, consequents = [], []
    for line in sections["Rules"]:
        match = _RULE.match(line)
        if match is None:
            raise ValueError(f"cannot read rule line {line!r}")
        antecedent = _floats(match.group(1)).astype(int)
        output = int(_floats(match.group(2))[0])
        weight, connection = float(match.group(3)), int(match.group(4))
        if antecedent.size != n_inputs or np.any(antecedent <= 0):
            raise ValueError(f"rule {line!r} must name one MF (>= 1) for each of {n_inputs} inputs")
        if weight != 1.0 or connection != 1:
            raise ValueError(f"rule {line!r}: only weight 1 and AND (1) are supported")
        if not 1 <= output <= len(outputs):
            raise ValueError(f"rule {line!r} names output MF {output} of {len(outputs)}")
        rules.append(antecedent - 1)
        consequents.append(outputs[output - 1])
    out_range = _floats(_keys(out_lines).get("Range", "[0 1]").strip("[]"))
    return (
        family_names.pop(),
        premise,
        np.array(rules, dtype=np.int64),
        np.array(consequents),
        np.array(ranges),
        out_range,
    )


def from_fis_texts(
    texts: Sequence[str],
    *,
    single_output: bool = False,
    max_rules: int | None = None,
    max_mfs: int | None = None,
) -> ANFIS:
    """A fitted :class:`~cdpr.anfis.ANFIS` from ``.fis`` texts, one output per text.

    All texts must share the structure (membership family, functions per input, rule list).
    A text refused raises :class:`~cdpr.anfis.fis_checks.FisError` (a ValueError) with its
    ``line`` and its index ``text``; ``max_rules`` and ``max_mfs`` (per input) refuse larger
    systems before they are built.
    """
    if len(texts) == 0:
        raise ValueError("need at least one `.fis` text")
    parsed = []
    for index, text in enumerate(texts):
        try:
            parsed.append(_parse(text, max_rules, max_mfs))
        except FisError as error:
            error.text = index
            raise
    family, premise0, rules, _, ranges, _ = parsed[0]
    for index, other in enumerate(parsed[1:], start=1):
        same_rules = other[2].shape == rules.shape and np.array_equal(other[2], rules)
        same_mfs = [p.shape for p in other[1]] == [p.shape for p in premise0]
        if other[0] != family or not same_rules or not same_mfs:
            mismatch = FisError(
                "all `.fis` files of one model must share MF type, MF counts, "
                "rules; this one differs from the first"
            )
            mismatch.text = index
            raise mismatch
    premise = [np.stack([p[1][j] for p in parsed]) for j in range(len(premise0))]
    consequents = np.stack([p[3] for p in parsed])
    return ANFIS.from_rule_base(
        RuleBase(
            premise=premise,
            consequents=consequents,
            rules=rules,
            input_range=ranges,
            output_range=np.stack([p[5] for p in parsed]),
            single_output=single_output and len(texts) == 1,
            mf_type=family,
        ),
        mfs_per_input=[p.shape[1] for p in premise0],
        mf_type=family,
    )
