"""The read-only REST API against the real database (TestClient), and served by uvicorn."""

from __future__ import annotations

import hashlib
from collections.abc import Iterator

import httpx
import pytest
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session, sessionmaker

from services.shared_data_layer.app import SharedDataLayer
from services.shared_data_layer.main import create_app
from services.shared_data_layer.settings import SdlSettings
from services.shared_data_layer.storage import ingest
from services.shared_data_layer.storage.migrate import head_revision
from services.shared_data_layer.storage.telemetry import TelemetryWriter
from tests.support import factories
from uavoran.wire import codec, keys

Kind = keys.UploadKind


@pytest.fixture
def api(store: sessionmaker[Session]) -> Iterator[TestClient]:
    """A TestClient on a store holding a model chain, a run, a mission and its flight."""
    chain = [
        factories.artifact("m-base", "base", "", 0, created_unix_ms=1_000),
        factories.artifact("m-env1", "env1", "m-base", 1, created_unix_ms=2_000),
        factories.artifact("m-env2", "env2", "m-env1", 2, created_unix_ms=3_000),
    ]
    for message, kind in [
        *((model, Kind.MODELS) for model in chain),
        (factories.training(), Kind.TRAININGS),
        (factories.mission(), Kind.MISSIONS),
        (factories.mission_result(), Kind.MISSION_RESULTS),
    ]:
        ingest.store(store, kind, message.SerializeToString())
    writer = TelemetryWriter(store, batch_size=100, flush_interval_s=1.0)
    for step in range(20):
        data, encoding = codec.encode(factories.telemetry(step))
        writer.submit(keys.uav_telemetry("uav-1"), data, str(encoding))
    data, encoding = codec.encode(factories.telemetry(0, uav_id="uav-2", mission_id="orphan"))
    writer.submit(keys.uav_telemetry("uav-2"), data, str(encoding))
    writer.flush()
    with TestClient(create_app(store)) as client:
        yield client


def test_health(api: TestClient) -> None:
    body = api.get("/health").json()
    assert body["status"] == "ok" and body["schema_revision"] == head_revision()
    assert body["database"] in {"sqlite", "postgresql"}


def test_models_list_detail_lineage_and_weights(api: TestClient) -> None:
    listed = api.get("/v1/models").json()
    assert [m["id"] for m in listed] == ["m-env2", "m-env1", "m-base"]
    assert [m["id"] for m in api.get("/v1/models", params={"scenario": "env1"}).json()] == [
        "m-env1"
    ]
    detail = api.get("/v1/models/m-env2").json()
    assert [m["id"] for m in detail["lineage"]] == ["m-env2", "m-env1", "m-base"]
    assert detail["parent_id"] == "m-env1" and detail["config"] == {"hidden": [64, 64]}
    weights = api.get("/v1/models/m-env2/weights")
    assert weights.status_code == 200
    assert weights.headers["content-type"] == "application/octet-stream"
    assert weights.content == factories.weights(2)
    assert weights.headers["etag"] == f'"{hashlib.sha256(weights.content).hexdigest()}"'
    assert api.get("/v1/models", params={"limit": 0}).status_code == 422


def test_training_run(api: TestClient) -> None:
    run = api.get("/v1/trainings/run-1").json()
    assert run["curve"]["steps"] == [200, 190, 180, 170]
    assert (run["energy_wh"], run["energy_method"], run["energy_measured"]) == (
        2.0,
        "cpu-time-estimate",
        False,
    )
    assert run["metrics"]["convergence_episode"] == 3


def test_mission_with_result_and_telemetry(api: TestClient) -> None:
    mission = api.get("/v1/missions/mission-1").json()
    assert (mission["uav_id"], mission["target_x_m"], mission["finetune_episodes"]) == (
        "uav-1",
        1525.0,
        20,
    )
    assert mission["result"]["reached"] is True and mission["result"]["steps"] == 3
    points = api.get("/v1/missions/mission-1/telemetry").json()
    assert [p["step"] for p in points] == list(range(20))
    later = api.get("/v1/missions/mission-1/telemetry", params={"after_step": 14}).json()
    assert [p["step"] for p in later] == [15, 16, 17, 18, 19]
    orphan = api.get("/v1/missions/orphan/telemetry").json()  # telemetry, no mission row
    assert [p["uav_id"] for p in orphan] == ["uav-2"]


def test_unknown_ids_are_404_with_a_reason(api: TestClient) -> None:
    for path, reason in [
        ("/v1/models/nope", "model 'nope' is not stored"),
        ("/v1/models/nope/weights", "model 'nope' is not stored"),
        ("/v1/trainings/nope", "training run 'nope' is not stored"),
        ("/v1/missions/nope", "mission 'nope' is not stored"),
        ("/v1/missions/nope/telemetry", "mission 'nope': no mission and no telemetry stored"),
    ]:
        response = api.get(path)
        assert response.status_code == 404, path
        assert response.json() == {"detail": reason}


def test_the_service_serves_rest_with_uvicorn(sdl_settings: SdlSettings) -> None:
    with SharedDataLayer(sdl_settings) as sdl:
        base = f"http://{sdl_settings.sdl_host}:{sdl.rest_port}"
        assert httpx.get(f"{base}/health").json()["status"] == "ok"
        assert httpx.get(f"{base}/v1/models").json() == []
        assert httpx.get(f"{base}/docs").status_code == 200


def test_bad_parameters_are_422_on_every_database(api: TestClient) -> None:
    """Found by schemathesis (an offset past SQLite's INTEGER: 500) and by hand on
    PostgreSQL (a NUL in an id or a scenario: 500); now refused before any query."""
    for path in [
        "/v1/models?offset=100000000000000000000",
        "/v1/missions/mission-1/telemetry?after_step=100000000000000000000",
        "/v1/models/a%00b",
        "/v1/models/a%00b/weights",
        "/v1/models?scenario=a%00b",
        "/v1/trainings/a%01b",
        "/v1/missions/a%00b",
        "/v1/missions/mission-1/telemetry?uav_id=%00",
    ]:
        response = api.get(path)
        assert response.status_code == 422, (path, response.text)
        assert response.json()["detail"][0]["msg"], path


def test_weights_of_a_model_with_a_non_ascii_id_download(
    api: TestClient, store: sessionmaker[Session]
) -> None:
    """A header cannot carry ``€``: the file name is also given percent-encoded (RFC 6266)."""
    ingest.store(store, Kind.MODELS, factories.artifact("m-€", seed=5).SerializeToString())
    response = api.get("/v1/models/m-€/weights")
    assert response.status_code == 200 and response.content == factories.weights(5)
    assert response.headers["content-disposition"] == (
        "attachment; filename=\"m-_.safetensors\"; filename*=UTF-8''m-%E2%82%AC.safetensors"
    )
