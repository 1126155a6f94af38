"""Schema of ``GET /v1/scenarios/{name}/twin``: what flights measured in a scenario, its
newest fused map, and how its missions flew on each map version."""

from __future__ import annotations

from pydantic import BaseModel, Field


class TwinMission(BaseModel):
    """A mission flown in the scenario, and how close to the optimum."""

    mission_id: str
    map_version: int = Field(description="the map it flew on: 0, the prediction")
    optimality_gap: float = Field(
        description="cost / optimal cost - 1 (the oracle on the true map)"
    )
    reached: bool
    finished_unix_ms: int


class TwinView(BaseModel):
    """The twin of one scenario."""

    scenario: str
    samples: int = Field(description="measurements stored in the SDL's measured layer now")
    cells_measured: int = Field(description="cells of the map's grid with a measurement")
    map_version: int = Field(description="the newest fused map version (0: none yet)")
    fused_samples: int = Field(description="the measurements the newest version was fused from")
    prior_db: float | None = Field(description="the map error the fusion assumed [dB]")
    prior_corr_m: float | None = Field(description="its decorrelation distance [m]")
    fused_unix_ms: int | None = Field(description="when the newest version was fused")
    missions: list[TwinMission] = Field(
        description="the scenario's flown missions with an optimum, in the order they ended"
    )
