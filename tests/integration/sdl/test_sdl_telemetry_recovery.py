"""Telemetry the SDL missed, fetched again from the UAV's cache (Zenoh's advanced publisher
and subscriber, on a real router): the SDL stopped while a UAV publishes, and the router
closed while both run. Within the cache nothing is lost and each step is stored once; past
it the lost steps are counted (``missing_steps``, ``zenoh_missed``, ``/health``)."""

from __future__ import annotations

import httpx
import zenoh
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.bus.subscribers import CacheRefetch
from services.shared_data_layer.settings import SdlSettings
from services.shared_data_layer.storage.tables import TelemetryRow
from services.shared_data_layer.storage.telemetry import TelemetryWriter
from tests.support import factories
from tests.support.loopback import RestartableRouter, client_settings, wait_until
from uavoran.wire import codec, durable, keys
from uavoran.wire.session import open_session


def _publish(publisher: zenoh.ext.AdvancedPublisher, steps: range) -> None:
    for step in steps:
        data, encoding = codec.encode(factories.telemetry(step))
        publisher.put(data, encoding=encoding)


def _stored_steps(sdl: SharedDataLayer) -> list[int]:
    with sdl.sessions() as session:
        return list(session.scalars(select(TelemetryRow.step).order_by(TelemetryRow.step)))


def _settings(endpoint: str, sdl_settings: SdlSettings) -> SdlSettings:
    return sdl_settings.model_copy(update={"zenoh_connect": [endpoint]})


def test_a_restarted_sdl_fetches_what_it_missed_from_the_cache(
    sdl_settings: SdlSettings, router_endpoint: str
) -> None:
    with open_session(client_settings(router_endpoint)) as uav:
        publisher = durable.declare_publisher(uav, keys.uav_telemetry("uav-1"), 100)
        with SharedDataLayer(sdl_settings, rest=False) as first:
            _publish(publisher, range(20))
            assert wait_until(lambda: first.telemetry.stats.written == 20)
        _publish(publisher, range(20, 60))  # the SDL is down
        with SharedDataLayer(sdl_settings, rest=False) as second:
            assert wait_until(lambda: second.telemetry.stats.written == 40), second.telemetry.stats
            _publish(publisher, range(60, 70))
            assert wait_until(lambda: _stored_steps(second) == list(range(70)))
            stats = second.telemetry.stats
        publisher.undeclare()
    assert (stats.written, stats.duplicates, stats.missing_steps, stats.zenoh_missed) == (
        50,
        20,
        0,
        0,
    )


def test_a_gap_past_the_cache_is_counted_on_health(
    sdl_settings: SdlSettings, router_endpoint: str
) -> None:
    with open_session(client_settings(router_endpoint)) as uav:
        publisher = durable.declare_publisher(uav, keys.uav_telemetry("uav-1"), 10)
        with SharedDataLayer(sdl_settings, rest=False) as first:
            _publish(publisher, range(5))
            assert wait_until(lambda: first.telemetry.stats.written == 5)
        _publish(publisher, range(5, 35))  # 30 samples while down: the cache keeps 25-34
        with SharedDataLayer(sdl_settings, rest=True) as second:
            assert wait_until(lambda: second.telemetry.stats.written == 10), second.telemetry.stats
            # (counted once the UAV's cache was fetched again and still lacks them)
            assert wait_until(lambda: second.telemetry.stats.missing_steps == 20, 60)
            health = httpx.get(f"http://127.0.0.1:{second.rest_port}/health", timeout=10).json()
            steps = _stored_steps(second)
        publisher.undeclare()
    assert steps == [*range(5), *range(25, 35)]
    assert health["telemetry"]["missing_steps"] == 20  # steps 5-24, counted, never silent
    assert health["telemetry"]["written"] == 10


def test_samples_published_while_the_router_is_down_are_recovered(
    sdl_settings: SdlSettings,
) -> None:
    with RestartableRouter() as router:
        settings = _settings(router.endpoint, sdl_settings)
        with (
            open_session(client_settings(router.endpoint)) as uav,
            SharedDataLayer(settings, rest=False) as sdl,
        ):
            publisher = durable.declare_publisher(uav, keys.uav_telemetry("uav-1"), 100)
            _publish(publisher, range(10))
            assert wait_until(lambda: sdl.telemetry.stats.written == 10)
            router.close()
            _publish(publisher, range(10, 40))  # nobody receives these
            router.open()
            assert wait_until(lambda: _stored_steps(sdl) == list(range(40)), 30), (
                sdl.telemetry.stats
            )
            _publish(publisher, range(40, 50))
            assert wait_until(lambda: _stored_steps(sdl) == list(range(50)))
            stats = sdl.telemetry.stats
            publisher.undeclare()
    assert (stats.written, stats.missing_steps, stats.zenoh_missed) == (50, 0, 0)


def test_a_router_outage_past_the_cache_is_counted_by_zenoh_and_by_step(
    sdl_settings: SdlSettings,
) -> None:
    with RestartableRouter() as router:
        settings = _settings(router.endpoint, sdl_settings)
        with (
            open_session(client_settings(router.endpoint)) as uav,
            SharedDataLayer(settings, rest=False) as sdl,
        ):
            publisher = durable.declare_publisher(uav, keys.uav_telemetry("uav-1"), 10)
            _publish(publisher, range(5))
            assert wait_until(lambda: sdl.telemetry.stats.written == 5)
            router.close()
            _publish(publisher, range(5, 35))  # the cache keeps 25-34
            router.open()
            stats = sdl.telemetry.stats
            assert wait_until(lambda: stats.written == 15 and stats.zenoh_missed == 20, 30), stats
            steps = _stored_steps(sdl)
            publisher.undeclare()
    assert steps == [*range(5), *range(25, 35)]
    assert stats.missing_steps == 20


def test_a_gap_the_cache_still_holds_is_fetched_again(
    store: sessionmaker[Session], router_endpoint: str
) -> None:
    # the race after a restart: the subscriber's history missed a UAV whose route was not
    # known yet, and its live samples came first, so steps 5-19 were never delivered
    writer = TelemetryWriter(store, batch_size=100, flush_interval_s=0.05)
    with (
        open_session(client_settings(router_endpoint)) as uav,
        open_session(client_settings(router_endpoint)) as sdl_session,
    ):
        publisher = durable.declare_publisher(uav, keys.uav_telemetry("uav-1"), 100)
        _publish(publisher, range(21))  # in the UAV's cache
        refetch = CacheRefetch(sdl_session, writer, _submit_to(writer))
        writer.on_gap = refetch.request
        writer.start()
        for step in [*range(5), 20]:
            data, encoding = codec.encode(factories.telemetry(step))
            writer.submit(keys.uav_telemetry("uav-1"), data, str(encoding))
        assert wait_until(lambda: writer.stats.written == 21, timeout_s=60), writer.stats
        refetch.undeclare()
        writer.stop()
        publisher.undeclare()
    with store() as session:
        steps = list(session.scalars(select(TelemetryRow.step).order_by(TelemetryRow.step)))
    assert steps == list(range(21))
    assert writer.stats.missing_steps == 0 and writer.stats.duplicates == 6


def _submit_to(writer: TelemetryWriter):
    def submit(sample: zenoh.Sample) -> None:
        writer.submit(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))

    return submit
