"""Fast JSON responses (orjson; NaN and infinities become null, numpy arrays allowed)."""

from __future__ import annotations

from typing import Any

import orjson
from starlette.responses import JSONResponse

_OPTIONS = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS


def dumps(content: Any) -> bytes:
    return orjson.dumps(content, option=_OPTIONS)


class FastJSONResponse(JSONResponse):
    """A JSONResponse (so OpenAPI documents its model) rendered by orjson."""

    def render(self, content: Any) -> bytes:
        return dumps(content)


# Problem documents every route can answer with, for the OpenAPI schema.
def problem_responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    descriptions = {
        400: "Malformed request (problem+json)",
        401: "Missing or invalid token (problem+json)",
        403: "Token scope too low (problem+json)",
        404: "Not found, or another team's (problem+json)",
        409: "Conflict: e.g. the robot is archived (problem+json)",
        408: "The request body stalled past CDPR_BODY_TIMEOUT_SECONDS (problem+json)",
        413: "Request too large (problem+json)",
        415: "The body is not sent as `Content-Type: application/json` (problem+json)",
        503: "The compute pool is full (Retry-After says when to try again), or the "
        "computation was stopped by a shutdown (problem+json)",
        504: "The computation ran past CDPR_REQUEST_DEADLINE_SECONDS and was stopped "
        "(problem+json)",
        422: "Invalid fields, each named in `errors` (problem+json)",
    }
    schema = {"$ref": "#/components/schemas/Problem"}
    return {
        status: {
            "description": descriptions[status],
            "content": {"application/problem+json": {"schema": schema}},
        }
        for status in statuses
    }
