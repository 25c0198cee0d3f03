"""Routes of the web dashboard: the page at ``/`` and its assets under ``/dashboard/``.

The page is plain HTML, CSS and JavaScript modules shipped in ``static/`` (no build step, no
CDN). It talks to the service only through the public ``/api/v1`` routes, with the token the
user signs in with. The assets are an allow-list, so no request path ever reaches the file
system; each answer carries a strict Content-Security-Policy (scripts, styles and connections
from this origin only; images also from ``blob:`` URLs, which is how the authenticated PNG
plots are shown).
"""

from __future__ import annotations

import hashlib
from functools import cache
from importlib import resources
from typing import Annotated

from fastapi import APIRouter, Header, Path
from starlette.responses import Response

from service.kit.errors import NotFound, Unavailable

router = APIRouter(tags=["dashboard"], include_in_schema=False)

_MEDIA_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".svg": "image/svg+xml",
}
# Every file the page loads; anything else under /dashboard/ is 404.
ASSETS = frozenset(
    {
        "app.js",
        "api.js",
        "dom.js",
        "format.js",
        "jobs.js",
        "robots.js",
        "datasets.js",
        "models.js",
        "trajectories.js",
        "style.css",
        "favicon.svg",
    }
)
SECURITY_HEADERS = {
    "Content-Security-Policy": (
        "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; "
        "connect-src 'self'; form-action 'self'; base-uri 'none'; frame-ancestors 'none'"
    ),
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    # Revalidate every time (cheap with the ETag), so a new release is never half-cached.
    "Cache-Control": "no-cache",
}


@cache
def _load(name: str) -> tuple[bytes, str, str]:
    """(content, media type, ETag) of a static file, read once per process."""
    data = resources.files("service.dashboard").joinpath("static", name).read_bytes()
    media_type = _MEDIA_TYPES[name[name.rindex(".") :]]
    return data, media_type, '"' + hashlib.sha256(data).hexdigest()[:32] + '"'


def _serve(name: str, if_none_match: str | None) -> Response:
    try:
        data, media_type, etag = _load(name)
    except FileNotFoundError:
        # An installation without the package data (docs/dashboard.md, "Installing").
        raise Unavailable(f"the dashboard file {name!r} is not installed") from None
    headers = {**SECURITY_HEADERS, "ETag": etag}
    if if_none_match is not None and etag in {tag.strip() for tag in if_none_match.split(",")}:
        return Response(status_code=304, headers=headers)
    return Response(data, media_type=media_type, headers=headers)


IfNoneMatch = Annotated[str | None, Header()]


@router.api_route("/", methods=["GET", "HEAD"])
def dashboard_page(if_none_match: IfNoneMatch = None) -> Response:
    """The dashboard's single page."""
    return _serve("index.html", if_none_match)


@router.api_route("/dashboard/{asset}", methods=["GET", "HEAD"])
def dashboard_asset(
    asset: Annotated[str, Path(max_length=64)], if_none_match: IfNoneMatch = None
) -> Response:
    """A script, style sheet or icon of the page."""
    if asset not in ASSETS:
        raise NotFound(f"no dashboard asset {asset!r}")
    return _serve(asset, if_none_match)
