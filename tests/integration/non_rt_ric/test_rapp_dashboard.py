"""What the dashboard needs from the rApp, over real HTTP and Zenoh: the page and its files,
the bare outage map in map coordinates, the UAVs that are up, live samples as server-sent
events (fanned out, malformed ones dropped, bounded per listener, ended by a stop), and
training curves."""

from __future__ import annotations

import asyncio
import json
import struct
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import zenoh

from services.non_rt_ric.api.schemas.trainings import StageCurve
from services.non_rt_ric.bus.uavs import FeedClosed, UavFeed
from services.non_rt_ric.training.jobs import StageResult
from tests.support.loopback import client_settings, wait_until, zenoh_router
from tests.support.rapp import Stack, running_stack
from uavoran.env.scenarios import get_scenario
from uavoran.wire import codec, keys
from uavoran.wire.messages import EpisodeCurve, MissionStatus, Telemetry, TrainingRecord
from uavoran.wire.session import open_session


def test_dashboard_page_and_its_files_are_served(stack: Stack) -> None:
    page = stack.http.get("/")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    for name, kind in (("app.js", "javascript"), ("style.css", "text/css")):
        assert f"/static/{name}" in page.text
        answer = stack.http.get(f"/static/{name}")
        assert answer.status_code == 200 and kind in answer.headers["content-type"]
    assert stack.http.get("/static/absent.js").status_code == 404
    assert "/" not in stack.http.get("/openapi.json").json()["paths"]


def test_outage_png_is_the_bare_map_one_pixel_per_cell(stack: Stack) -> None:
    radio_map = get_scenario("munich").radio_map()
    info = stack.http.get("/v1/scenarios/munich").json()
    assert info["extent_m"] == list(radio_map.extent_m)
    answer = stack.http.get("/v1/scenarios/munich/outage.png")
    assert answer.status_code == 200 and answer.headers["content-type"] == "image/png"
    png = answer.content
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", png[16:24])
    assert (height, width) == radio_map.outage.shape
    assert stack.http.get("/v1/scenarios/atlantis/outage.png").status_code == 404


def test_uavs_are_those_whose_liveliness_token_is_up(stack: Stack) -> None:
    assert stack.http.get("/v1/uavs").json() == {"uavs": []}
    token = stack.zenoh.liveliness().declare_token(keys.uav_alive("uav-42"))
    try:
        assert wait_until(lambda: stack.http.get("/v1/uavs").json() == {"uavs": ["uav-42"]})
    finally:
        token.undeclare()
    assert wait_until(lambda: stack.http.get("/v1/uavs").json() == {"uavs": []})


class EventReader:
    """The events of one ``GET /v1/telemetry/stream``, read on a thread."""

    def __init__(self, base_url: str) -> None:
        self.events: list[tuple[str, dict]] = []
        self.opened = threading.Event()
        self.ended = threading.Event()
        self._thread = threading.Thread(target=self._read, args=(base_url,), daemon=True)
        self._thread.start()
        assert self.opened.wait(10), "the stream never opened"

    def _read(self, base_url: str) -> None:
        kind = None
        with httpx.stream("GET", f"{base_url}/v1/telemetry/stream", timeout=60) as response:
            assert response.headers["content-type"].startswith("text/event-stream")
            for line in response.iter_lines():
                if line.startswith("retry:"):
                    self.opened.set()
                elif line.startswith("event: "):
                    kind = line.removeprefix("event: ")
                elif line.startswith("data: "):
                    self.events.append((kind, json.loads(line.removeprefix("data: "))))
        self.ended.set()


@pytest.fixture
def base_url(stack: Stack) -> str:
    return str(stack.http.base_url).rstrip("/")


def _telemetry(uav_id: str, step: int, **fields: object) -> Telemetry:
    return Telemetry(uav_id=uav_id, mission_id="m-live", step=step, x_m=10.0 * step, **fields)


