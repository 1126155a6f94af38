"""100 concurrent xApp clients, each its own Zenoh session and thread, asking at once: no
request fails or times out, and every reply is the greedy action of the model itself."""

from __future__ import annotations

import threading

import numpy as np
import zenoh

from tests.support.loopback import client_settings
from tests.support.models import observations, saved_model
from tests.support.xapp import ask, publish
from uavoran.model.policy import GreedyPolicy
from uavoran.wire.errors import WireError
from uavoran.wire.session import open_session

CLIENTS = 100
REQUESTS_PER_CLIENT = 5


def test_a_hundred_concurrent_clients_get_every_answer_right(
    client: zenoh.Session, router_endpoint: str
) -> None:
    model = saved_model(seed=6)
    publish(client, model)
    batch = observations(CLIENTS * REQUESTS_PER_CLIENT, seed=2).reshape(
        CLIENTS, REQUESTS_PER_CLIENT, -1
    )
    actions = np.full((CLIENTS, REQUESTS_PER_CLIENT), -1)
    errors: list[str] = []
    start = threading.Barrier(CLIENTS)

    def uav(i: int, session: zenoh.Session) -> None:
        start.wait()
        for j, observation in enumerate(batch[i]):
            try:
                reply = ask(session, observation, uav_id=f"uav-{i}")
            except WireError as exc:  # a timeout included
                errors.append(f"uav-{i} request {j}: {exc!r}")
            else:
                actions[i, j] = reply.action

    sessions = [open_session(client_settings(router_endpoint)) for _ in range(CLIENTS)]
    try:
        threads = [threading.Thread(target=uav, args=(i, s)) for i, s in enumerate(sessions)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    finally:
        for session in sessions:
            session.close()
    assert errors == []
    expected = GreedyPolicy(model).q_values(batch.reshape(CLIENTS * REQUESTS_PER_CLIENT, -1))
    assert actions.tolist() == expected.argmax(axis=1).reshape(actions.shape).tolist()
