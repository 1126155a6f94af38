"""A training run's figures, typed: what its model file's metrics and its ``summary.json``
record (see :mod:`uavoran.agent.convergence` for what "converged" means)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


@dataclass(frozen=True)
class RunMetrics:
    """The figures of one training run.

    Attributes:
        converged: an evaluation met the success and gap thresholds.
        success_threshold: converged needs greedy success >= this...
        gap_threshold: ...and optimality gap <= this.
        convergence_episode: training episodes at the first converged evaluation (None if none).
        convergence_time_s: training time then [s], evaluations excluded (None if none).
        convergence_cpu_s: training CPU seconds then, evaluations excluded (None if none).
        episodes_to_95_success: first episode the trailing-100 success reaches 95 % (or None).
        energy_wh: training energy to convergence, else to the last evaluation [Wh].
        episodes_to_gap: per gap (as text), the first evaluation's episode within it, or None.
        initial_success_rate: the evaluation at episode 0 (a transfer's zero-shot score)...
        initial_optimality_gap: ...and its gap.
        energy_wh_per_km2: ``energy_wh`` per km² of the scenario's area.
        energy_method: how the energy was measured or estimated.
        energy_measured: whether a hardware counter measured it.
        success_rate: the kept model's greedy success on the evaluation set.
        optimality_gap: its optimality gap (failed episodes charged their cost-to-go, see
            :mod:`uavoran.agent.evaluation`).
        final_evaluation: the kept model's whole score (:class:`EvaluationResult` as a dict).
        episodes: training episodes run.
        train_time_s: training time [s], evaluations excluded.
        train_cpu_s: training CPU seconds of the whole run, evaluations excluded.
        total_energy_wh: training energy of the whole run [Wh], evaluations excluded.
        gradient_updates: updates made.
        model_episode: the training episode of the kept snapshot.
        exploration: "warm" (a transfer whose parent flies the city) or "full".
        distance_weight_per_km: the reward's distance weight.
        straight_prior: the network has the straight-flight prior.
        area_km2: the scenario's area [km²].
        eta_time: in a chain, the training time relative to the first stage's (else None).
        eta_energy: in a chain, the energy relative to the first stage's (else None).
    """

    converged: bool
    success_threshold: float
    gap_threshold: float
    convergence_episode: int | None
    convergence_time_s: float | None
    convergence_cpu_s: float | None
    episodes_to_95_success: int | None
    energy_wh: float
    episodes_to_gap: dict[str, int | None]
    initial_success_rate: float | None
    initial_optimality_gap: float | None
    energy_wh_per_km2: float
    energy_method: str
    energy_measured: bool
    success_rate: float
    optimality_gap: float
    final_evaluation: dict[str, Any]
    episodes: int
    train_time_s: float
    train_cpu_s: float
    total_energy_wh: float
    gradient_updates: int
    model_episode: int
    exploration: str
    distance_weight_per_km: float
    straight_prior: bool
    area_km2: float
    eta_time: float | None = None
    eta_energy: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (the chain ratios only in a chain)."""
        data = asdict(self)
        for key in ("eta_time", "eta_energy"):
            if data[key] is None:
                del data[key]
        return data
