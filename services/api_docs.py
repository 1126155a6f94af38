"""Self-hosted API docs: every service's ``/docs`` is Swagger UI served from the
``swagger-ui-bundle`` package, so it works without internet (FastAPI's default page loads
its script from a CDN and stays blank offline). FastAPI's recipe for self-hosting the docs'
JavaScript and CSS; ``/redoc`` is not served."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.docs import get_swagger_ui_html, get_swagger_ui_oauth2_redirect_html
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles
from swagger_ui_bundle import swagger_ui_path

ASSETS_PATH = "/docs-assets"
"""Where the Swagger UI files are served."""


def api_app(**kwargs: Any) -> FastAPI:
    """A FastAPI app (``kwargs`` as :class:`FastAPI` takes them) whose ``/docs`` page and
    its assets come from this service."""
    app = FastAPI(docs_url=None, redoc_url=None, **kwargs)
    app.mount(ASSETS_PATH, StaticFiles(directory=str(swagger_ui_path)), name="docs-assets")
    redirect = app.swagger_ui_oauth2_redirect_url or "/docs/oauth2-redirect"

    @app.get("/docs", include_in_schema=False)
    def swagger_ui() -> HTMLResponse:
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json",
            title=f"{app.title} - API docs",
            oauth2_redirect_url=redirect,
            swagger_js_url=f"{ASSETS_PATH}/swagger-ui-bundle.js",
            swagger_css_url=f"{ASSETS_PATH}/swagger-ui.css",
            swagger_favicon_url=f"{ASSETS_PATH}/favicon-32x32.png",
        )

    @app.get(redirect, include_in_schema=False)
    def swagger_ui_redirect() -> HTMLResponse:
        return get_swagger_ui_oauth2_redirect_html()

    return app
