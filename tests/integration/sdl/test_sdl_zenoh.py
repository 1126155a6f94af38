"""The SDL over real Zenoh sessions (router + clients on loopback), on each database:
acknowledged idempotent uploads, model and radio map queries, refusals that leave it
serving, telemetry without loss, published missions, and a restart that keeps every row."""

from __future__ import annotations

import hashlib
import sqlite3
import threading
import time

import pytest
import zenoh
from sqlalchemy import func, select

from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.settings import SdlSettings
from services.shared_data_layer.storage.tables import Base
from services.uav_oru.acked import upload_until_acked
from tests.support import factories
from tests.support.databases import reachable
from tests.support.loopback import client_settings, wait_until
from uavoran.radio.wire import radiomap_from_proto, radiomap_to_proto
from uavoran.wire import codec, keys
from uavoran.wire.errors import RemoteError
from uavoran.wire.messages import (
    Error,
    ModelArtifact,
    ModelRegistered,
    RadioMap,
    TelemetryBatch,
    TrainingRecord,
    UploadAck,
)
from uavoran.wire.query import request, request_all, upload
from uavoran.wire.session import open_session

Kind = keys.UploadKind


def _raw_upload(client: zenoh.Session, kind: Kind, data: bytes, encoding) -> UploadAck:
    for answer in client.get(keys.sdl_upload(kind), payload=data, encoding=encoding, timeout=5):
        if answer.ok is not None:
            return codec.decode(UploadAck, answer.ok.payload, answer.ok.encoding)
        raise codec.remote_error(answer.err.payload, answer.err.encoding)
    raise AssertionError("no reply")


def test_model_upload_is_acked_idempotent_announced_and_served(
    sdl: SharedDataLayer, client: zenoh.Session
) -> None:
    events: list[ModelRegistered] = []
    client.declare_subscriber(
        keys.registry_events(),
        lambda s: events.append(codec.decode(ModelRegistered, s.payload, s.encoding)),
    )
    base = factories.artifact("m-base", "base", created_unix_ms=1_000)
    ack = upload(client, Kind.MODELS, base)
    assert (ack.kind, ack.id, ack.duplicate) == ("models", "m-base", False)
    assert ack.sha256 == hashlib.sha256(base.safetensors).hexdigest()
    retry = upload(client, Kind.MODELS, base)
    assert (retry.id, retry.sha256, retry.duplicate) == (ack.id, ack.sha256, True)
    child = factories.artifact("m-env1", "env1", "m-base", seed=1, created_unix_ms=2_000)
    upload(client, Kind.MODELS, child)
    # announced once each, before its ack (the duplicate was announced already)
    assert wait_until(lambda: len(events) == 2)
    assert [(e.model_id, e.parent_model_id) for e in events] == [
        ("m-base", ""),
        ("m-env1", "m-base"),
    ]

    got = request(client, keys.sdl_model("m-base"), ModelArtifact)
    assert got.safetensors == base.safetensors and got.sha256 == ack.sha256
    latest = request(client, keys.sdl_model_latest("env1"), ModelArtifact)
    assert (latest.model_id, latest.parent_model_id) == ("m-env1", "m-base")
    assert latest.safetensors == child.safetensors
    meta = request(client, keys.sdl_model_latest(weights=False), ModelArtifact)
    assert (meta.model_id, meta.safetensors, meta.size_bytes) == (
        "m-env1",
        b"",
        len(child.safetensors),
    )
    with pytest.raises(RemoteError, match="model 'nope' is not stored") as caught:
        request(client, keys.sdl_model("nope"), ModelArtifact)
    assert caught.value.code == Error.CODE_NOT_FOUND
    with pytest.raises(RemoteError, match="no model stored for scenario 'munich'"):
        request(client, keys.sdl_model_latest("munich"), ModelArtifact)

    listed = request_all(client, keys.sdl_model_list(), ModelArtifact)  # replies in any order
    assert sorted((m.model_id, m.safetensors) for m in listed) == [("m-base", b""), ("m-env1", b"")]
    only_base = request_all(client, keys.sdl_model_list("base"), ModelArtifact)
    assert [m.model_id for m in only_base] == ["m-base"]
    assert request_all(client, keys.sdl_model_list("munich"), ModelArtifact) == []


