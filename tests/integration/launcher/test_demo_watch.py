"""The demo's mission watch: a fine-tune that stops early (its model converged) ends its bar
full, at the episode it stopped at, and says so; the statuses that follow are printed."""

from __future__ import annotations

from services.demo import MissionWatch
from tests.support.loopback import client_settings, wait_until, zenoh_router
from uavoran.wire import codec, keys
from uavoran.wire.messages import MissionStatus
from uavoran.wire.session import open_session


def test_a_finetune_that_stops_early_ends_its_bar_full() -> None:
    with zenoh_router() as (_router, endpoint):
        watcher, publisher = (open_session(client_settings(endpoint)) for _ in range(2))
        watch = MissionWatch(watcher, "uav-1")
        watch.mission_id = "m-1"
        try:
            status = publisher.declare_publisher(keys.uav_mission_status("uav-1"))
            assert wait_until(lambda: status.matching_status.matching)
            for done in (8, 16, 24, 32, 40):
                codec.put(
                    publisher,
                    keys.uav_mission_status("uav-1"),
                    MissionStatus(
                        mission_id="m-1",
                        uav_id="uav-1",
                        phase=MissionStatus.PHASE_FINETUNING,
                        episodes_done=done,
                        episodes_budget=50,
                    ),
                )
            codec.put(
                publisher,
                keys.uav_mission_status("uav-1"),
                MissionStatus(mission_id="m-1", uav_id="uav-1", phase=MissionStatus.PHASE_FLYING),
            )
            assert wait_until(lambda: len(watch.statuses) == 6), watch.statuses
            bar = watch._bars["fine-tune"]
            assert bar.n == bar.total == 40
            assert "stopped at 40 of a 50-episode budget" in bar.postfix
        finally:
            watch.close()
            watcher.close()
            publisher.close()
