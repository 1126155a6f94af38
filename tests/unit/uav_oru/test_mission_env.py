"""A mission's map error reaches the env its fine-tune and flight fly; a message without the
fields (one from before them) flies no error."""

import threading

from services.uav_oru.mission import MissionRunner, mission_env
from tests.support.models import untrained_base
from uavoran.env.config import EnvConfig
from uavoran.wire.messages import Mission


def test_a_mission_without_map_error_fields_flies_none():
    env = mission_env(EnvConfig(map_error_db=4.0), Mission(mission_id="m", scenario="env2"))
    assert (env.map_error_db, env.map_error_corr_m, env.map_error_seed) == (0.0, None, 0)


def test_the_missions_map_error_is_the_finetunes():
    mission = Mission(
        mission_id="m-2",
        scenario="env2",
        finetune_episodes=10,
        map_error_db=6.0,
        map_error_corr_m=70.0,
        map_error_seed=2,
    )
    mission = Mission.FromString(mission.SerializeToString())  # as it arrives
    runner = MissionRunner(None, "uav-1", 10, threading.Event(), None, None)  # type: ignore[arg-type]
    config = runner._finetune_config(untrained_base(), mission)
    env = config.env
    assert (env.scenario, env.map_error_db, env.map_error_corr_m, env.map_error_seed) == (
        "env2",
        6.0,
        70.0,
        2,
    )
