"""The API's JSON responses: non-finite numbers as ``null`` (Starlette's JSONResponse would
fail on them), and validation errors in FastAPI's shape rendered the same way (a body with
``Infinity`` in it is a 422, not a 500)."""

from __future__ import annotations

from typing import Any

from fastapi import Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from uavoran.jsonio import strict_json


class FiniteJSONResponse(JSONResponse):
    """JSON with NaN and infinities written as ``null`` (keys sorted)."""

    def render(self, content: Any) -> bytes:
        """The UTF-8 JSON of ``content``."""
        return strict_json(content).encode("utf-8")


async def invalid_request(_request: Request, exc: Exception) -> JSONResponse:
    """422 with FastAPI's ``{"detail": [{"loc", "msg", "type", ...}]}``."""
    assert isinstance(exc, RequestValidationError)  # the handler of those only
    return FiniteJSONResponse(status_code=422, content={"detail": jsonable_encoder(exc.errors())})


async def refused(_request: Request, exc: Exception) -> JSONResponse:
    """422 with the reason: input the library refused (an unknown scenario, a user outside
    the map), checked by the route once."""
    return FiniteJSONResponse(status_code=422, content={"detail": str(exc)})


async def sdl_silent(_request: Request, exc: Exception) -> JSONResponse:
    """503: the Shared Data Layer did not answer a query."""
    detail = f"the Shared Data Layer did not answer: {exc}"
    return FiniteJSONResponse(status_code=503, content={"detail": detail})


async def sdl_refused(_request: Request, exc: Exception) -> JSONResponse:
    """502: the Shared Data Layer answered a query with an error."""
    detail = f"the Shared Data Layer refused: {exc}"
    return FiniteJSONResponse(status_code=502, content={"detail": detail})
