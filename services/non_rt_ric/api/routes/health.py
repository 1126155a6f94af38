"""``GET /health``: live and ready (the Zenoh session is open and the SDL answers)."""

from __future__ import annotations

from fastapi import APIRouter, Response, status

from services.non_rt_ric.api.deps import MissionsDep, RegistryDep, TrainingsDep
from services.non_rt_ric.api.schemas.common import Health

router = APIRouter(tags=["health"])


@router.get("/health", responses={503: {"model": Health, "description": "not ready"}})
def health(
    registry: RegistryDep, trainings: TrainingsDep, missions: MissionsDep, response: Response
) -> Health:
    """``ok`` (200) when the Zenoh session is open and the SDL answers, else
    ``unavailable`` (503) saying which; the training jobs and the missions per status."""
    zenoh_open = not registry.session.is_closed()
    sdl = zenoh_open and registry.reachable()
    if not sdl:
        response.status_code = status.HTTP_503_SERVICE_UNAVAILABLE
    return Health(
        status="ok" if sdl else "unavailable",
        zenoh="open" if zenoh_open else "closed",
        sdl="reachable" if sdl else "unreachable",
        trainings=trainings.counts(),
        missions=missions.counts(),
    )
