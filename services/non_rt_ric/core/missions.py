"""A mission, planned: its users (given, or drawn in an area), p* among the scenario's
candidate positions, and the ``Mission`` message for its UAV. The route resolves the
scenario before and names the base model after (a request whose users are wrong is refused
before any registry query); everything else happens here."""

from __future__ import annotations

import time
import uuid

import numpy as np

from services.non_rt_ric.bus.missions import TrackedMission
from services.non_rt_ric.core import scenarios
from uavoran.env.scenarios import Area, Scenario
from uavoran.wire.messages import Area as AreaMessage
from uavoran.wire.messages import Mission, Point2


def plan_mission(
    scenario: Scenario,
    *,
    uav_id: str,
    finetune_episodes: int,
    users_xy_m: np.ndarray | None,
    area: Area | None,
    seed: int,
    within: scenarios.Within,
    sinr_threshold_db: float,
    map_error_db: float = 0.0,
    map_error_corr_m: float = 0.0,
    map_error_seed: int = 0,
) -> TrackedMission:
    """The mission to ``uav_id`` in ``scenario``, p* identified from ``users_xy_m`` ``(M, 2)``
    [m], or from users drawn (seeded by ``seed``) in ``area``, or in the scenario's target
    area when both are None, flown with the map error ``map_error_*`` (its decorrelation
    distance 0: the environment's default); its ``base_model_id`` is left for the caller.
    :class:`~uavoran.errors.UserError` if a user or a corner of ``area`` lies outside the
    map."""
    message_area = None
    if users_xy_m is None:
        if area is not None:
            corners = np.array([[area.x_min_m, area.y_min_m], [area.x_max_m, area.y_max_m]])
            scenarios.check_inside(scenario, corners, "target_area corner(s)")
        area = area or scenario.target_area
        users_xy_m = scenarios.draw_users(area, seed)
        message_area = AreaMessage(
            x_min_m=area.x_min_m, x_max_m=area.x_max_m, y_min_m=area.y_min_m, y_max_m=area.y_max_m
        )
    demand = scenarios.identify(scenario, users_xy_m, within, sinr_threshold_db)
    mission = Mission(
        mission_id=f"mission-{uuid.uuid4().hex[:12]}",
        uav_id=uav_id,
        scenario=scenario.name,
        users=[] if message_area else [Point2(x_m=x, y_m=y) for x, y in users_xy_m],
        target_area=message_area,
        target=Point2(x_m=float(demand.target_xy_m[0]), y_m=float(demand.target_xy_m[1])),
        finetune_episodes=finetune_episodes,
        created_unix_ms=int(time.time() * 1e3),
        map_error_db=map_error_db,
        map_error_corr_m=map_error_corr_m,
        map_error_seed=map_error_seed,
    )
    return TrackedMission(mission, demand.altitude_m, demand.served_users, demand.served_fraction)
