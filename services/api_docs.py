"""Self-hosted API docs: every service's ``/docs`` (Swagger UI) and ``/redoc`` (ReDoc) are
served with their scripts and styles from the ``fastapi-offline`` package, so they work
without internet (FastAPI's default pages load them from a CDN and stay blank offline).
FastAPI's recipe for self-hosting the docs' JavaScript and CSS; Swagger UI 5, which renders
the OpenAPI 3.1 that FastAPI writes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import fastapi_offline
from fastapi import Depends, FastAPI, Request
from fastapi.dependencies.models import Dependant
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import (
    get_redoc_html,
    get_swagger_ui_html,
    get_swagger_ui_oauth2_redirect_html,
)
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles

ASSETS_PATH = "/docs-assets"
"""Where the Swagger UI and ReDoc files are served."""
ASSETS_DIR = Path(fastapi_offline.__file__).parent / "static"
"""The files, as the ``fastapi-offline`` package ships them."""


_KNOWN: dict[int, frozenset[str]] = {}


def known_query_parameters(request: Request) -> None:
    """Refuse a query parameter the route does not take (422 naming it, as an unknown body
    key is): ``?limit=-1`` where there is no ``limit`` would otherwise be ignored."""
    route = request.scope.get("route")
    dependant = getattr(route, "dependant", None)
    if dependant is None:
        return
    known = _KNOWN.get(id(route))
    if known is None:
        known = _KNOWN[id(route)] = frozenset(_query_names(dependant))
    unknown = sorted(set(request.query_params) - known)
    if unknown:
        raise RequestValidationError(
            [
                {
                    "type": "extra_forbidden",
                    "loc": ("query", name),
                    "msg": "unknown query parameter (this endpoint takes: "
                    f"{', '.join(sorted(known)) or 'none'})",
                    "input": request.query_params[name],
                }
                for name in unknown
            ]
        )


def _query_names(dependant: Dependant) -> set[str]:
    """The query parameters a route reads, its dependencies' included."""
    names = {p.alias for p in dependant.query_params}
    for sub in dependant.dependencies:
        names |= _query_names(sub)
    return names


def api_app(**kwargs: Any) -> FastAPI:
    """A FastAPI app (``kwargs`` as :class:`FastAPI` takes them) whose ``/docs`` and ``/redoc``
    pages and their assets come from this service, and that refuses unknown query
    parameters (:func:`known_query_parameters`)."""
    dependencies = [*kwargs.pop("dependencies", []), Depends(known_query_parameters)]
    app = FastAPI(docs_url=None, redoc_url=None, dependencies=dependencies, **kwargs)
    app.mount(ASSETS_PATH, StaticFiles(directory=str(ASSETS_DIR)), name="docs-assets")
    redirect = app.swagger_ui_oauth2_redirect_url or "/docs/oauth2-redirect"
    openapi_url = app.openapi_url or "/openapi.json"

    @app.get("/docs", include_in_schema=False)
    def swagger_ui() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=openapi_url,
            title=f"{app.title} - API docs",
            oauth2_redirect_url=redirect,
            swagger_js_url=f"{ASSETS_PATH}/swagger-ui-bundle.js",
            swagger_css_url=f"{ASSETS_PATH}/swagger-ui.css",
            swagger_favicon_url=f"{ASSETS_PATH}/favicon.png",
        )

    @app.get(redirect, include_in_schema=False)
    def swagger_ui_redirect() -> HTMLResponse:
        return get_swagger_ui_oauth2_redirect_html()

    @app.get("/redoc", include_in_schema=False)
    def redoc() -> HTMLResponse:
        return get_redoc_html(
            openapi_url=openapi_url,
            title=f"{app.title} - API docs",
            redoc_js_url=f"{ASSETS_PATH}/redoc.standalone.js",
            redoc_favicon_url=f"{ASSETS_PATH}/favicon.png",
            with_google_fonts=False,
        )

    return app
