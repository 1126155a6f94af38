"""Hot reload: a model registered while requests flow (over Zenoh and REST, from several
threads) is swapped in with no failed request; an older model does not replace the latest;
malformed registry events are dropped."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import httpx
import numpy as np
import pytest
import zenoh

from services.near_rt_ric.app import NearRtRic
from tests.support.loopback import wait_until
from tests.support.models import observations, saved_model
from tests.support.xapp import ask, publish
from uavoran.model.policy import GreedyPolicy
from uavoran.wire import keys
from uavoran.wire.codec import encoding_of, put
from uavoran.wire.messages import ModelRegistered, Telemetry

Answer = tuple[str, int, list[float]]  # model id, action, Q-values


class Flow(threading.Thread):
    """A UAV asking for actions in a loop until stopped; it keeps every answer and error."""

    def __init__(self, ask_once: Callable[[np.ndarray], Answer], observation: np.ndarray) -> None:
        super().__init__(daemon=True)
        self.ask_once, self.observation = ask_once, observation
        self.answers: list[Answer] = []
        self.errors: list[Exception] = []
        self.halt = threading.Event()

    def run(self) -> None:
        while not self.halt.is_set():
            try:
                self.answers.append(self.ask_once(self.observation))
            except Exception as exc:
                self.errors.append(exc)

    def saw(self, model_id: str) -> bool:
        """Whether some answer came from ``model_id``."""
        return any(answer[0] == model_id for answer in list(self.answers))


def test_registered_model_swaps_in_with_no_failed_request(
    xapp: NearRtRic, client: zenoh.Session
) -> None:
    old, new = saved_model(seed=1), saved_model(seed=2)
    publish(client, old)
    policies = {old.model_id: GreedyPolicy(old), new.model_id: GreedyPolicy(new)}

    def over_zenoh(observation: np.ndarray) -> Answer:
        reply = ask(client, observation)
        return reply.model_id, reply.action, list(reply.q_values)

    http = httpx.Client(base_url=f"http://127.0.0.1:{xapp.rest_port}", timeout=30)

    def over_rest(observation: np.ndarray) -> Answer:
        response = http.post(
            "/v1/action",
            json={"uav_id": "uav-r", "scenario": "base", "observation": observation.tolist()},
        )
        response.raise_for_status()
        answer = response.json()
        return answer["model_id"], answer["action"], answer["q_values"]

    obs = observations(6)
    flows = [Flow(over_zenoh, row) for row in obs[:4]] + [Flow(over_rest, row) for row in obs[4:]]
    try:
        for flow in flows:
            flow.start()
        assert wait_until(lambda: all(len(f.answers) >= 5 for f in flows), timeout_s=60)
        publish(client, new)
        assert wait_until(lambda: all(f.saw(new.model_id) for f in flows), timeout_s=60)
        assert wait_until(lambda: all(f.answers[-1][0] == new.model_id for f in flows))
    finally:
        for flow in flows:
            flow.halt.set()
        for flow in flows:
            flow.join()
        http.close()
    for flow in flows:
        assert flow.errors == []
        ids = [answer[0] for answer in flow.answers]
        switch = ids.index(new.model_id)
        assert set(ids[:switch]) == {old.model_id} and set(ids[switch:]) == {new.model_id}
        for model_id, action, q_values in {(a[0], a[1], tuple(a[2])) for a in flow.answers}:
            expected = policies[model_id].q_values(flow.observation[None])[0]
            assert action == int(expected.argmax())
            np.testing.assert_allclose(q_values, expected, rtol=1e-5, atol=1e-6)


def test_an_older_registered_model_does_not_replace_the_latest(
    xapp: NearRtRic, client: zenoh.Session
) -> None:
    newer, older = saved_model(1), saved_model(2)
    elsewhere, marker = saved_model(3, scenario="env1"), saved_model(4, scenario="env1")
    observation = observations(1)[0]
    publish(client, elsewhere, created_unix_ms=1_000)
    assert ask(client, observation, scenario="env1").model_id == elsewhere.model_id
    publish(client, newer, created_unix_ms=2_000)
    assert ask(client, observation).model_id == newer.model_id
    publish(client, older, created_unix_ms=1_000)
    publish(client, marker, created_unix_ms=2_000)  # its event comes after the older model's
    assert wait_until(lambda: xapp.actions.policies.latest().get("env1") == marker.model_id)
    assert xapp.actions.policies.latest()["base"] == newer.model_id
    assert ask(client, observation).model_id == newer.model_id


def test_malformed_registry_events_are_dropped(
    xapp: NearRtRic, client: zenoh.Session, caplog: pytest.LogCaptureFixture
) -> None:
    first, second = saved_model(seed=1), saved_model(seed=2)
    observation = observations(1)[0]
    publish(client, first)
    assert ask(client, observation).model_id == first.model_id
    caplog.set_level(logging.INFO, logger="services.near_rt_ric")
    event_encoding = encoding_of(ModelRegistered)
    client.put(keys.registry_events(), b"\xff\x00garbage", encoding=event_encoding)
    client.put(keys.registry_events(), b"", encoding=encoding_of(Telemetry))
    put(client, keys.registry_events(), ModelRegistered(model_id="a/b", scenario="base"))
    ghost = ModelRegistered(model_id="m-ghost", scenario="base", created_unix_ms=2**50)
    put(client, keys.registry_events(), ghost)

    def logged(text: str) -> Callable[[], bool]:
        return lambda: any(text in record.getMessage() for record in caplog.records)

    assert wait_until(logged("'m-ghost' not loaded"), timeout_s=30)
    dropped = [r for r in caplog.records if "registry event dropped" in r.getMessage()]
    assert len(dropped) == 3
    assert ask(client, observation).model_id == first.model_id
    publish(client, second)
    assert wait_until(lambda: ask(client, observation).model_id == second.model_id, timeout_s=30)
