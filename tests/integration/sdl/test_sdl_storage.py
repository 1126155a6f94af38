"""The SQL store, on SQLite and PostgreSQL: migration, idempotent uploads of every kind,
reads (latest, lineage), telemetry batches."""

from __future__ import annotations

import hashlib
import sqlite3
from pathlib import Path

import pytest
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import func, select, text
from sqlalchemy.orm import Session, sessionmaker

from services.shared_data_layer.core.db import make_engine, session_factory
from services.shared_data_layer.storage import ingest, reads
from services.shared_data_layer.storage.ingest import Rejected
from services.shared_data_layer.storage.migrate import current_revision, head_revision, upgrade
from services.shared_data_layer.storage.tables import Base, TelemetryRow
from services.shared_data_layer.storage.telemetry import TelemetryWriter
from tests.support import factories
from tests.support.loopback import wait_until
from uavoran.radio.wire import radiomap_from_proto, radiomap_to_proto
from uavoran.wire import codec, keys
from uavoran.wire.messages import Error, ModelArtifact

Kind = keys.UploadKind


def _store(sessions: sessionmaker[Session], kind: Kind, message) -> ingest.Stored:
    return ingest.store(sessions, kind, message.SerializeToString())


def _refused(sessions: sessionmaker[Session], kind: Kind, message, code: int, match: str) -> None:
    with pytest.raises(Rejected, match=match) as caught:
        _store(sessions, kind, message)
    assert caught.value.code == code


def test_migration_builds_exactly_the_orm_schema(database_url: str) -> None:
    engine = make_engine(database_url)
    try:
        assert current_revision(engine) is None
        assert upgrade(engine) == head_revision()
        assert upgrade(engine) == head_revision()  # idempotent at start-up
        with engine.connect() as connection:
            diff = compare_metadata(MigrationContext.configure(connection), Base.metadata)
            if engine.dialect.name == "postgresql":  # weights stored uncompressed
                storage = connection.execute(
                    text(
                        "SELECT attstorage FROM pg_attribute "
                        "WHERE attrelid = 'models'::regclass AND attname = 'weights'"
                    )
                ).scalar()
                assert storage == "e"
        assert diff == []
    finally:
        engine.dispose()


def test_model_uploads_are_idempotent_by_content(store: sessionmaker[Session]) -> None:
    model = factories.artifact("m-base")
    first = _store(store, Kind.MODELS, model)
    assert (first.id, first.duplicate) == ("m-base", False)
    assert first.sha256 == hashlib.sha256(model.safetensors).hexdigest()
    retry = _store(store, Kind.MODELS, model)
    assert (retry.id, retry.sha256, retry.duplicate) == (first.id, first.sha256, True)
    _refused(
        store,
        Kind.MODELS,
        factories.artifact("m-base", seed=1),
        Error.CODE_ALREADY_EXISTS,
        "models 'm-base' is already stored with different content",
    )
    anonymous = factories.artifact("", seed=2)
    auto = _store(store, Kind.MODELS, anonymous)
    assert auto.id.startswith("m-") and _store(store, Kind.MODELS, anonymous).id == auto.id
    with store() as session:
        assert session.scalar(select(func.count()).select_from(Base.metadata.tables["models"])) == 2


def test_model_contents_are_checked(store: sessionmaker[Session]) -> None:
    wrong_sha = factories.artifact("m1", sha256="0" * 64)
    _refused(store, Kind.MODELS, wrong_sha, Error.CODE_INVALID_ARGUMENT, "does not match")
    pickle_like = ModelArtifact(model_id="m2", scenario="base", safetensors=b"\x80\x04K\x01.")
    _refused(store, Kind.MODELS, pickle_like, Error.CODE_INVALID_ARGUMENT, "safetensors")
    orphan = factories.artifact("m3", parent="nobody")
    _refused(store, Kind.MODELS, orphan, Error.CODE_NOT_FOUND, "parent model 'nobody'")
    bad_json = factories.artifact("m4", config_json='{"lr": NaN}')
    _refused(store, Kind.MODELS, bad_json, Error.CODE_INVALID_ARGUMENT, "config_json")
    reserved = factories.artifact(keys.LATEST)
    _refused(store, Kind.MODELS, reserved, Error.CODE_INVALID_ARGUMENT, "reserved")
    no_scenario = factories.artifact("m5", scenario="")
    _refused(store, Kind.MODELS, no_scenario, Error.CODE_INVALID_ARGUMENT, "scenario")
    with pytest.raises(Rejected, match="malformed"):
        ingest.store(store, Kind.MODELS, b"\xff\xff\xff")


