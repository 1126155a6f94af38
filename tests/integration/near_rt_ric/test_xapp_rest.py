"""The REST API served by uvicorn in front of a real SDL: ``POST /v1/action`` answers like
the model's GreedyPolicy; 422 for bad bodies, 404 for unknown models, 503 without an SDL;
``GET /health``; OpenAPI docs."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import numpy as np
import pytest
import zenoh

from services.near_rt_ric.app import NearRtRic
from services.near_rt_ric.inference.batcher import NON_FINITE_Q
from tests.support.loopback import client_settings, wait_until
from tests.support.models import OBS_DIM, observations, saved_model
from tests.support.xapp import publish, start_xapp, xapp_answers
from uavoran.model.policy import GreedyPolicy
from uavoran.wire.session import open_session


@pytest.fixture
def api(xapp: NearRtRic, client: zenoh.Session) -> Iterator[httpx.Client]:
    """An HTTP client of the xApp (whose SDL the ``client`` session reaches)."""
    with httpx.Client(base_url=f"http://127.0.0.1:{xapp.rest_port}", timeout=30) as http:
        yield http


def body(observation: np.ndarray, **fields: object) -> dict[str, object]:
    """A JSON body of ``POST /v1/action``."""
    return {"uav_id": "uav-1", "scenario": "base", "observation": observation.tolist(), **fields}


def test_action_answers_like_the_greedy_policy(
    api: httpx.Client, client: zenoh.Session, xapp: NearRtRic
) -> None:
    old, new = saved_model(seed=1), saved_model(seed=2)
    publish(client, old, created_unix_ms=1_000)
    publish(client, new, created_unix_ms=2_000)
    # the registry events reach the xApp asynchronously: wait for the newer one to win
    assert wait_until(lambda: xapp.actions.policies.latest().get("base") == new.model_id)
    obs = observations(4)
    for policy, extra in [(GreedyPolicy(new), {}), (GreedyPolicy(old), {"model_id": old.model_id})]:
        expected = policy.q_values(obs)
        for row, q_values in zip(obs, expected, strict=True):
            response = api.post("/v1/action", json=body(row, **extra))
            assert response.status_code == 200, response.text
            answer = response.json()
            assert answer["model_id"] == policy.model_id
            assert answer["action"] == int(q_values.argmax())
            # one row here, a batch of one in the xApp: float32 sums may round differently
            np.testing.assert_allclose(answer["q_values"], q_values, rtol=1e-5, atol=1e-5)
            assert answer["latency_us"] >= 0


def test_bad_bodies_are_422_with_a_reason(api: httpx.Client, client: zenoh.Session) -> None:
    publish(client, saved_model(seed=1))
    good = body(observations(1)[0])
    bad_bodies = [
        {k: v for k, v in good.items() if k != "observation"},
        {k: v for k, v in good.items() if k != "scenario"},
        {**good, "observation": []},
        {**good, "observation": ["a"] * 250},
        {**good, "observation": 3.0},
        {**good, "scenario": "no/such"},
        {**good, "uav_id": ""},
        {**good, "model_id": "a b"},
        {**good, "deadline": 50},
    ]
    for bad in bad_bodies:
        response = api.post("/v1/action", json=bad)
        assert response.status_code == 422, (bad, response.text)
        assert response.json()["detail"]
    assert api.post("/v1/action", content=b"{not json").status_code == 422
    short = api.post("/v1/action", json={**good, "observation": [0.5] * 10})
    assert short.status_code == 422
    assert "observation of 10 values" in short.json()["detail"]
    assert "expects 250" in short.json()["detail"]
    assert api.post("/v1/action", json=good).status_code == 200


def test_unknown_scenario_or_model_is_404(api: httpx.Client, client: zenoh.Session) -> None:
    observation = observations(1)[0]
    response = api.post("/v1/action", json=body(observation, scenario="nowhere"))
    assert response.status_code == 404 and "nowhere" in response.json()["detail"]
    publish(client, saved_model(seed=1))
    response = api.post("/v1/action", json=body(observation, model_id="m-missing"))
    assert response.status_code == 404 and "m-missing" in response.json()["detail"]


def test_health_and_docs(api: httpx.Client, client: zenoh.Session) -> None:
    health = api.get("/health").json()
    assert health == {
        "live": True,
        "ready": True,
        "zenoh_open": True,
        "sdl_reachable": True,
        "models_cached": 0,
        "latest": {},
    }
    model = saved_model(seed=1)
    publish(client, model)
    assert api.post("/v1/action", json=body(observations(1)[0])).status_code == 200
    health = api.get("/health").json()
    assert health["models_cached"] == 1 and health["latest"] == {"base": model.model_id}
    assert api.get("/docs").status_code == 200
    paths = api.get("/openapi.json").json()["paths"]
    assert {"/v1/action", "/health"} <= set(paths)


def test_without_an_sdl_503_and_not_ready(router_endpoint: str) -> None:
    xapp = start_xapp(router_endpoint, fetch_timeout_s=0.3)
    try:
        with open_session(client_settings(router_endpoint)) as session:
            assert wait_until(lambda: xapp_answers(session))
        url = f"http://127.0.0.1:{xapp.rest_port}"
        response = httpx.post(f"{url}/v1/action", json=body(observations(1)[0]), timeout=30)
        assert response.status_code == 503
        assert "did not answer" in response.json()["detail"]
        health = httpx.get(f"{url}/health", timeout=30).json()
        assert health["live"] and not health["ready"] and not health["sdl_reachable"]
    finally:
        xapp.stop()


def test_an_observation_that_overflows_the_network_is_422(
    api: httpx.Client, client: zenoh.Session
) -> None:
    """Finite float32 values far out of range made the Q-values NaN: the answer was action 0
    with ``null`` Q-values."""
    publish(client, saved_model(seed=1))
    response = api.post("/v1/action", json=body(np.full(OBS_DIM, 3e38)))
    assert response.status_code == 422
    assert response.json() == {"detail": NON_FINITE_Q}
    assert api.post("/v1/action", json=body(observations(1)[0])).status_code == 200
