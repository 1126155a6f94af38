"""The batcher: everything queued while a forward pass runs goes into the next one (up to
``max_batch``), one pass per policy, each request answered with its own row."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from services.near_rt_ric.inference.batcher import Batcher
from services.near_rt_ric.inference.errors import InvalidRequest, Stopping
from tests.support.models import observations, saved_model
from uavoran.model.policy import GreedyPolicy


class GatedPolicy(GreedyPolicy):
    """A GreedyPolicy whose first forward pass waits for :attr:`release`; it records the
    batch size of every pass."""

    def __init__(self, seed: int) -> None:
        super().__init__(saved_model(seed))
        self.entered = threading.Event()
        self.release = threading.Event()
        self.batches: list[int] = []

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        self.entered.set()
        self.release.wait()
        self.batches.append(len(obs))
        return super().q_values(obs)


@contextmanager
def running(max_batch: int = 256) -> Iterator[Batcher]:
    """A started batcher, stopped after the block."""
    batcher = Batcher(max_batch)
    batcher.start()
    try:
        yield batcher
    finally:
        batcher.stop()


@pytest.fixture
def batcher() -> Iterator[Batcher]:
    """A started batcher taking up to 256 requests per pass."""
    with running() as service:
        yield service


def test_requests_queued_during_a_pass_share_the_next(batcher: Batcher) -> None:
    policy = GatedPolicy(seed=1)
    obs = observations(21)
    first = batcher.submit(policy, obs[0])
    assert policy.entered.wait(timeout=30)
    rest = [batcher.submit(policy, row) for row in obs[1:]]
    policy.release.set()
    decisions = [future.result(timeout=30) for future in [first, *rest]]
    assert policy.batches == [1, 20]
    expected = GreedyPolicy(policy.model).q_values(obs)
    np.testing.assert_allclose([d.q_values for d in decisions], expected, rtol=1e-5, atol=1e-6)
    assert [d.action for d in decisions] == expected.argmax(axis=1).tolist()
    assert {d.model_id for d in decisions} == {policy.model_id}


def test_a_drain_takes_at_most_max_batch() -> None:
    policy = GatedPolicy(seed=1)
    obs = observations(21)
    with running(max_batch=8) as batcher:
        futures = [batcher.submit(policy, obs[0])]
        assert policy.entered.wait(timeout=30)
        futures += [batcher.submit(policy, row) for row in obs[1:]]
        policy.release.set()
        for future in futures:
            future.result(timeout=30)
    assert policy.batches == [1, 8, 8, 4]


def test_one_pass_per_policy(batcher: Batcher) -> None:
    gate, other = GatedPolicy(seed=1), GatedPolicy(seed=2)
    other.release.set()
    obs = observations(7)
    first = batcher.submit(gate, obs[0])
    assert gate.entered.wait(timeout=30)
    mixed = [batcher.submit(gate if i % 2 else other, row) for i, row in enumerate(obs[1:])]
    gate.release.set()
    decisions = [future.result(timeout=30) for future in [first, *mixed]]
    assert (gate.batches, other.batches) == ([1, 3], [3])
    assert [d.model_id for d in decisions[1:]] == [
        (gate if i % 2 else other).model_id for i in range(6)
    ]


def test_a_bad_observation_is_refused_alone(batcher: Batcher) -> None:
    policy = GreedyPolicy(saved_model(seed=1))
    refused = batcher.submit(policy, np.zeros(10, np.float32))
    with pytest.raises(InvalidRequest, match="expects 250"):
        refused.result(timeout=30)
    infinite = np.full(250, np.inf, np.float32)
    with pytest.raises(InvalidRequest, match="infinite"):
        batcher.submit(policy, infinite).result(timeout=30)
    assert batcher.submit(policy, observations(1)[0]).result(timeout=30).model_id == policy.model_id


def test_stopped_batcher_refuses() -> None:
    with running() as batcher:
        pass
    future = batcher.submit(GreedyPolicy(saved_model(seed=1)), observations(1)[0])
    with pytest.raises(Stopping):
        future.result(timeout=30)


def test_stop_answers_what_is_queued() -> None:
    policy = GatedPolicy(seed=1)
    obs = observations(6)
    batcher = Batcher(256)
    batcher.start()
    futures = [batcher.submit(policy, obs[0])]
    assert policy.entered.wait(timeout=30)
    futures += [batcher.submit(policy, row) for row in obs[1:]]
    stopper = threading.Thread(target=batcher.stop)
    stopper.start()
    policy.release.set()
    stopper.join()
    assert [f.result(timeout=0).model_id for f in futures] == [policy.model_id] * 6
    assert policy.batches == [1, 5]
