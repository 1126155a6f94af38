"""Real sessions on loopback: a router, clients, protobuf samples and queries between them
(authentication and TLS: test_wire_access.py)."""

import pytest
import zenoh

from tests.support.loopback import client_settings, free_endpoint, wait_until
from uavoran.wire import codec, keys
from uavoran.wire.errors import RemoteError, ReplyTimeout, WireError
from uavoran.wire.messages import ActionReply, ActionRequest, Error, Telemetry
from uavoran.wire.query import request
from uavoran.wire.session import open_session


def test_publish_and_subscribe_between_clients(router_endpoint: str) -> None:
    received: list[Telemetry] = []
    with (
        open_session(client_settings(router_endpoint)) as sub,
        open_session(client_settings(router_endpoint)) as pub,
    ):

        def on_sample(sample: zenoh.Sample) -> None:
            received.append(codec.decode(Telemetry, sample.payload, sample.encoding))

        subscriber = sub.declare_subscriber(keys.uav_telemetry(keys.ANY), on_sample)
        publisher = pub.declare_publisher(keys.uav_telemetry("u1"))
        assert wait_until(lambda: publisher.matching_status.matching)
        for step in range(5):
            codec.put(pub, keys.uav_telemetry("u1"), Telemetry(uav_id="u1", step=step))
        assert wait_until(lambda: len(received) == 5)
        subscriber.undeclare()
    assert [t.step for t in received] == [0, 1, 2, 3, 4]


def test_request_reply_and_error_reply(router_endpoint: str) -> None:
    def on_query(query: zenoh.Query) -> None:
        action_request = codec.decode(ActionRequest, query.payload, query.encoding)
        if not action_request.observation:
            codec.reply_error(query, Error.CODE_INVALID_ARGUMENT, "empty observation")
            return
        q_values = list(action_request.observation)
        best = q_values.index(max(q_values))
        codec.reply(query, ActionReply(action=best, model_id="m1", q_values=q_values))

    with (
        open_session(client_settings(router_endpoint)) as server,
        open_session(client_settings(router_endpoint)) as client,
    ):
        server.declare_queryable(keys.xapp_action(), on_query)
        message = ActionRequest(uav_id="u1", scenario="base", observation=[0.1, 0.9, 0.3])
        assert wait_until(lambda: _answers(client, message))
        reply = request(client, keys.xapp_action(), ActionReply, message, timeout_s=2)
        assert (reply.action, reply.model_id) == (1, "m1")
        with pytest.raises(RemoteError, match="empty observation") as caught:
            request(client, keys.xapp_action(), ActionReply, ActionRequest(), timeout_s=2)
        assert caught.value.code == Error.CODE_INVALID_ARGUMENT
        with pytest.raises(ReplyTimeout):
            request(client, keys.sdl_model("nobody-serves-this"), ActionReply, timeout_s=0.2)


def _answers(client: zenoh.Session, message: ActionRequest) -> bool:
    try:
        request(client, keys.xapp_action(), ActionReply, message, timeout_s=0.5)
    except ReplyTimeout:
        return False
    return True


def test_unreachable_router_is_a_clear_error() -> None:
    with pytest.raises(WireError, match="cannot open a Zenoh client session"):
        open_session(client_settings(free_endpoint()))
