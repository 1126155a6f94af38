"""The evaluator keeps a run's scores and the snapshots it may save: the last, the best and
the first converged one, whichever way the snapshots are scored."""

import torch

from uavoran.agent.config import TrainConfig, model_spec
from uavoran.agent.evaluation import EvaluationResult
from uavoran.agent.evaluator import InProcessEvaluator
from uavoran.agent.record import Evaluation


def result(success: float, gap: float) -> EvaluationResult:
    return EvaluationResult(success, gap, 1.0, 1.0, 1.0, 0.0, 1.0, 0.0, None)


class ScriptedSet:
    """An evaluation set whose scores are given in advance, one per evaluation."""

    def __init__(self, scores: list[EvaluationResult]):
        self.scores = list(scores)

    def evaluate(self, policy):
        return self.scores.pop(0), []


def evaluator(config: TrainConfig, scores: list[EvaluationResult]) -> InProcessEvaluator:
    spec = model_spec(config, 250, 4)
    return InProcessEvaluator(config, spec, lambda obs: obs, ScriptedSet(scores))


def snap(episode: int) -> Evaluation:
    return Evaluation(episode, float(episode), 0.0, epsilon=0.1, state={"w": torch.zeros(1)})


def test_the_first_converged_snapshot_ends_the_run_and_is_saved():
    config = TrainConfig()
    scores = [result(1.0, 0.5), result(0.99, 0.08), result(1.0, 0.01)]
    ev = evaluator(config, scores)
    seen = []
    ev.on_score = seen.append
    for episode in (0, 100):
        ev.submit(snap(episode))
    assert ev.converged is ev.last and ev.converged.episode == 100
    assert [s.episode for s in seen] == [0, 100] and len(ev.evaluations) == 2
    assert ev.chosen().episode == 100


def test_keep_best_saves_the_lowest_gap_among_the_successful_else_the_last():
    config = TrainConfig().override(stop_on_convergence=False, keep_best=True)
    scores = [result(1.0, 0.3), result(0.5, 0.01), result(0.995, 0.2), result(1.0, 0.25)]
    ev = evaluator(config, scores)
    for episode in (0, 100, 200, 300):
        ev.submit(snap(episode))
    assert ev.converged is None and ev.best.episode == 200 and ev.last.episode == 300
    assert ev.chosen().episode == 200
    ev.config = config.override(keep_best=False)
    assert ev.chosen().episode == 300