def test_stream_fans_samples_out_and_drops_malformed_ones(stack: Stack, base_url: str) -> None:
    readers = [EventReader(base_url), EventReader(base_url)]
    session = stack.zenoh
    session.put(keys.uav_telemetry("uav-5"), b"not protobuf")  # no encoding, no message
    codec.put(session, keys.uav_telemetry("uav-5"), _telemetry("uav-6", 0))  # not the key's UAV
    codec.put(session, keys.uav_telemetry("uav-5"), MissionStatus(uav_id="uav-5"))  # wrong type
    for step in range(3):
        codec.put(session, keys.uav_telemetry("uav-5"), _telemetry("uav-5", step, sinr_db=3.5))
    codec.put(
        session,
        keys.uav_mission_status("uav-5"),
        MissionStatus(uav_id="uav-5", mission_id="m-live", phase=MissionStatus.PHASE_FLYING),
    )
    for reader in readers:
        assert wait_until(lambda r=reader: len(r.events) >= 4), reader.events
    time.sleep(0.2)
    for reader in readers:
        telemetry = [data for kind, data in reader.events if kind == "telemetry"]
        [status] = [data for kind, data in reader.events if kind == "status"]
        assert len(reader.events) == 4  # keys are not ordered among each other; a key's samples are
        assert [t["step"] for t in telemetry] == [0, 1, 2]
        assert telemetry[2]["x_m"] == 20.0 and telemetry[0]["sinr_db"] == 3.5
        assert telemetry[0]["reached"] is False  # every field, defaults included
        assert status["phase"] == "PHASE_FLYING"


def test_a_stopping_rapp_ends_its_streams(tmp_path: Path) -> None:
    with running_stack(tmp_path) as running:
        reader = EventReader(f"http://127.0.0.1:{running.rapp.rest_port}")
        started = time.monotonic()
    assert reader.ended.wait(10), "the stream outlived the rApp"
    assert time.monotonic() - started < 30


@pytest.fixture
def feed() -> Iterator[tuple[UavFeed, zenoh.Session]]:
    with zenoh_router() as (_router, endpoint), open_session(client_settings(endpoint)) as s:
        feed = UavFeed(s, queue_size=4)
        subscribers = feed.declare()
        with open_session(client_settings(endpoint)) as publisher:
            yield feed, publisher
        for subscriber in subscribers:
            subscriber.undeclare()


def test_a_listener_that_falls_behind_loses_its_oldest_events(feed) -> None:
    uav_feed, publisher = feed

    async def scenario() -> tuple[list[str], int]:
        with uav_feed.listen() as listener:
            await asyncio.sleep(0.3)  # the subscriber is matched
            for step in range(10):
                codec.put(publisher, keys.uav_telemetry("uav-1"), _telemetry("uav-1", step))
            await asyncio.sleep(1.0)  # every sample offered, nothing read
            uav_feed.close()
            frames = [frame async for frame in listener.frames(keepalive_s=5)]
            return frames, listener.dropped

    frames, dropped = asyncio.run(scenario())
    steps = [json.loads(f.split("data: ", 1)[1])["step"] for f in frames]
    assert steps == [7, 8, 9] and dropped == 7  # the queue keeps 4: three samples and the end
    assert uav_feed.closed and uav_feed.listeners == 0

    async def after_close() -> None:
        with uav_feed.listen():
            pass

    with pytest.raises(FeedClosed):
        asyncio.run(after_close())


def test_curves_are_the_stored_stages_training_records(stack: Stack) -> None:
    record = TrainingRecord(
        run_id="train-1-1",
        energy_method="estimate: cpu-time x 10 W/core",
        energy_measured=False,
        curve=EpisodeCurve(
            returns=[-5.0, -2.5],
            steps=[40, 30],
            reached=[False, True],
            outage_events=[1.5, 0.5],
            epsilon=[1.0, 0.9],
            energy_wh=[0.1, 0.2],
            wall_time_s=[1.0, 2.0],
        ),
    )
    curve = StageCurve.of(StageResult(1, "env1", "train-1-1", "m-2", "m-1", record))
    assert curve.returns == [-5.0, -2.5] and curve.reached == [False, True]
    assert curve.energy_wh == [0.1, 0.2] and curve.energy_measured is False
    assert curve.parent_model_id == "m-1" and curve.scenario == "env1"
    answer = stack.http.get("/v1/trainings/train-unknown/curves")
    assert answer.status_code == 404
    assert "/v1/trainings/{job_id}/curves" in stack.http.get("/openapi.json").json()["paths"]
