"""The greedy evaluations of a training run: snapshots of its policy network, their scores,
and the snapshots a run keeps (the last, the best, the first converged).

:class:`InProcessEvaluator` scores a snapshot at once, between training steps;
:class:`BackgroundEvaluator` sends it to an :class:`~uavoran.agent.evaluation_process.
EvaluationProcess` and records the score when it arrives, training going on meanwhile. Both
record the same figures for the same snapshots; the training loop only submits, polls and
drains (:func:`uavoran.agent.trainer.train`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from uavoran.agent.config import TrainConfig
from uavoran.agent.evaluation import EvaluationResult, EvaluationSet
from uavoran.agent.evaluation_process import EvaluationProcess, snapshot_policy
from uavoran.agent.record import Evaluation
from uavoran.model.spec import ModelSpec

log = logging.getLogger(__name__)

MAX_PENDING_EVALUATIONS = 3
"""Evaluations the evaluation process may have queued before training waits for it (it falls
behind only while it starts up, or on a loaded machine)."""


def selection_key(result: EvaluationResult, config: TrainConfig) -> tuple[int, float, float]:
    """How ``keep_best`` ranks evaluated snapshots (the largest key wins): any that flies
    at least ``keep_best_success`` of the episodes beats any that does not; among those, the
    lower gap wins; among the others, the higher success, then the lower gap."""
    if result.success_rate >= config.run.keep_best_success:
        return (1, -result.optimality_gap, 0.0)
    return (0, result.success_rate, -result.optimality_gap)


class Evaluator:
    """Scores a run's snapshots in the order submitted and keeps what the run needs of them.

    Args:
        config: the run's config (thresholds, ``keep_best``, the evaluation set's size and
            seed).
        spec: the policy network's spec.
        policy: the live greedy policy of the policy network (a snapshot scored at once is
            scored through it: it is the snapshot's network).
        on_score: called with each snapshot once its score is recorded.
    """

    def __init__(
        self,
        config: TrainConfig,
        spec: ModelSpec,
        policy: Callable[[np.ndarray], np.ndarray],
        on_score: Callable[[Evaluation], None] | None = None,
    ):
        self.config, self.spec, self.policy = config, spec, policy
        self.on_score = on_score
        self.evaluations: list[Evaluation] = []
        """The scores recorded so far, in order."""
        self.last: Evaluation | None = None
        """The latest scored snapshot."""
        self.best: Evaluation | None = None
        """The best scored snapshot by :func:`selection_key`."""
        self.converged: Evaluation | None = None
        """The first converged snapshot of a run that stops on convergence (no score after
        it is recorded)."""

    def submit(self, snap: Evaluation) -> None:
        """Score ``snap`` (at once, or when the evaluator gets to it)."""
        raise NotImplementedError

    def ready(self) -> bool:
        """Whether a score is in that :meth:`poll` would record (never waits)."""
        return False

    def poll(self) -> None:
        """Record the scores that are in, without waiting."""

    def drain(self) -> None:
        """Record every pending score, waiting for them."""

    def close(self) -> None:
        """Release what the evaluator holds (pending scores are dropped)."""

    def chosen(self) -> Evaluation:
        """The snapshot the run saves: the converged one, else with ``keep_best`` the best,
        else the last."""
        best = self.best if self.config.run.keep_best else None
        chosen = self.converged or best or self.last
        if chosen is None:
            raise RuntimeError("no snapshot was scored")
        return chosen

    def _record(self, snap: Evaluation, result: EvaluationResult) -> None:
        """Record a score; the first converged one ends a run that stops on convergence.
        Only the weights the run may still save are kept (the last, the best and the
        converged evaluation's)."""
        config = self.config
        snap.scored(result)
        before = (self.last, self.best)
        self.last = snap
        if self.best is None or selection_key(result, config) > selection_key(
            self.best.score, config
        ):
            self.best = snap
        for old in before:
            if old is not None and old is not self.last and old is not self.best:
                old.state = None
        self.evaluations.append(snap)
        if self.on_score is not None:
            self.on_score(snap)
        if config.run.stop_on_convergence and snap.converged(
            config.run.success_threshold, config.run.gap_threshold
        ):
            self.converged = snap


class InProcessEvaluator(Evaluator):
    """Scores each snapshot at once, on ``eval_set``, in this process.

    Args:
        eval_set: the run's fixed evaluation set.
        (the rest as :class:`Evaluator`'s)
    """

    def __init__(
        self,
        config: TrainConfig,
        spec: ModelSpec,
        policy: Callable[[np.ndarray], np.ndarray],
        eval_set: EvaluationSet,
        on_score: Callable[[Evaluation], None] | None = None,
    ):
        super().__init__(config, spec, policy, on_score)
        self.eval_set = eval_set

    def submit(self, snap: Evaluation) -> None:
        """Score ``snap`` now (through the live policy: the snapshot was just taken)."""
        self._record(snap, self.eval_set.evaluate(self.policy)[0])


class BackgroundEvaluator(Evaluator):
    """Scores snapshots in an :class:`EvaluationProcess` while training goes on.

    If the process fails (e.g. a script without an ``if __name__ == "__main__":`` guard,
    which a spawned child re-runs), it scores here from then on, the snapshots the process
    had not scored first.

    Args:
        process: the started evaluation process (it owns the evaluation set).
        (the rest as :class:`Evaluator`'s)
    """

    def __init__(
        self,
        config: TrainConfig,
        spec: ModelSpec,
        policy: Callable[[np.ndarray], np.ndarray],
        process: EvaluationProcess,
        on_score: Callable[[Evaluation], None] | None = None,
    ):
        super().__init__(config, spec, policy, on_score)
        self.process: EvaluationProcess | None = process
        self._sent: list[Evaluation] = []  # sent to the process, not yet scored
        self._here: EvaluationSet | None = None  # after a failure: scored here

    def submit(self, snap: Evaluation) -> None:
        """Send ``snap`` to the process, once at most ``MAX_PENDING_EVALUATIONS - 1`` others
        wait there."""
        if self.process is not None:
            self._collect(wait_for=MAX_PENDING_EVALUATIONS - 1)
        if self.process is None:  # it failed, now or before
            assert self._here is not None  # set by _fall_back
            self._record(snap, self._here.evaluate(self.policy)[0])
            return
        self._sent.append(snap)
        try:
            assert snap.state is not None  # taken with its weights
            self.process.submit(snap.state, self.spec)
        except RuntimeError as exc:
            self._fall_back(exc)

    def ready(self) -> bool:
        """Whether the process has a score in."""
        return self.process is not None and self.process.ready()

    def poll(self) -> None:
        """Record the scores the process has sent."""
        if self.process is not None:
            self._collect(wait_for=self.process.pending)

    def drain(self) -> None:
        """Record every score still pending, waiting for them."""
        if self.process is not None:
            self._collect(wait_for=0)

    def close(self) -> None:
        """Stop the process."""
        if self.process is not None:
            self.process.close()

    def _collect(self, wait_for: int) -> None:
        """Record the scores that are in, waiting until at most ``wait_for`` are pending
        (none after a converged one: the run stops there)."""
        process = self.process
        assert process is not None  # callers check
        try:
            while self.converged is None and (process.ready() or process.pending > wait_for):
                self._record(self._sent.pop(0), process.result())
        except RuntimeError as exc:
            self._fall_back(exc)

    def _fall_back(self, exc: RuntimeError) -> None:
        """Score here from now on, the snapshots the process had not scored first."""
        log.warning("evaluating in the training process: %s", exc)
        if self.process is not None:
            self.process.close()
        self.process = None
        config = self.config
        self._here = EvaluationSet(config.env, config.run.eval_episodes, config.run.eval_seed)
        while self._sent and self.converged is None:
            snap = self._sent.pop(0)
            assert snap.state is not None  # not recorded yet: it has its weights
            self._record(snap, self._here.evaluate(snapshot_policy(self.spec, snap.state))[0])