def test_latest_and_lineage(store: sessionmaker[Session]) -> None:
    chain = [
        factories.artifact("m-base", "base", "", 0, created_unix_ms=1_000),
        factories.artifact("m-env1", "env1", "m-base", 1, created_unix_ms=2_000),
        factories.artifact("m-env2", "env2", "m-env1", 2, created_unix_ms=3_000),
        factories.artifact("m-env1-b", "env1", "m-base", 3, created_unix_ms=4_000),
    ]
    for model in chain:
        _store(store, Kind.MODELS, model)
    with store() as session:
        assert reads.latest_model(session, "env1").id == "m-env1-b"
        assert reads.latest_model(session, "base").id == "m-base"
        assert reads.latest_model(session).id == "m-env1-b"
        assert reads.latest_model(session, "munich") is None
        row = reads.model(session, "m-env2", weights=True)
        assert row.weights == chain[2].safetensors
        assert [r.id for r in reads.lineage(session, row)] == ["m-env2", "m-env1", "m-base"]
        assert [r.id for r in reads.models(session, "env1")] == ["m-env1-b", "m-env1"]
        assert [r.id for r in reads.models(session, limit=2, offset=1)] == ["m-env2", "m-env1"]
        assert row.config == {"hidden": [64, 64]} and row.metrics["final_success_rate"] == 0.9


def test_training_record_keeps_curve_energy_method_and_metrics(
    store: sessionmaker[Session],
) -> None:
    record = factories.training()
    stored = _store(store, Kind.TRAININGS, record)
    assert (
        stored.id == "run-1"
        and stored.sha256 == hashlib.sha256(record.SerializeToString()).hexdigest()
    )
    with store() as session:
        run = reads.training_run(session, "run-1")
    assert run.curve["returns"] == [-5.0, -4.0, -3.0, -2.0]
    assert run.curve["reached"] == [False, False, True, True]
    assert run.curve["energy_wh"][-1] is None  # NaN has no JSON form
    assert (run.energy_wh, run.energy_method, run.energy_measured) == (
        2.0,
        "cpu-time-estimate",
        False,
    )
    assert run.metrics["convergence_episode"] == 3
    assert run.metrics["episodes_to_95_success"] is None  # unset optional, not 0
    unlabelled = factories.training("run-2")
    unlabelled.energy_method = ""
    _refused(store, Kind.TRAININGS, unlabelled, Error.CODE_INVALID_ARGUMENT, "energy_method")
    ragged = factories.training("run-3")
    ragged.curve.returns.append(1.0)
    _refused(store, Kind.TRAININGS, ragged, Error.CODE_INVALID_ARGUMENT, "differ in length")


def test_missions_and_results(store: sessionmaker[Session]) -> None:
    assert _store(store, Kind.MISSIONS, factories.mission()).id == "mission-1"
    assert _store(store, Kind.MISSION_RESULTS, factories.mission_result()).id == "mission-1"
    other = factories.mission_result()
    other.steps = 99
    _refused(store, Kind.MISSION_RESULTS, other, Error.CODE_ALREADY_EXISTS, "already stored")
    with store() as session:
        mission = reads.mission(session, "mission-1")
        result = reads.mission_result(session, "mission-1")
    assert mission.users_xy_m == [[1500.0, 1600.0], [1550.0, 1620.0]]
    assert (mission.target_x_m, mission.start_x_m) == (1525.0, None)
    assert mission.target_area["x_max_m"] == 1800
    assert (result.reached, result.steps, result.optimal_cost) == (True, 3, 6.5)
    assert result.trajectory_xy_m[-1] == [20.0, 0.0]


