"""The API's interactive documentation, served with no CDN: Swagger UI at ``/docs`` and ReDoc
at ``/redoc``, their assets from the ``fastapi-offline`` package (MIT; it vendors the Swagger
UI and ReDoc bundles that FastAPI's own pages load from a CDN), the pages our own (no inline
script, so a strict Content-Security-Policy holds: scripts and connections from this origin
only).
"""

from __future__ import annotations

import hashlib
from functools import cache
from importlib import resources
from typing import Annotated

from fastapi import APIRouter, Header, Path
from starlette.responses import Response

from service.kit.errors import NotFound, Unavailable

router = APIRouter(tags=["docs"], include_in_schema=False)

# Swagger UI and ReDoc set inline styles (style attributes, styled-components) and ReDoc
# runs its search index in a worker made from a blob: URL; nothing else is relaxed.
DOCS_CSP = (
    "default-src 'none'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
    "img-src 'self' data: blob:; font-src 'self' data:; connect-src 'self'; "
    "worker-src 'self' blob:; form-action 'self'; base-uri 'none'; "
    "frame-ancestors 'none'"
)
HEADERS = {
    "Content-Security-Policy": DOCS_CSP,
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-cache",
}
# name -> (package, file, media type)
ASSETS = {
    "swagger-ui-bundle.js": ("fastapi_offline", "swagger-ui-bundle.js", "text/javascript"),
    "swagger-ui.css": ("fastapi_offline", "swagger-ui.css", "text/css"),
    "redoc.standalone.js": ("fastapi_offline", "redoc.standalone.js", "text/javascript"),
    "favicon.png": ("fastapi_offline", "favicon.png", "image/png"),
    "swagger-init.js": ("service.dashboard", "swagger-init.js", "text/javascript"),
}
SWAGGER_PAGE = """<!doctype html>
<html lang="en">
<head>
  <meta charset="utf-8">
  <title>CDPR-Sag API: Swagger UI</title>
  <link rel="icon" href="/docs/assets/favicon.png">
  <link rel="stylesheet" href="/docs/assets/swagger-ui.css">
</head>
<body>
  <div id="swagger-ui"></div>
  <script src="/docs/assets/swagger-ui-bundle.js"></script>
  <script src="/docs/assets/swagger-init.js"></script>
</body>
</html>
"""
REDOC_PAGE = """<!doctype html>
<html lang="en">
<head>
  <meta charset="utf-8">
  <title>CDPR-Sag API: ReDoc</title>
  <link rel="icon" href="/docs/assets/favicon.png">
</head>
<body>
  <redoc spec-url="/openapi.json"></redoc>
  <script src="/docs/assets/redoc.standalone.js"></script>
</body>
</html>
"""


@cache
def _asset(name: str) -> tuple[bytes, str, str]:
    package, filename, media_type = ASSETS[name]
    folder = "static"
    data = resources.files(package).joinpath(folder, filename).read_bytes()
    return data, media_type, '"' + hashlib.sha256(data).hexdigest()[:32] + '"'


def _page(html: str) -> Response:
    return Response(html, media_type="text/html; charset=utf-8", headers=HEADERS)


@router.get("/docs")
def swagger_ui() -> Response:
    """Swagger UI over /openapi.json (its "Authorize" button takes a bearer token)."""
    return _page(SWAGGER_PAGE)


@router.get("/redoc")
def redoc() -> Response:
    """ReDoc over /openapi.json."""
    return _page(REDOC_PAGE)


@router.get("/docs/assets/{name}")
def docs_asset(
    name: Annotated[str, Path(max_length=64)], if_none_match: Annotated[str | None, Header()] = None
) -> Response:
    if name not in ASSETS:
        raise NotFound(f"no documentation asset {name!r}")
    try:
        data, media_type, etag = _asset(name)
    except (FileNotFoundError, ModuleNotFoundError):
        raise Unavailable(
            f"the documentation asset {name!r} is not installed (pip install fastapi-offline)"
        ) from None
    headers = {**HEADERS, "ETag": etag}
    if if_none_match is not None and etag in {tag.strip() for tag in if_none_match.split(",")}:
        return Response(status_code=304, headers=headers)
    return Response(data, media_type=media_type, headers=headers)
