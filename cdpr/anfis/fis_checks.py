"""Every field of a ``.fis`` text checked before it is parsed, each error naming its line.

:func:`check_text` is what :mod:`cdpr.anfis.fis` runs on each text first: it accepts exactly
the files that module writes and MATLAB's Fuzzy Logic Toolbox writes for the systems it reads
(first-order Sugeno, product AND, weighted average, one of ``gaussmf``, ``gbellmf``,
``gauss2mf``) and refuses, with a :class:`FisError` naming the line and the field:

- a number that is not an ASCII decimal (``2.5`` where an integer belongs, full-width digits,
  ``1_0``) or not finite (``nan``, ``inf``, ``1e999``, which ``float`` reads as inf);
- a ``Range`` that is not two numbers ``[low high]`` with low < high (an input) or low <= high
  (an output: a constant output has an empty range);
- a membership function of zero width (its membership would divide by zero), or with the
  wrong number of parameters for its type;
- counts that disagree with the lines (``NumInputs``, ``NumMFs``, ``NumRules``), a rule naming
  a membership function or output function that does not exist, and (with ``max_rules``,
  ``max_mfs``) more rules or functions than a caller allows, found before anything large is
  built.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from cdpr.anfis.membership import FAMILIES

_INTEGER = re.compile(r"[0-9]+", re.ASCII)
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
_SECTION = re.compile(r"\[(\w+)\]\s*")
_MF = re.compile(r"MF(\S*?)\s*=\s*'([^']*)'\s*:\s*'([^']*)'\s*,\s*\[([^\]]*)\]\s*")
_RULE = re.compile(r"([^,]*),([^(]*)\(([^)]*)\)\s*:\s*(.*)")
_FAMILY = {family.matlab_name: family for family in FAMILIES.values()}
MAX_INPUTS = 64
SYSTEM = {"Type": "sugeno", "NumOutputs": "1", "AndMethod": "prod", "DefuzzMethod": "wtaver"}


class FisError(ValueError):
    """A ``.fis`` text refused: ``line`` is 1-based (None: the text as a whole); ``text`` is
    its index among the texts read together (set by the reader, None until then)."""

    def __init__(self, message: str, *, line: int | None = None) -> None:
        super().__init__(f"line {line}: {message}" if line is not None else message)
        self.message = message
        self.line = line
        self.text: int | None = None


Line = tuple[int, str]  # (1-based number, stripped text)


@dataclass
class _Section:
    header: int
    lines: list[Line] = field(default_factory=list)

    def keys(self) -> dict[str, Line]:
        """``key=value`` lines (not MF lines): key -> (number, value without quotes)."""
        out = {}
        for number, line in self.lines:
            if "=" in line and not line.startswith("MF"):
                key, value = line.split("=", 1)
                out[key.strip()] = (number, value.strip().strip("'"))
        return out


def _sections(text: str) -> dict[str, _Section]:
    sections: dict[str, _Section] = {}
    current: _Section | None = None
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith(("%", "#")):
            continue
        match = _SECTION.fullmatch(line)
        if match:
            if match.group(1) in sections:
                raise FisError(f"section [{match.group(1)}] appears twice", line=number)
            current = sections[match.group(1)] = _Section(number)
        elif current is None:
            raise FisError(f"a line outside any section: {raw[:80]!r}", line=number)
        else:
            current.lines.append((number, line))
    return sections


def _integer(value: str, what: str, number: int, *, low: int = 1, high: int | None = None) -> int:
    if not _INTEGER.fullmatch(value):
        raise FisError(f"{what} must be a whole number, got {value[:40]!r}", line=number)
    count = int(value)
    if count < low or (high is not None and count > high):
        bound = f"in [{low}, {high}]" if high is not None else f">= {low}"
        raise FisError(f"{what} must be {bound}, got {count}", line=number)
    return count


def _numbers(text: str, what: str, number: int) -> list[float]:
    values = []
    for token in text.replace(",", " ").split():
        if not _NUMBER.fullmatch(token):
            raise FisError(f"{what}: {token[:40]!r} is not a number", line=number)
        value = float(token)
        if not math.isfinite(value):
            raise FisError(f"{what}: {token[:40]!r} is not finite", line=number)
        values.append(value)
    return values


def _range(section: _Section, name: str, *, strict: bool) -> None:
    entry = section.keys().get("Range")
    if entry is None:
        return  # the reader's default [0 1]
    number, value = entry
    inner = value.strip()
    if not (inner.startswith("[") and inner.endswith("]")):
        raise FisError(f"[{name}] `Range` must be [low high], got {value[:40]!r}", line=number)
    bounds = _numbers(inner[1:-1], f"[{name}] `Range`", number)
    if len(bounds) != 2:
        raise FisError(
            f"[{name}] `Range` must be two numbers [low high], got {len(bounds)}", line=number
        )
    if bounds[0] > bounds[1] or (strict and bounds[0] == bounds[1]):
        relation = "<" if strict else "<="
        raise FisError(
            f"[{name}] `Range` must have low {relation} high, got {value[:40]!r}", line=number
        )


def _functions(
    section: _Section, name: str, max_mfs: int | None
) -> list[tuple[int, str, str, list[float]]]:
    """(line, type, index text, parameters) of every MF line, checked against `NumMFs`."""
    found: dict[int, tuple[int, str, str, list[float]]] = {}
    for number, line in section.lines:
        if not line.startswith("MF"):
            if "=" not in line:
                raise FisError(
                    f"[{name}]: not a `key=value` or MF line: {line[:80]!r}", line=number
                )
            continue
        match = _MF.fullmatch(line)
        if match is None:
            raise FisError(
                f"[{name}]: cannot read membership function line {line[:80]!r}", line=number
            )
        index = _integer(match.group(1), f"[{name}] MF number", number)
        if index in found:
            raise FisError(f"[{name}] MF{index} appears twice", line=number)
        found[index] = (
            number,
            match.group(3),
            match.group(1),
            _numbers(match.group(4), f"[{name}] MF{index}", number),
        )
    keys = section.keys()
    if "NumMFs" in keys:
        number, value = keys["NumMFs"]
        declared = _integer(value, f"[{name}] `NumMFs`", number, high=max_mfs)
        if sorted(found) != list(range(1, declared + 1)):
            raise FisError(
                f"[{name}] `NumMFs` is {declared} but its MF lines are numbered "
                f"{sorted(found)[:12]}",
                line=number,
            )
    elif max_mfs is not None and len(found) > max_mfs:
        raise FisError(
            f"[{name}] has {len(found)} membership functions; at most {max_mfs}",
            line=section.header,
        )
    if not found:
        raise FisError(f"[{name}] has no membership function", line=section.header)
    return [found[index] for index in sorted(found)]


def _input(section: _Section, j: int, max_mfs: int | None) -> int:
    name = f"Input{j}"
    _range(section, name, strict=True)
    functions = _functions(section, name, max_mfs)
    for number, kind, index, values in functions:
        family = _FAMILY.get(kind)
        if family is None:
            raise FisError(
                f"[{name}] MF{index}: input MF type must be one of {sorted(_FAMILY)}, got {kind!r}",
                line=number,
            )
        if len(values) != family.n_params:
            raise FisError(
                f"[{name}] MF{index}: {kind} needs {family.n_params} parameters, got {len(values)}",
                line=number,
            )
        for position, value in enumerate(values):
            internal = family.matlab_order[position]
            if internal in family.width_indices and value == 0.0:
                raise FisError(
                    f"[{name}] MF{index}: {kind}'s "
                    f"`{family.parameter_names[internal]}` must not be 0",
                    line=number,
                )
    return len(functions)


def _output(section: _Section, n_inputs: int) -> int:
    _range(section, "Output1", strict=False)
    functions = _functions(section, "Output1", None)
    for number, kind, index, values in functions:
        if not (
            (kind == "linear" and len(values) == n_inputs + 1)
            or (kind == "constant" and len(values) == 1)
        ):
            raise FisError(
                f"[Output1] MF{index}: output MFs must be linear with "
                f"{n_inputs + 1} parameters (or constant with 1), got {kind!r} with "
                f"{len(values)}",
                line=number,
            )
    return len(functions)


def _rules(section: _Section, n_mfs: list[int], n_outputs: int, max_rules: int | None) -> None:
    count = 0
    for number, line in section.lines:
        match = _RULE.fullmatch(line)
        if match is None:
            raise FisError(
                f"cannot read rule line {line[:80]!r} (`i1 i2 ..., o (1) : 1`)", line=number
            )
        count += 1
        if max_rules is not None and count > max_rules:
            raise FisError(f"[Rules] holds more than {max_rules} rules, the limit", line=number)
        antecedent = match.group(1).split()
        if len(antecedent) != len(n_mfs):
            raise FisError(
                f"rule {line[:80]!r} must name one membership function for each "
                f"of the {len(n_mfs)} inputs",
                line=number,
            )
        for j, token in enumerate(antecedent):
            _integer(
                token,
                f"rule {line[:80]!r} must name one MF of each input: input {j + 1}'s",
                number,
                high=n_mfs[j],
            )
        _integer(
            match.group(2).strip(),
            f"rule {line[:80]!r}: its output function",
            number,
            high=n_outputs,
        )
        weight = _numbers(match.group(3), f"rule {line[:80]!r}: its weight", number)
        if weight != [1.0] or match.group(4).strip() != "1":
            raise FisError(
                f"rule {line[:80]!r}: only weight 1 and AND (1) are supported", line=number
            )
    if count == 0:
        raise FisError("[Rules] holds no rule", line=section.header)


def check_text(text: str, *, max_rules: int | None = None, max_mfs: int | None = None) -> None:
    """FisError naming the line of the first field of ``text`` that is not well formed.

    Parameters
    ----------
    text : one ``.fis`` file's text.
    max_rules : refuse more rules than this (counted as the lines are read).
    max_mfs : refuse an input with more membership functions than this.
    """
    sections = _sections(text)
    for required in ("System", "Rules"):
        if required not in sections:
            raise FisError(f"a `.fis` file needs a [{required}] section")
    system = sections["System"].keys()
    for key, expected in SYSTEM.items():
        if key in system and system[key][1].lower() != expected:
            raise FisError(
                f"[System] `{key}` must be {expected!r}, got {system[key][1]!r}",
                line=system[key][0],
            )
    if "NumInputs" not in system:
        raise FisError("[System] lacks `NumInputs`", line=sections["System"].header)
    number, value = system["NumInputs"]
    n_inputs = _integer(value, "[System] `NumInputs`", number, high=MAX_INPUTS)
    n_mfs = []
    for j in range(1, n_inputs + 1):
        if f"Input{j}" not in sections:
            raise FisError(f"the file lacks section [Input{j}] (`NumInputs` is {n_inputs})")
        n_mfs.append(_input(sections[f"Input{j}"], j, max_mfs))
    if "Output1" not in sections:
        raise FisError("the file lacks section [Output1]")
    n_outputs = _output(sections["Output1"], n_inputs)
    declared = None
    if "NumRules" in system:
        number, value = system["NumRules"]
        declared = _integer(value, "[System] `NumRules`", number, low=0)
        if max_rules is not None and declared > max_rules:
            raise FisError(
                f"[System] `NumRules` is {declared}: more than {max_rules} rules, the limit",
                line=number,
            )
    _rules(sections["Rules"], n_mfs, n_outputs, max_rules)
    written = len(sections["Rules"].lines)
    if declared is not None and declared != written:
        raise FisError(
            f"[System] `NumRules` is {declared} but [Rules] holds {written} rules",
            line=system["NumRules"][0],
        )
