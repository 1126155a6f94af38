"""``oran/v1/registry/events``: a ModelRegistered makes the xApp fetch that model in the
background and swap it in as the latest of its scenario (hot reload). The events come with
history and recovery from the SDL's cache (:mod:`uavoran.wire.durable`), so a router restart
does not leave the xApp flying an old model; events no cache held any more make it check the
latest model of every scenario it serves."""

from __future__ import annotations

import logging
from typing import Any

import zenoh
import zenoh.ext

from services.near_rt_ric.inference.policies import PolicyStore
from uavoran.wire import durable, keys
from uavoran.wire.codec import decode
from uavoran.wire.errors import WireError
from uavoran.wire.messages import ModelRegistered

log = logging.getLogger(__name__)


def declare_registry_events(session: zenoh.Session, policies: PolicyStore) -> list[Any]:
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

    def on_miss(miss: zenoh.ext.Miss) -> None:
        log.warning(
            "%d registry events of publisher %s lost: checking the latest models again",
            miss.nb,
            miss.source,
        )
        policies.resync()

    return durable.declare_subscriber(session, keys.registry_events(), on_sample, on_miss=on_miss)
