"""Dependencies injected into the routes (``ActionsDep``, ``ZenohDep``).

They are ``async`` so that FastAPI resolves them on the event loop, not on a worker thread:
the action route is on the latency path.
"""

from __future__ import annotations

from typing import Annotated

import zenoh
from fastapi import Depends, Request

from services.near_rt_ric.inference.actions import Actions


async def get_actions(request: Request) -> Actions:
    """The xApp's actions (policies and batcher), shared with the Zenoh queryable."""
    return request.app.state.actions


async def get_zenoh(request: Request) -> zenoh.Session:
    """The xApp's Zenoh session."""
    return request.app.state.zenoh


ActionsDep = Annotated[Actions, Depends(get_actions)]
ZenohDep = Annotated[zenoh.Session, Depends(get_zenoh)]