def test_bad_uploads_get_error_replies_and_the_sdl_keeps_serving(
    sdl: SharedDataLayer, client: zenoh.Session
) -> None:
    cases = [
        (b"\xff\xff\xff\xff", codec.encoding_of(ModelArtifact), Error.CODE_INVALID_ARGUMENT),
        (b"\x0a\x02m1", codec.encoding_of(TrainingRecord), Error.CODE_INVALID_ARGUMENT),
        (b"", codec.encoding_of(ModelArtifact), Error.CODE_INVALID_ARGUMENT),
        (b"\0" * (2 * 2**20 + 1), codec.encoding_of(ModelArtifact), Error.CODE_TOO_LARGE),
    ]
    for data, encoding, code in cases:
        with pytest.raises(RemoteError) as caught:
            _raw_upload(client, Kind.MODELS, data, encoding)
        assert caught.value.code == code, caught.value
    with pytest.raises(RemoteError, match="wrong encoding"):
        upload(client, Kind.TRAININGS, factories.artifact("m1"))
    unknown_kind = keys.sdl_upload_any().replace("**", "bogus")
    with pytest.raises(RemoteError, match="not an upload key"):
        request(client, unknown_kind, UploadAck, factories.artifact("m1"))
    # still serving
    assert upload(client, Kind.MODELS, factories.artifact("m-ok")).id == "m-ok"
    assert upload(client, Kind.TRAININGS, factories.training()).id == "run-1"


def test_radio_maps_uploaded_or_from_the_library(
    sdl: SharedDataLayer, client: zenoh.Session
) -> None:
    original = factories.radio_map("custom-city", shape=(40, 30))
    assert upload(client, Kind.RADIOMAPS, radiomap_to_proto(original)).id == "custom-city"
    back = radiomap_from_proto(request(client, keys.sdl_radiomap("custom-city"), RadioMap))
    assert back.shape == (40, 30) and back.meta == {"source": "test"}
    assert (back.outage == original.outage).all()

    library = radiomap_from_proto(request(client, keys.sdl_radiomap("env2"), RadioMap))
    assert library.name == "env2" and library.shape == (201, 201)
    with sdl.sessions() as session:
        names = session.scalars(select(Base.metadata.tables["radio_maps"].c.name)).all()
    assert sorted(names) == ["custom-city", "env2"]
    with pytest.raises(RemoteError, match="unknown scenario 'atlantis'") as caught:
        request(client, keys.sdl_radiomap("atlantis"), RadioMap)
    assert caught.value.code == Error.CODE_NOT_FOUND


def test_telemetry_every_published_sample_becomes_a_row(
    sdl: SharedDataLayer, client: zenoh.Session
) -> None:
    n = 1000
    publisher = client.declare_publisher(
        keys.uav_telemetry("uav-1"),
        encoding=codec.encoding_of(factories.telemetry(0)),
        congestion_control=zenoh.CongestionControl.BLOCK,
    )
    assert wait_until(lambda: publisher.matching_status.matching)
    for step in range(n):
        publisher.put(factories.telemetry(step).SerializeToString())
    publisher.put(b"\xff\xff")  # malformed: refused, logged, nothing else lost
    assert wait_until(lambda: sdl.telemetry.stats.written == n and sdl.telemetry.stats.rejected)
    with sdl.sessions() as session:
        table = Base.metadata.tables["telemetry"]
        assert session.scalar(select(func.count()).select_from(table)) == n
        steps = session.scalars(select(table.c.step).order_by(table.c.step)).all()
    assert steps == list(range(n))


def test_a_telemetry_batch_is_stored_once_and_acked_after_the_live_samples(
    sdl: SharedDataLayer, client: zenoh.Session
) -> None:
    # steps 0-4 came live; a UAV's outbox then uploads 0-9: the five new ones are stored
    for step in range(5):
        codec.put(client, keys.uav_telemetry("uav-1"), factories.telemetry(step))
    assert wait_until(lambda: sdl.telemetry.stats.written == 5)
    batch = TelemetryBatch(samples=[factories.telemetry(step) for step in range(10)])
    ack = upload(client, Kind.TELEMETRY, batch)
    assert (ack.kind, ack.id, ack.duplicate) == ("telemetry", "mission-1", False)
    assert upload(client, Kind.TELEMETRY, batch).duplicate  # nothing new the second time
    with sdl.sessions() as session:
        table = Base.metadata.tables["telemetry"]
        steps = session.scalars(select(table.c.step).order_by(table.c.step)).all()
    assert steps == list(range(10))
    stats = sdl.telemetry.stats
    assert (stats.written, stats.uploaded, stats.recovered, stats.missing_steps) == (10, 20, 5, 0)
    # a sample that names no UAV refuses the whole batch, with a reason
    batch.samples.add(mission_id="mission-1", step=10)
    with pytest.raises(RemoteError, match="names no uav_id") as refused:
        upload(client, Kind.TELEMETRY, batch)
    assert refused.value.code == Error.CODE_INVALID_ARGUMENT


