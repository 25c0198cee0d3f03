"""Compatibility import: this module moved to :mod:`service.kit.responses` (issue 14).

Kept only for code being changed at the same time on another branch (``cdpr-sag ik --json``);
delete it once nothing imports ``service.responses``.
"""

from service.kit.responses import FastJSONResponse, dumps, problem_responses

__all__ = ["FastJSONResponse", "dumps", "problem_responses"]
