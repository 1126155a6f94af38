"""``GET /``: the dashboard, a page of plain HTML, JavaScript and CSS (no build step) served
from ``services/non_rt_ric/static`` (``/static/...``). It draws what the rest of the API
answers: the radio map with live UAV trails (``/v1/telemetry/stream``), missions, the model
registry with lineage, training curves, and each fine-tune beside training from scratch in
the same city to the same gap (``/v1/models/{id}/scratch-reference``)."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

STATIC_DIR = Path(__file__).resolve().parents[2] / "static"
"""The dashboard's files (package data of ``services.non_rt_ric``)."""
STATIC_PATH = "/static"
"""Where they are served."""

router = APIRouter(tags=["dashboard"])


@router.get("/", response_class=FileResponse, include_in_schema=False)
def dashboard() -> FileResponse:
    """The dashboard page."""
    return FileResponse(STATIC_DIR / "index.html", headers={"Cache-Control": "no-cache"})


def static_files() -> StaticFiles:
    """The app serving the dashboard's files, to mount at :data:`STATIC_PATH`."""
    return StaticFiles(directory=STATIC_DIR)