def test_stored_telemetry_is_answered_after_a_step(
    sdl: SharedDataLayer, client: zenoh.Session
) -> None:
    batch = TelemetryBatch(samples=[factories.telemetry(step) for step in (3, 0, 2, 1)])
    upload(client, Kind.TELEMETRY, batch)
    everything = request(client, keys.sdl_telemetry("uav-1", "mission-1"), TelemetryBatch)
    assert [s.step for s in everything.samples] == [0, 1, 2, 3]
    assert everything.samples[2] == factories.telemetry(2)  # the sample as it was sent
    later = request(client, keys.sdl_telemetry("uav-1", "mission-1", 1), TelemetryBatch)
    assert [s.step for s in later.samples] == [2, 3]
    other = request(client, keys.sdl_telemetry("uav-2", "mission-1"), TelemetryBatch)
    assert not other.samples
    with pytest.raises(RemoteError, match="not an integer"):
        request(client, f"{keys.sdl_telemetry('uav-1', 'mission-1')}?after_step=x", TelemetryBatch)


def test_published_missions_and_results_are_stored(
    sdl: SharedDataLayer, client: zenoh.Session
) -> None:
    codec.put(client, keys.uav_mission("uav-1"), factories.mission())
    codec.put(client, keys.uav_mission_result("uav-1"), factories.mission_result())
    tables = Base.metadata.tables

    def stored(name: str) -> int:
        with sdl.sessions() as session:
            return session.scalar(select(func.count()).select_from(tables[name]))

    assert wait_until(lambda: stored("missions") == 1 and stored("mission_results") == 1)
    ack = upload(client, Kind.MISSION_RESULTS, factories.mission_result())
    assert (ack.id, ack.duplicate) == ("mission-1", True)  # the same bytes, published before


def _counts(sdl: SharedDataLayer) -> dict[str, int]:
    with sdl.sessions() as session:
        return {
            name: session.scalar(select(func.count()).select_from(table))
            for name, table in Base.metadata.tables.items()
        }


def test_a_model_committed_but_not_announced_is_announced_by_the_next_sdl(
    sdl_settings: SdlSettings, router_endpoint: str
) -> None:
    """The outbox: a model row written as if by an SDL killed between its upload's commit and
    the announcement is announced when an SDL starts on that database; so is the newest
    announced model of each scenario, once more (an event maybe lost in the dead one's send
    queue)."""
    from services.shared_data_layer.core.db import make_engine, session_factory
    from services.shared_data_layer.storage import ingest
    from services.shared_data_layer.storage.migrate import upgrade
    from services.shared_data_layer.storage.tables import ModelRow

    engine = make_engine(sdl_settings.database_url)
    upgrade(engine)
    sessions = session_factory(engine)
    for artifact in (
        factories.artifact("m-old", "env2", created_unix_ms=1_000),
        factories.artifact("m-new", "env2", seed=1, created_unix_ms=2_000),
        factories.artifact("m-lost", "env1", seed=2, created_unix_ms=3_000),
    ):
        ingest.store(sessions, Kind.MODELS, artifact.SerializeToString())
    with sessions() as session:  # the first two were announced, the last one not
        for row in session.scalars(select(ModelRow).where(ModelRow.id != "m-lost")):
            row.announced = True
        session.commit()
    engine.dispose()
    client = open_session(client_settings(router_endpoint))
    events: list[ModelRegistered] = []
    client.declare_subscriber(
        keys.registry_events(),
        lambda s: events.append(codec.decode(ModelRegistered, s.payload, s.encoding)),
    )
    try:
        with SharedDataLayer(sdl_settings, rest=False):
            assert wait_until(lambda: len(events) >= 3)
            time.sleep(0.5)  # nothing else comes
    finally:
        client.close()
    announced = [e.model_id for e in events]
    assert announced[0] == "m-lost" and sorted(announced) == ["m-lost", "m-lost", "m-new"]
    engine = make_engine(sdl_settings.database_url)
    with session_factory(engine)() as session:
        assert session.scalar(select(func.count()).where(ModelRow.announced.is_(False))) == 0
    engine.dispose()


