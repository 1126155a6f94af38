"""``oran/v1/registry/events``: a ModelRegistered makes the xApp fetch that model in the
background and swap it in as the latest of its scenario (hot reload)."""

from __future__ import annotations

import logging

import zenoh

from services.near_rt_ric.inference.policies import PolicyStore
from uavoran.wire import keys
from uavoran.wire.codec import decode
from uavoran.wire.errors import WireError
from uavoran.wire.messages import ModelRegistered

log = logging.getLogger(__name__)


def declare_registry_events(session: zenoh.Session, policies: PolicyStore) -> zenoh.Subscriber:
    """Subscribe to the registry events; a malformed one is logged and dropped."""

    def on_sample(sample: zenoh.Sample) -> None:
        try:
            event = decode(ModelRegistered, sample.payload, sample.encoding)
            keys.chunk(event.model_id, "model id")
            keys.chunk(event.scenario, "scenario")
        except WireError as exc:
            log.warning("registry event dropped: %s", exc)
            return
        log.info("model %s registered for %s", event.model_id, event.scenario)
        policies.refresh(event)

    return session.declare_subscriber(keys.registry_events(), on_sample)
