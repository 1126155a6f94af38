"""Training runs as wire messages: a :class:`~uavoran.agent.trainer.TrainResult` (or a model
trained elsewhere) -> ``uavoran.v1.TrainingRecord``, what the rApp and the UAV agent upload to
the Shared Data Layer after every training run (models travel as
:mod:`uavoran.model.wire` artifacts)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

from uavoran.agent.config import TrainConfig
from uavoran.energy import EnergyReading
from uavoran.jsonio import strict_json
from uavoran.model.checkpoint import SavedModel
from uavoran.wire.messages import EpisodeCurve, TableIMetrics, TrainingRecord

if TYPE_CHECKING:
    from uavoran.agent.trainer import TrainResult


def training_record(
    result: TrainResult,
    run_id: str,
    *,
    mission_id: str = "",
    uav_id: str = "",
    finished_unix_ms: int | None = None,
) -> TrainingRecord:
    """The record of a finished run: curve, energy with its method, Table I metrics.

    Args:
        result: the run.
        run_id: id to store it under.
        mission_id, uav_id: the mission and UAV the run was part of (empty on the rApp).
        finished_unix_ms: when it finished [ms since the epoch]; default now. The start is
            that minus the run's wall time.
    """
    m = result.metrics
    finished = finished_unix_ms if finished_unix_ms is not None else int(time.time() * 1e3)
    wall_time_s = m.train_time_s
    episodes = result.episodes
    return _record(
        result.model,
        run_id,
        mission_id=mission_id,
        uav_id=uav_id,
        episodes=len(episodes),
        seed=result.seed,
        curve=EpisodeCurve(
            returns=[e.ret for e in episodes],
            steps=[e.steps for e in episodes],
            reached=[e.reached for e in episodes],
            outage_events=[e.outage_events for e in episodes],
            epsilon=[e.epsilon for e in episodes],
            energy_wh=[e.energy_wh for e in episodes],
            wall_time_s=[e.train_time_s for e in episodes],
        ),
        energy_wh=m.total_energy_wh,
        energy_method=m.energy_method,
        energy_measured=m.energy_measured,
        wall_time_s=wall_time_s,
        metrics=table_i_metrics(m.to_dict()),
        started_unix_ms=finished - int(wall_time_s * 1e3),
        finished_unix_ms=finished,
    )


def finetune_record(
    model: SavedModel,
    run_id: str,
    energy: EnergyReading,
    wall_time_s: float,
    *,
    mission_id: str = "",
    uav_id: str = "",
) -> TrainingRecord:
    """The record of a planning model's fine-tune (:func:`uavoran.agent.finetune.finetune`)
    that made ``model`` (its summary is the model's metrics, its city's area included), with
    the energy and wall time measured around it. It trains in batches, not episode by
    episode, so no episode curve travels with it; its evaluations are in the model's metrics."""
    m = model.metrics
    finished = int(time.time() * 1e3)
    area_km2 = float(m["area_km2"])
    metrics = TableIMetrics(
        energy_wh=energy.energy_wh,
        energy_wh_per_km2=energy.energy_wh / area_km2 if area_km2 > 0 else 0.0,
        final_success_rate=float(m["final_success_rate"]),
        optimality_gap=float(m["final_optimality_gap"]),
    )
    if m.get("convergence_episode") is not None:
        metrics.convergence_episode = int(m["convergence_episode"])
    return _record(
        model,
        run_id,
        mission_id=mission_id,
        uav_id=uav_id,
        episodes=int(m["episodes"]),
        seed=int(m["config"]["seed"]),
        curve=EpisodeCurve(),
        energy_wh=energy.energy_wh,
        energy_method=energy.method,
        energy_measured=energy.measured,
        wall_time_s=wall_time_s,
        metrics=metrics,
        started_unix_ms=finished - int(wall_time_s * 1e3),
        finished_unix_ms=finished,
    )


def model_record(model: SavedModel, run_id: str) -> TrainingRecord:
    """The record of a model trained elsewhere (a shipped generalist), from the figures it
    carries (its metrics and config); no episode curve travels with a model. A planning
    generalist's figures are its validation's (pre-training counts updates, not episodes,
    and recorded no energy)."""
    if model.plans:
        validation = model.metrics.get("validation", {})
        created = int(time.time() * 1e3)
        figures = TableIMetrics(
            energy_wh=0.0,
            energy_wh_per_km2=0.0,
            final_success_rate=float(validation.get("success_rate", 0.0)),
        )
        if validation.get("optimality_gap") is not None:
            figures.optimality_gap = float(validation["optimality_gap"])
        return _record(
            model,
            run_id,
            seed=int(model.config.get("seed", 0)),
            curve=EpisodeCurve(),
            energy_method="not recorded",
            metrics=figures,
            started_unix_ms=created,
            finished_unix_ms=created,
        )
    m = model.metrics
    wall_time_s = float(m.get("train_time_s", 0.0))
    created = int(time.time() * 1e3)
    return _record(
        model,
        run_id,
        episodes=int(m.get("episodes", 0)),
        seed=TrainConfig.from_dict(model.config).run.seed,
        curve=EpisodeCurve(),
        energy_wh=float(m.get("total_energy_wh", m.get("energy_wh", 0.0))),
        energy_method=str(m.get("energy_method", "")),
        energy_measured=bool(m.get("energy_measured", False)),
        wall_time_s=wall_time_s,
        metrics=table_i_metrics(m),
        started_unix_ms=created - int(wall_time_s * 1e3),
        finished_unix_ms=created,
    )


def table_i_metrics(summary: dict) -> TableIMetrics:
    """The Table I figures of a run summary (unset where the run never got there)."""
    metrics = TableIMetrics(
        energy_wh=float(summary["energy_wh"]),
        energy_wh_per_km2=float(summary["energy_wh_per_km2"]),
        final_success_rate=float(summary["success_rate"]),
    )
    optional = {
        "convergence_episode": summary.get("convergence_episode"),
        "convergence_wall_time_s": summary.get("convergence_time_s"),
        "episodes_to_95_success": summary.get("episodes_to_95_success"),
        "optimality_gap": summary.get("optimality_gap"),
    }
    for name, value in optional.items():
        if value is not None and value == value:  # not None, not NaN
            setattr(metrics, name, value)
    return metrics


def _record(model: SavedModel, run_id: str, **fields: Any) -> TrainingRecord:
    """The record of the run ``run_id`` that made ``model``: the model's identity, lineage and
    config, and ``fields``."""
    return TrainingRecord(
        run_id=run_id,
        scenario=model.scenario,
        model_id=model.model_id,
        parent_model_id=model.parent or "",
        config_json=strict_json(model.config),
        **fields,
    )
