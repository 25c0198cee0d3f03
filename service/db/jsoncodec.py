"""How the JSON columns are written and read, alike on SQLite and PostgreSQL.

PostgreSQL's ``jsonb`` keeps a number as ``numeric``, which drops the exponent: ``2.5e+55`` comes
back as ``25000…0`` (56 digits), an integer, which orjson cannot answer ("Integer exceeds 64-bit
range") and which is no longer a float. So :func:`dumps` writes every float whose shortest form
has a positive exponent in positional notation with a fraction (``25000…0.0``), which ``numeric``
keeps as it is and every JSON reader parses as the same float (the decimal is the float's
shortest round-trip form, and parsing rounds correctly). Floats with a negative exponent
(``1e-07``) come back from ``jsonb`` as ``0.0000001``, a float already.

Non-finite floats (NaN, ±Infinity), which ``jsonb`` cannot hold, are written as ``null``: the
API answers ``null`` for them anyway (orjson), so what is read back is what was answered.
Integers beyond 64 bits (which no API answer can carry) are written as floats.

:func:`loads` parses integers beyond 64 bits as floats (orjson does), so a row written before
this codec, with ``25000…0`` in it, reads back as the float ``2.5e+55``; SQLite rows written by
the standard library with ``NaN`` in them are parsed by it (as NaN).
"""

from __future__ import annotations

import json
import math
import re
from decimal import Decimal
from typing import Any

import numpy as np
import orjson

INT64_MIN = -(2**63)
INT64_MAX = 2**63 - 1

# A JSON string (skipped as it is) or a number with a positive exponent, as orjson writes them.
_TOKEN = re.compile(rb'"(?:[^"\\]|\\.)*"|(-?[0-9]+(?:\.[0-9]+)?e\+[0-9]+)')


def _positional(match: re.Match[bytes]) -> bytes:
    number = match.group(1)
    if number is None:
        return match.group(0)
    text = format(Decimal(number.decode("ascii")), "f")
    return (text if "." in text else text + ".0").encode("ascii")


_OPTIONS = orjson.OPT_NON_STR_KEYS | orjson.OPT_SERIALIZE_NUMPY


def _portable(value: Any) -> Any:
    """``value`` with wide ints as floats and non-finite floats as None (for the fallback)."""
    if isinstance(value, np.generic | np.ndarray):
        value = value.tolist()
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, int):
        return int(value) if INT64_MIN <= value <= INT64_MAX else float(value)
    if isinstance(value, float):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: _portable(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_portable(item) for item in value]
    return value


def dumps_bytes(value: Any) -> bytes:
    """``value`` as JSON that reads back equal on both backends (see the module docstring)."""
    try:
        data = orjson.dumps(value, option=_OPTIONS)
    except TypeError:
        # A wide int, or a type orjson does not take (a float or int subclass): the standard
        # library writes it, after the same cleaning orjson does (and shortest float forms).
        data = json.dumps(_portable(value), allow_nan=False, ensure_ascii=False).encode()
    if b"e+" not in data:
        return data
    return _TOKEN.sub(_positional, data)


def dumps(value: Any) -> str:
    return dumps_bytes(value).decode("utf-8")


def loads(text: str | bytes | memoryview) -> Any:
    """Parsed JSON; integers beyond 64 bits become floats (see the module docstring)."""
    try:
        return orjson.loads(text)
    except orjson.JSONDecodeError:
        # NaN or Infinity (written by json.dumps before this codec), or a lone surrogate.
        data = bytes(text) if isinstance(text, memoryview) else text
        return json.loads(data, parse_int=_int_or_float)


def _int_or_float(text: str) -> int | float:
    number = int(text)
    return number if INT64_MIN <= number <= INT64_MAX else float(number)
