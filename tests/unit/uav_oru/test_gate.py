"""The promotion gate of a mission's fine-tune, on made-up scores."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from services.uav_oru.gate import CONVERGENCE_GATE_EPISODES, promotion_gate
from uavoran.agent.config import TrainConfig
from uavoran.agent.record import Evaluation
from uavoran.agent.trainer import TrainResult

INF = math.inf


def run(zero_shot: tuple[float, float], final: tuple[float, float]) -> TrainResult:
    evaluations = [Evaluation(0, 0.0, 0.0, *zero_shot), Evaluation(100, 1.0, 0.1, *final)]
    metrics = SimpleNamespace(success_rate=final[0], optimality_gap=final[1])
    return TrainResult(None, [], evaluations, metrics, 0)  # type: ignore[arg-type]


SHORT = TrainConfig().override(max_episodes=400)
LONG = TrainConfig().override(max_episodes=CONVERGENCE_GATE_EPISODES)


@pytest.mark.parametrize(
    ("zero_shot", "final", "flies", "promoted"),
    [
        ((0.40, 0.50), (0.90, 0.30), True, True),  # better on both
        ((0.40, 0.50), (0.40, 0.50), True, True),  # as good: the tie goes to the fine-tune
        ((0.90, 0.30), (0.405, 0.25), False, False),  # fewer successes
        ((0.90, 0.30), (0.95, 0.40), False, False),  # a larger gap
        ((0.00, INF), (0.00, INF), False, False),  # reaches nothing: never
        ((0.00, INF), (0.10, 2.00), True, True),  # anything that reaches beats nothing
    ],
)
def test_the_fine_tune_flies_when_it_is_at_least_as_good_as_its_parent_on_both_scores(
    zero_shot, final, flies, promoted
) -> None:
    verdict = promotion_gate(run(zero_shot, final), SHORT)
    assert (verdict.flies_finetune, verdict.promoted) == (flies, promoted), verdict.detail
    assert not verdict.convergence_required
    assert verdict.detail.startswith("promoted" if promoted else "withheld")
    if not flies:
        assert "the parent flies" in verdict.detail


def test_a_full_budget_must_also_converge_to_be_promoted() -> None:
    unconverged = promotion_gate(run((0.40, 0.50), (0.90, 0.30)), LONG)
    assert unconverged.convergence_required and not unconverged.converged
    assert unconverged.flies_finetune and not unconverged.promoted
    assert "must converge" in unconverged.detail
    converged = promotion_gate(run((0.40, 0.50), (0.97, 0.08)), LONG)
    assert converged.converged and converged.promoted


def test_the_verdict_is_stored_as_json() -> None:
    record = promotion_gate(run((0.0, INF), (0.0, INF)), SHORT).to_dict()
    assert record["parent_optimality_gap"] is None and record["optimality_gap"] is None
    assert record["promoted"] is False
