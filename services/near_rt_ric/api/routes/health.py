"""``GET /health``: live, and ready when Zenoh is open and the SDL answers."""

from __future__ import annotations

from fastapi import APIRouter

from services.near_rt_ric.api.deps import ActionsDep, ZenohDep
from services.near_rt_ric.api.schemas import Health

router = APIRouter(tags=["health"])


@router.get("/health")
def health(actions: ActionsDep, session: ZenohDep) -> Health:
    """Liveness, readiness and the models loaded (asks the SDL, waiting 0.5 s at most)."""
    zenoh_open = not session.is_closed()
    sdl_reachable = zenoh_open and actions.policies.sdl_reachable()
    return Health(
        live=True,
        ready=zenoh_open and sdl_reachable,
        zenoh_open=zenoh_open,
        sdl_reachable=sdl_reachable,
        models_cached=actions.policies.cached_models(),
        latest=actions.policies.latest(),
    )
