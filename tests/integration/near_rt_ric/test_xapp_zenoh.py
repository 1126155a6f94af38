"""The action queryable against a real SDL: the greedy action and Q-values of the latest or
a named model, equal to the model's own GreedyPolicy; errors for what cannot be answered."""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import gymnasium
import numpy as np
import pytest
import zenoh

import uavoran.env  # noqa: F401 - registers uavoran/UavTrajectory-v0
from services.near_rt_ric.app import NearRtRic
from tests.support.loopback import wait_until
from tests.support.models import observations, saved_model
from tests.support.xapp import ask, publish
from uavoran.env.config import EnvConfig
from uavoran.model.policy import GreedyPolicy
from uavoran.wire import keys
from uavoran.wire.codec import decode, encoding_of
from uavoran.wire.errors import RemoteError
from uavoran.wire.messages import ActionReply, ActionRequest, Error, Telemetry


def env_observations(n: int) -> np.ndarray:
    """``n`` real observations of the base scenario (the paper's patch form, which the stub
    models take), along a random flight."""
    env = gymnasium.make("uavoran/UavTrajectory-v0", config=EnvConfig(scenario="base")).unwrapped
    obs, _ = env.reset(seed=0)
    rows = [obs]
    rng = np.random.default_rng(0)
    while len(rows) < n:
        obs, _, terminated, truncated, _ = env.step(int(rng.integers(4)))
        rows.append(obs if not (terminated or truncated) else env.reset()[0])
    return np.stack(rows).astype(np.float32)


def assert_answers_like(reply: ActionReply, policy: GreedyPolicy, observation: np.ndarray) -> None:
    """``reply`` is what ``policy`` itself says about ``observation``."""
    q_values = policy.q_values(observation[None])[0]
    assert reply.model_id == policy.model_id
    assert reply.action == int(q_values.argmax())
    np.testing.assert_allclose(reply.q_values, q_values, rtol=1e-5, atol=1e-5)  # batch rounding
    assert reply.latency_us > 0


def test_latest_model_answers_like_its_greedy_policy(client: zenoh.Session) -> None:
    model = saved_model(seed=1)
    publish(client, model)
    policy = GreedyPolicy(model)
    for observation in [*env_observations(5), *observations(5)]:
        assert_answers_like(ask(client, observation), policy, observation)


def test_named_model_and_latest(client: zenoh.Session, xapp: NearRtRic) -> None:
    old, new = saved_model(seed=1), saved_model(seed=2)
    publish(client, old, created_unix_ms=1_000)
    publish(client, new, created_unix_ms=2_000)
    # the registry events reach the xApp asynchronously: wait for the newer one to win
    assert wait_until(lambda: xapp.actions.policies.latest().get("base") == new.model_id)
    observation = observations(1)[0]
    assert_answers_like(
        ask(client, observation, model_id=old.model_id), GreedyPolicy(old), observation
    )
    assert_answers_like(ask(client, observation), GreedyPolicy(new), observation)
    other = saved_model(seed=3, scenario="env1")
    publish(client, other)
    assert_answers_like(ask(client, observation, scenario="env1"), GreedyPolicy(other), observation)
    assert ask(client, observation).model_id == new.model_id


def test_concurrent_requests_answer_each_its_own(client: zenoh.Session) -> None:
    model = saved_model(seed=4)
    publish(client, model)
    policy = GreedyPolicy(model)
    batch = observations(64, seed=1)
    with ThreadPoolExecutor(16) as pool:
        replies = list(pool.map(lambda obs: ask(client, obs), batch))
    expected = policy.q_values(batch)
    assert [r.action for r in replies] == expected.argmax(axis=1).tolist()
    np.testing.assert_allclose([r.q_values for r in replies], expected, rtol=1e-5, atol=1e-5)


def refusal(session: zenoh.Session, payload: bytes | None, encoding: zenoh.Encoding) -> Error:
    """The Error the xApp answers a raw query with (the test fails on any other answer)."""
    options: dict[str, object] = {"timeout": 10.0, "encoding": encoding}
    if payload is not None:
        options["payload"] = payload
    answers = list(session.get(keys.xapp_action(), **options))
    assert len(answers) == 1 and answers[0].err is not None, "expected one error reply"
    return decode(Error, answers[0].err.payload, answers[0].err.encoding)


def test_bad_requests_get_errors_and_the_xapp_keeps_serving(client: zenoh.Session) -> None:
    model = saved_model(seed=5)
    publish(client, model)
    good = ActionRequest(uav_id="uav-1", scenario="base", observation=observations(1)[0].tolist())
    request_encoding = encoding_of(ActionRequest)
    invalid = Error.CODE_INVALID_ARGUMENT
    cases = [
        (good.SerializeToString(), encoding_of(Telemetry), invalid),  # wrong encoding
        (b"\xff\x00garbage\x17", request_encoding, invalid),  # not a message
        (None, request_encoding, invalid),  # no payload
        (ActionRequest(scenario="base", observation=[0.5] * 10), request_encoding, invalid),
        (ActionRequest(scenario="base"), request_encoding, invalid),  # no observation
        (ActionRequest(scenario="base", observation=[math.nan] * 250), request_encoding, invalid),
        (ActionRequest(scenario="no/such", observation=[0.0] * 250), request_encoding, invalid),
        (ActionRequest(scenario="", observation=[0.0] * 250), request_encoding, invalid),
        (
            ActionRequest(scenario="nowhere", observation=[0.0] * 250),
            request_encoding,
            Error.CODE_NOT_FOUND,
        ),
        (
            ActionRequest(scenario="base", model_id="m-missing", observation=[0.0] * 250),
            request_encoding,
            Error.CODE_NOT_FOUND,
        ),
        (
            ActionRequest(scenario="base", model_id="latest", observation=[0.0] * 250),
            request_encoding,
            invalid,
        ),
    ]
    for payload, encoding, code in cases:
        data = payload.SerializeToString() if isinstance(payload, ActionRequest) else payload
        error = refusal(client, data, encoding)
        assert error.code == code, (payload, error)
        assert error.message and error.key_expr == keys.xapp_action()
    observation = observations(1)[0]
    assert_answers_like(ask(client, observation), GreedyPolicy(model), observation)


def test_unknown_scenario_is_not_found(client: zenoh.Session) -> None:
    with pytest.raises(RemoteError) as caught:
        ask(client, observations(1)[0], scenario="nowhere")
    assert caught.value.code == Error.CODE_NOT_FOUND
    assert "nowhere" in caught.value.reason
