"""Messages of every upload kind, filled in as the services will send them."""

from __future__ import annotations

import math

import numpy as np
from safetensors.numpy import save

from uavoran.radio.radiomap import RadioMap
from uavoran.wire.messages import (
    Area,
    EpisodeCurve,
    FusedMap,
    Mission,
    MissionResult,
    ModelArtifact,
    Point2,
    Scenario,
    TableIMetrics,
    Telemetry,
    TrainingRecord,
)


def training(run_id: str = "run-1", model_id: str = "m-env1", episodes: int = 4) -> TrainingRecord:
    """A transfer run in env1 with a per-episode curve, an energy estimate and Table I."""
    return TrainingRecord(
        run_id=run_id,
        scenario="env1",
        model_id=model_id,
        parent_model_id="m-base",
        episodes=episodes,
        seed=7,
        config_json='{"lr": 0.0005}',
        curve=EpisodeCurve(
            returns=[-5.0 + i for i in range(episodes)],
            steps=[200 - 10 * i for i in range(episodes)],
            reached=[i > 1 for i in range(episodes)],
            outage_events=[3.0] * episodes,
            epsilon=[max(0.1, 1 - 0.3 * i) for i in range(episodes)],
            energy_wh=[0.5 * (i + 1) for i in range(episodes - 1)] + [math.nan],
            wall_time_s=[float(i + 1) for i in range(episodes)],
        ),
        energy_wh=2.0,
        energy_method="cpu-time-estimate",
        energy_measured=False,
        wall_time_s=4.0,
        metrics=TableIMetrics(
            convergence_episode=3, energy_wh=2.0, energy_wh_per_km2=0.5, final_success_rate=1.0
        ),
        started_unix_ms=1_000,
        finished_unix_ms=5_000,
    )


def mission(mission_id: str = "mission-1", uav_id: str = "uav-1") -> Mission:
    """A mission with users, the target p*, a base model and a fine-tuning budget."""
    return Mission(
        mission_id=mission_id,
        uav_id=uav_id,
        scenario="env1",
        users=[Point2(x_m=1500.0, y_m=1600.0), Point2(x_m=1550.0, y_m=1620.0)],
        target_area=Area(x_min_m=1400, x_max_m=1800, y_min_m=1400, y_max_m=1800),
        target=Point2(x_m=1525.0, y_m=1610.0),
        base_model_id="m-base",
        finetune_episodes=20,
        created_unix_ms=2_000,
    )


def mission_result(mission_id: str = "mission-1", uav_id: str = "uav-1") -> MissionResult:
    """The result of :func:`mission`: reached in 3 steps."""
    return MissionResult(
        mission_id=mission_id,
        uav_id=uav_id,
        scenario="env1",
        model_id="m-env1",
        training_run_id="run-1",
        reached=True,
        steps=3,
        outage_events=0.4,
        cost=7.0,
        optimal_cost=6.5,
        trajectory=[Point2(x_m=0, y_m=0), Point2(x_m=10, y_m=0), Point2(x_m=20, y_m=0)],
        energy_wh=2.5,
        xapp_actions=2,
        local_fallback_actions=1,
        started_unix_ms=3_000,
        finished_unix_ms=4_000,
    )


def telemetry(step: int, uav_id: str = "uav-1", mission_id: str = "mission-1") -> Telemetry:
    """One flight step's telemetry."""
    return Telemetry(
        uav_id=uav_id,
        mission_id=mission_id,
        step=step,
        time_unix_ms=10_000 + step,
        x_m=10.0 * step,
        y_m=5.0,
        altitude_m=100.0,
        target_x_m=1525.0,
        target_y_m=1610.0,
        action=3,
        sinr_db=4.5,
        outage=0.1,
        reached=False,
        energy_wh=0.01 * step,
        model_id="m-env1",
    )


def weights(seed: int, size: int = 16) -> bytes:
    """A small safetensors file of random float32 weights."""
    rng = np.random.default_rng(seed)
    return save({"q.weight": rng.standard_normal((size, size)).astype(np.float32)})