def test_radio_map_upload_round_trips(store: sessionmaker[Session]) -> None:
    message = radiomap_to_proto(factories.radio_map())
    assert _store(store, Kind.RADIOMAPS, message).id == "tiny"
    with store() as session:
        row = reads.radio_map(session, "tiny")
    back = radiomap_from_proto(codec.parse(type(message), row.message))
    assert back.shape == (3, 5) and (row.ny, row.nx, row.source) == (3, 5, "test")
    broken = radiomap_to_proto(factories.radio_map("broken"))
    broken.sinr_db.nx = 4
    _refused(store, Kind.RADIOMAPS, broken, Error.CODE_INVALID_ARGUMENT, "sinr_db")


def test_telemetry_writer_batches_and_refuses_bad_samples(store: sessionmaker[Session]) -> None:
    writer = TelemetryWriter(store, batch_size=100, flush_interval_s=10.0)
    n = 250
    for step in range(n):
        data, encoding = codec.encode(factories.telemetry(step))
        writer.submit(keys.uav_telemetry("uav-1"), data, str(encoding))
    data, encoding = codec.encode(factories.telemetry(0, uav_id="uav-2"))
    writer.submit(keys.uav_telemetry("uav-1"), data, str(encoding))  # id disagrees with key
    writer.submit(keys.uav_telemetry("uav-1"), b"\xff\xff", str(encoding))
    data, encoding = codec.encode(factories.mission())
    writer.submit(keys.uav_telemetry("uav-1"), data, str(encoding))  # wrong schema
    assert writer.flush() == n
    assert (writer.stats.received, writer.stats.written, writer.stats.rejected) == (n + 3, n, 3)
    with store() as session:
        rows = reads.telemetry(session, "mission-1")
        assert len(rows) == n and [r.step for r in rows] == list(range(n))
        assert rows[7].x_m == 70.0 and rows[7].uav_id == "uav-1"
        assert len(reads.telemetry(session, "mission-1", after_step=239)) == 10
        assert reads.has_telemetry(session, "mission-1")
        assert session.scalar(select(func.count()).select_from(TelemetryRow)) == n


def test_equal_uploads_racing_each_other_are_all_acked_as_one_row(
    store: sessionmaker[Session],
) -> None:
    """The UAV publishes its result (stored by the SDL's subscriber) and uploads the same
    bytes at once: whichever commits second must be acked as a duplicate, never refused as
    "different content"."""
    from concurrent.futures import ThreadPoolExecutor

    for i in range(10):
        payload = factories.mission_result(mission_id=f"mission-{i}").SerializeToString()
        with ThreadPoolExecutor(6) as pool:
            acks = list(
                pool.map(ingest.store, [store] * 6, [Kind.MISSION_RESULTS] * 6, [payload] * 6)
            )
        assert {a.id for a in acks} == {f"mission-{i}"}
        assert sum(not a.duplicate for a in acks) == 1


def test_telemetry_is_kept_and_written_when_the_database_is_back(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    # another connection holds SQLite's write lock past the SDL's busy timeout (10 s), as a
    # PostgreSQL restart holds off every write: the samples wait in the queue, none is lost
    path = tmp_path / "sdl.sqlite3"
    engine = make_engine(f"sqlite:///{path}")
    upgrade(engine)
    writer = TelemetryWriter(session_factory(engine), batch_size=100, flush_interval_s=0.05)
    writer.start()
    locker = sqlite3.connect(path, isolation_level=None)
    locker.execute("BEGIN EXCLUSIVE")
    try:
        for step in range(20):
            data, encoding = codec.encode(factories.telemetry(step))
            writer.submit(keys.uav_telemetry("uav-1"), data, str(encoding))
        assert wait_until(
            lambda: any("database unavailable" in r.getMessage() for r in caplog.records), 60
        )
    finally:
        locker.execute("ROLLBACK")
        locker.close()
    assert wait_until(lambda: writer.stats.written == 20, timeout_s=60), writer.stats
    writer.stop()
    engine.dispose()
    assert writer.stats.failed == 0 and writer.stats.received == 20
