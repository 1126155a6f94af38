"""Publications that must reach their subscribers although a subscriber, the router or a
link restarts, through Zenoh's own reliability features (``zenoh.ext``):

- :func:`declare_publisher`: an advanced publisher. It keeps a cache of its last samples for
  subscribers that missed them, numbers every sample, announces its last number with a
  heartbeat, and declares a liveliness token so subscribers notice it (again).
- :func:`declare_subscriber`: an advanced subscriber. It asks every publisher's cache for
  what it holds when it starts and when a publisher appears (history), asks for the samples
  a jump in the numbers or a heartbeat says it missed before it delivers later ones
  (recovery), and reports what no cache holds any more (``on_miss``).

What a publisher's cache no longer holds is lost, and counted; a publisher that stops takes
its cache with it. Subscribers receive a sample again when they fetch a cache whose samples
they already had (after their own restart), so what they do with a sample must be
idempotent. Samples without a sequence number (``zenoh.Session.put``: a tool, a test) come
through a plain subscriber on the same key, without recovery.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import zenoh
import zenoh.ext
from google.protobuf.message import Message

from uavoran.wire.codec import encode

HEARTBEAT_S = 0.5
"""How often [s] a publisher announces its last sequence number."""


def declare_publisher(
    session: zenoh.Session, key_expr: str, cache_samples: int
) -> zenoh.ext.AdvancedPublisher:
    """An advanced publisher on ``key_expr`` with congestion control BLOCK (a sample that
    must not be lost is never dropped for a full queue), a cache of its last
    ``cache_samples`` samples, and a heartbeat every :data:`HEARTBEAT_S` while it publishes
    (so a subscriber that missed the last samples of a burst asks for them)."""
    block = zenoh.CongestionControl.BLOCK
    return zenoh.ext.declare_advanced_publisher(
        session,
        key_expr,
        congestion_control=block,
        cache=zenoh.ext.CacheConfig(
            cache_samples, replies_config=zenoh.ext.RepliesConfig(congestion_control=block)
        ),
        sample_miss_detection=zenoh.ext.MissDetectionConfig(
            heartbeat=None, sporadic_heartbeat=HEARTBEAT_S
        ),
        publisher_detection=True,
    )


def publish(publisher: zenoh.ext.AdvancedPublisher, message: Message) -> None:
    """Encode ``message`` and publish it through ``publisher``."""
    data, encoding = encode(message)
    publisher.put(data, encoding=encoding)


def declare_subscriber(
    session: zenoh.Session,
    key_expr: str,
    callback: Callable[[zenoh.Sample], None],
    *,
    on_miss: Callable[[zenoh.ext.Miss], None],
) -> list[Any]:
    """Subscribe to ``key_expr`` with history (the publishers' caches, on start and whenever
    a publisher appears) and recovery (heartbeats); ``on_miss`` hears of the
    samples no cache held any more. Samples without a sequence number come through a plain
    subscriber. The listener and both subscribers, to undeclare."""

    def on_sequenced(sample: zenoh.Sample) -> None:
        if sample.source_info is not None:
            callback(sample)

    def on_plain(sample: zenoh.Sample) -> None:
        if sample.source_info is None:
            callback(sample)

    subscriber = zenoh.ext.declare_advanced_subscriber(
        session,
        key_expr,
        on_sequenced,
        history=zenoh.ext.HistoryConfig(detect_late_publishers=True),
        recovery=zenoh.ext.RecoveryConfig(periodic_queries=None, heartbeat=True),
    )
    plain = session.declare_subscriber(key_expr, on_plain)
    return [subscriber.sample_miss_listener(on_miss), subscriber, plain]