def artifact(
    model_id: str, scenario: str = "base", parent: str = "", seed: int = 0, **fields: object
) -> ModelArtifact:
    """A ModelArtifact with small random weights."""
    defaults: dict[str, object] = {
        "config_json": '{"hidden": [64, 64]}',
        "metrics_json": '{"final_success_rate": 0.9}',
    }
    return ModelArtifact(
        model_id=model_id,
        scenario=scenario,
        parent_model_id=parent,
        safetensors=weights(seed),
        **{**defaults, **fields},
    )


def radio_map(name: str = "tiny", shape: tuple[int, int] = (3, 5)) -> RadioMap:
    """A small random radio map with roof heights."""
    rng = np.random.default_rng(0)
    return RadioMap(
        sinr_db=rng.normal(0, 10, shape),
        outage=rng.uniform(0, 1, shape),
        cell_size_m=10.0,
        origin_m=(0.0, 0.0),
        altitude_m=100.0,
        name=name,
        meta={"source": "test"},
        building_height_m=rng.uniform(0, 150, shape),
    )


def fused_map(scenario: str = "tiny", version: int = 1, shift_db: float = 1.0) -> FusedMap:
    """Version ``version`` of the fused map of :func:`radio_map` ``scenario`` (3 x 5 cells):
    its SINR ``shift_db`` above the map's, a standard deviation of 3 dB."""
    from uavoran.radio.wire import grid_to_proto, radiomap_to_proto

    city = radio_map(scenario)
    city.sinr_db = city.sinr_db + shift_db
    return FusedMap(
        scenario=scenario,
        version=version,
        radio_map=radiomap_to_proto(city),
        std_db=grid_to_proto(np.full(city.shape, 3.0)),
        samples=10 * version,
        cells_observed=version,
        prior_db=6.0,
        prior_corr_m=50.0,
        created_unix_ms=1_000 + version,
    )


CITY_LAUNCH = {"x_min_m": 20.0, "x_max_m": 120.0, "y_min_m": 20.0, "y_max_m": 120.0}
CITY_TARGET = {"x_min_m": 450.0, "x_max_m": 580.0, "y_min_m": 250.0, "y_max_m": 380.0}
CITY_TOWER = {"x_min_m": 300.0, "x_max_m": 400.0, "y_min_m": 100.0, "y_max_m": 200.0}
"""A block of roofs above the flight altitude: every cell in it is no-fly."""


def city_map(name: str = "city") -> RadioMap:
    """A small city nobody ships: 600 x 400 m on a 10 m grid at 100 m, outage low in the
    west and higher east, a tower block (:data:`CITY_TOWER`) of no-fly cells, one O-RU."""
    rng = np.random.default_rng(1)
    ny, nx = 40, 60
    xs = (np.arange(nx) + 0.5) * 10.0
    outage = np.clip(0.1 + 0.4 * xs / xs.max() + rng.uniform(-0.05, 0.05, (ny, nx)), 0, 1)
    heights = np.full((ny, nx), 10.0)
    heights[10:20, 30:40] = 150.0
    return RadioMap(
        sinr_db=10.0 - 20.0 * outage,
        outage=outage,
        cell_size_m=10.0,
        altitude_m=100.0,
        name=name,
        meta={"source": "test", "sites_m": [[100.0, 300.0, 25.0]]},
        building_height_m=heights,
    )


def city_table(name: str = "city") -> dict:
    """The keys of a scenario file for :func:`city_map`, its map as ``.npz`` bytes."""
    return {
        "name": name,
        "description": f"{name}, a test city",
        "max_steps": 200,
        "launch_area": dict(CITY_LAUNCH),
        "target_area": dict(CITY_TARGET),
        "radio_map": city_map(name).to_npz_bytes(),
    }


def scenario(name: str = "city") -> Scenario:
    """The Scenario message of :func:`city_table`."""
    from uavoran.env.scenario_file import scenario_from_table
    from uavoran.env.wire import scenario_to_proto

    return scenario_to_proto(*scenario_from_table(city_table(name)))