def test_restart_keeps_every_row(sdl_settings: SdlSettings, router_endpoint: str) -> None:
    with open_session(client_settings(router_endpoint)) as client:
        with SharedDataLayer(sdl_settings, rest=False) as first:
            assert wait_until(lambda: reachable(client))
            acks = [
                upload(client, Kind.MODELS, factories.artifact("m-base")),
                upload(client, Kind.MODELS, factories.artifact("m-env1", "env1", "m-base", 1)),
                upload(client, Kind.TRAININGS, factories.training()),
                upload(client, Kind.MISSIONS, factories.mission()),
                upload(client, Kind.MISSION_RESULTS, factories.mission_result()),
                upload(client, Kind.RADIOMAPS, radiomap_to_proto(factories.radio_map())),
            ]
            for step in range(50):
                codec.put(
                    client,
                    keys.uav_telemetry("uav-1"),
                    factories.telemetry(step),
                    congestion_control=zenoh.CongestionControl.BLOCK,
                )
            assert wait_until(lambda: first.telemetry.stats.received == 50)
        before = _counts(first)  # stop() wrote the queued telemetry
        assert before["telemetry"] == 50 and before["models"] == 2

        with SharedDataLayer(sdl_settings, rest=False) as second:
            assert _counts(second) == before
            assert wait_until(lambda: reachable(client))
            model = request(client, keys.sdl_model("m-env1"), ModelArtifact)
            assert model.parent_model_id == "m-base"
            for message, kind in [
                (factories.artifact("m-base"), Kind.MODELS),
                (factories.training(), Kind.TRAININGS),
            ]:
                again = upload(client, kind, message)
                assert again.duplicate and again.id in {a.id for a in acks}


def test_a_nul_character_is_refused_and_loses_no_other_telemetry(
    sdl: SharedDataLayer, client: zenoh.Session
) -> None:
    """PostgreSQL's text cannot hold a NUL: an upload holding one was an internal error, and
    one telemetry sample holding one failed its whole batch."""
    record = factories.training("run-nul")
    record.energy_method = "cpu\x00"
    with pytest.raises(RemoteError, match="energy_method holds a NUL character") as caught:
        upload(client, Kind.TRAININGS, record)
    assert caught.value.code == Error.CODE_INVALID_ARGUMENT
    for step in range(5):
        mission = "mission-1" if step != 2 else "mission\x00"
        sample = factories.telemetry(step, mission_id=mission)
        codec.put(client, keys.uav_telemetry("uav-1"), sample)
    stats = sdl.telemetry.stats
    assert wait_until(lambda: stats.written == 4 and stats.rejected == 1), stats
    assert upload(client, Kind.TRAININGS, factories.training("run-ok")).id == "run-ok"


def test_an_upload_while_the_database_is_unavailable_is_retried_until_acked(
    sdl: SharedDataLayer, client: zenoh.Session
) -> None:
    if sdl.engine.dialect.name != "sqlite":
        pytest.skip("the database is held off by SQLite's write lock")
    # another connection holds the write lock past the SDL's busy timeout (10 s): the SDL
    # answers CODE_UNAVAILABLE and the uploader tries again until the lock is gone
    locker = sqlite3.connect(sdl.engine.url.database, isolation_level=None)
    locker.execute("BEGIN EXCLUSIVE")
    record = factories.mission("mission-held-off")
    acks: list[UploadAck] = []
    stop = threading.Event()
    uploader = threading.Thread(
        target=lambda: acks.append(
            upload_until_acked(client, Kind.MISSIONS, record, stop, backoff_s=(0.2, 1.0))
        )
    )
    uploader.start()
    try:
        with pytest.raises(RemoteError) as refused:
            upload(client, Kind.MISSIONS, record, timeout_s=30, attempts=1)
        assert refused.value.code == Error.CODE_UNAVAILABLE
    finally:
        locker.execute("ROLLBACK")
        locker.close()
    uploader.join(timeout=60)
    stop.set()
    assert len(acks) == 1 and acks[0].id == record.mission_id
