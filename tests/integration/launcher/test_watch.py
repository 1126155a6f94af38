"""``uavoran watch``: every telemetry sample and mission status of the watched UAV becomes
one readable line; other UAVs' samples are not shown; a malformed sample is reported and
skipped; ``--count`` stops it."""

from __future__ import annotations

import threading

import zenoh

from services.watch import watch
from tests.support.loopback import client_settings, sqlite_sdl_settings, wait_until, zenoh_router
from uavoran.wire import codec, keys
from uavoran.wire.messages import MissionStatus, Telemetry
from uavoran.wire.session import open_session


def test_watch_prints_a_line_per_sample() -> None:
    with zenoh_router() as (_router, endpoint):
        watcher, publisher = (open_session(client_settings(endpoint)) for _ in range(2))
        lines: list[str] = []
        stop = threading.Event()
        thread = threading.Thread(target=watch, args=(watcher, "uav-2", lines.append, stop))
        thread.start()
        try:
            assert wait_until(lambda: _subscribed(publisher, "uav-2"))
            status = MissionStatus(
                mission_id="m-9",
                uav_id="uav-2",
                phase=MissionStatus.PHASE_FINETUNING,
                episodes_done=40,
                episodes_budget=200,
                model_id="base-1",
            )
            codec.put(publisher, keys.uav_mission_status("uav-2"), status)
            publisher.put(keys.uav_telemetry("uav-2"), b"\xff garbage")
            codec.put(publisher, keys.uav_telemetry("uav-3"), Telemetry(uav_id="uav-3"))
            for step in range(3):
                sample = Telemetry(
                    uav_id="uav-2",
                    mission_id="m-9",
                    step=step,
                    x_m=10.0 * step,
                    y_m=5.0,
                    action=3 if step else -1,
                    outage=0.25,
                    local_fallback=step == 2,
                    reached=step == 2,
                )
                codec.put(publisher, keys.uav_telemetry("uav-2"), sample)
            # (status and telemetry come through two subscriptions: no order between them)
            assert wait_until(lambda: len(lines) == 5), lines
        finally:
            stop.set()
            thread.join()
        counted = threading.Thread(
            target=watch, args=(watcher, "uav-2", lines.append, threading.Event(), 1)
        )
        counted.start()
        assert wait_until(lambda: _subscribed(publisher, "uav-2"))
        codec.put(publisher, keys.uav_telemetry("uav-2"), Telemetry(uav_id="uav-2", step=7))
        counted.join(10)
        assert not counted.is_alive(), "watch did not stop after --count samples"
        watcher.close()
        publisher.close()
    assert "uav-2 m-9 finetuning (episodes 40/200, model base-1)" in lines
    dropped = [line for line in lines if line.startswith("dropped a sample")]
    assert len(dropped) == 1 and "oran/v1/uav/uav-2/telemetry" in dropped[0]
    steps = [line for line in lines[:5] if " step " in line]
    assert len(steps) == 3 and all(line.startswith("uav-2 m-9 step") for line in steps)
    assert "launch" in steps[0] and "[xApp]" in steps[1] and "right" in steps[1]
    assert "[local]" in steps[2] and steps[2].endswith("REACHED")
    assert not any("uav-3" in line for line in lines)


def _subscribed(session: zenoh.Session, uav_id: str) -> bool:
    """Whether the watcher's telemetry and status subscribers are both matched."""
    publishers = [
        session.declare_publisher(key(uav_id))
        for key in (keys.uav_telemetry, keys.uav_mission_status)
    ]
    try:
        return all(p.matching_status.matching for p in publishers)
    finally:
        for p in publishers:
            p.undeclare()


def test_watch_json_prints_one_strict_object_per_event() -> None:
    import json

    with zenoh_router() as (_router, endpoint):
        watcher, publisher = (open_session(client_settings(endpoint)) for _ in range(2))
        lines: list[str] = []
        stop = threading.Event()
        thread = threading.Thread(
            target=watch, args=(watcher, "uav-2", lines.append, stop), kwargs={"as_json": True}
        )
        thread.start()
        try:
            assert wait_until(lambda: _subscribed(publisher, "uav-2"))
            status = MissionStatus(
                mission_id="m-9", uav_id="uav-2", phase=MissionStatus.PHASE_FLYING
            )
            codec.put(publisher, keys.uav_mission_status("uav-2"), status)
            publisher.put(keys.uav_telemetry("uav-2"), b"\xff garbage")
            sample = Telemetry(uav_id="uav-2", mission_id="m-9", step=4, sinr_db=float("-inf"))
            codec.put(publisher, keys.uav_telemetry("uav-2"), sample)
            assert wait_until(lambda: len(lines) == 3), lines
        finally:
            stop.set()
            thread.join()
            watcher.close()
            publisher.close()

    def refuse(constant: str) -> None:
        raise ValueError(constant)

    events = {e["event"]: e for e in (json.loads(line, parse_constant=refuse) for line in lines)}
    assert events["status"]["phase"] == "PHASE_FLYING" and events["status"]["mission_id"] == "m-9"
    assert events["telemetry"]["step"] == 4 and events["telemetry"]["sinr_db"] is None
    assert "oran/v1/uav/uav-2/telemetry" in events["dropped"]["key"]


def test_watch_catches_up_from_the_sdl_on_what_it_missed_while_its_link_was_down(
    tmp_path,
) -> None:
    # the SDL and the UAV behind the central router; the watcher behind a site router whose
    # link goes down for a while
    from services.shared_data_layer.app import SharedDataLayer
    from tests.support.loopback import RestartableRouter

    with zenoh_router() as (_central, endpoint), RestartableRouter(connect=[endpoint]) as site:
        settings = sqlite_sdl_settings(endpoint, tmp_path)
        with SharedDataLayer(settings, rest=False) as sdl:
            watcher = open_session(client_settings(site.endpoint))
            publisher = open_session(client_settings(endpoint))
            lines: list[str] = []
            stop = threading.Event()
            thread = threading.Thread(target=watch, args=(watcher, "uav-2", lines.append, stop))
            thread.start()
            try:
                assert wait_until(lambda: _subscribed(publisher, "uav-2"))
                _fly(publisher, range(5))
                assert wait_until(lambda: len(lines) == 5), lines
                site.close()  # the watcher's link is down: steps 5-14 reach the SDL only
                assert wait_until(lambda: not watcher.info.routers_zid())
                _fly(publisher, range(5, 15))
                assert wait_until(lambda: sdl.telemetry.stats.written == 15)
                site.open()
                assert wait_until(lambda: len(lines) == 15, timeout_s=30), lines
                _fly(publisher, range(15, 16))  # live again
                assert wait_until(lambda: len(lines) == 16), lines
            finally:
                stop.set()
                thread.join()
                watcher.close()
                publisher.close()
    steps = [int(line.split(" step ")[1].split()[0]) for line in lines]
    assert steps == list(range(16))  # every step once, in order
    caught_up = [s for s, line in zip(steps, lines, strict=True) if "(from the SDL)" in line]
    assert caught_up == list(range(5, 15))


def _fly(session: zenoh.Session, steps: range) -> None:
    for step in steps:
        sample = Telemetry(uav_id="uav-2", mission_id="m-cut", step=step, x_m=10.0 * step)
        codec.put(session, keys.uav_telemetry("uav-2"), sample)
