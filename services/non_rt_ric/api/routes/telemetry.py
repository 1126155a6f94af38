"""``GET /v1/telemetry/stream``: every UAV's telemetry, mission status and mission results,
live, as server-sent events (the dashboard's map and mission table)."""

from __future__ import annotations

from collections.abc import AsyncIterator

from fastapi import APIRouter, HTTPException
from fastapi.responses import StreamingResponse

from services.non_rt_ric.api.deps import UavFeedDep
from services.non_rt_ric.bus.uavs import FeedClosed, UavFeed

router = APIRouter(prefix="/v1/telemetry", tags=["telemetry"])

RETRY_MS = 2000
"""How long a browser waits before it reconnects a broken stream [ms]."""


@router.get(
    "/stream",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}}}, 503: {"description": "stopping"}},
)
async def stream(feed: UavFeedDep) -> StreamingResponse:
    """Server-sent events, one per sample, ``event: telemetry | status | result`` with the
    Telemetry, MissionStatus or MissionResult as JSON in ``data:`` (the .proto field names);
    a comment line after 15 s of silence. A browser that falls behind loses its oldest
    events. The stream ends when the rApp stops (503 once it is stopping)."""
    if feed.closed:
        raise HTTPException(status_code=503, detail="the rApp is stopping")
    return StreamingResponse(
        _frames(feed),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )


async def _frames(feed: UavFeed) -> AsyncIterator[str]:
    try:
        with feed.listen() as listener:
            yield f"retry: {RETRY_MS}\n\n"
            async for frame in listener.frames():
                yield frame
    except FeedClosed:  # closed between the check and the first frame
        return
