from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from uavoran.cost import TrajectoryCost
from uavoran.env import ENV_ID  # (importing it registers the env)
from uavoran.env.config import EnvConfig, RewardConfig
from uavoran.env.presets import default_env_config
from uavoran.env.trajectory import UavTrajectoryEnv
from uavoran.env.vector import UavTrajectoryVectorEnv
from uavoran.errors import UserError
from uavoran.lattice import actions_along
from uavoran.planner import Planner


@pytest.mark.parametrize("observation", ["egocentric", "patch", "position"])
def test_check_env_passes(observation):
    check_env(gym.make(ENV_ID, observation=observation).unwrapped, skip_render_check=True)


def test_check_env_passes_with_rgb_array_rendering():
    env = gym.make(ENV_ID, scenario="base", render_mode="rgb_array")
    check_env(env.unwrapped)
    assert "rgb_array" in env.metadata["render_modes"]


def test_rgb_array_shows_the_trail_the_uav_and_the_target():
    from uavoran.env.trajectory import FRAME_MIN_PX

    env = gym.make(ENV_ID, scenario="base", render_mode="rgb_array").unwrapped
    env.reset(seed=3)
    for _ in range(5):
        env.step(3)  # east
    frame = env.render()
    radio_map = env.radio_map
    ny, nx = radio_map.shape
    scale = frame.shape[0] // ny
    assert frame.shape == (ny * scale, nx * scale, 3) and frame.dtype == np.uint8
    assert max(frame.shape[:2]) >= FRAME_MIN_PX  # big enough to see

    def pixel(xy_m):
        col = (xy_m[0] - radio_map.origin_m[0]) / radio_map.cell_size_m * scale
        row = (ny - (xy_m[1] - radio_map.origin_m[1]) / radio_map.cell_size_m) * scale
        return tuple(frame[min(round(row), ny * scale - 1), min(round(col), nx * scale - 1)])

    assert pixel(env.core.pos[0]) == (0, 0, 0)  # the UAV, north up
    assert pixel(env.core.target[0]) == (0, 0, 255)
    start = env._trail[0]
    assert pixel(start) == (255, 255, 255)  # the trail behind it, from the launch point
    assert (frame == 255).all(axis=2).sum() >= 4 * scale  # a line, not a dot


def test_render_modes_checked_up_front(monkeypatch):
    with pytest.raises(ValueError, match="not one of"):
        gym.make(ENV_ID, render_mode="ansi")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="needs a display"):
        UavTrajectoryEnv(render_mode="human")


def test_make_vec_uses_the_native_vector_env():
    venv = gym.make_vec(ENV_ID, num_envs=8, vectorization_mode="vector_entry_point")
    assert isinstance(venv, UavTrajectoryVectorEnv)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (8, 4 + 4 * 11 * 11 + 4)


@pytest.mark.parametrize(
    "actions",
    [[0, 1, 2, 4], [0, 1, 2, -1], [0.0, 1.0, 2.0, 3.0], [True, False, True, False], [0, 1, 2]],
    ids=["past-the-moves", "negative", "floats", "bools", "one-short"],
)
def test_the_vector_env_refuses_actions_that_are_not_moves(actions):
    venv = UavTrajectoryVectorEnv(4)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must be 4 integers in 0\.\.3"):
        venv.step(np.array(actions))
    venv.step(np.array([0, 1, 2, 3]))  # and takes the moves


def test_the_registered_env_is_the_training_env_with_the_map_observation():
    from uavoran.agent.config import generalist_config
    from uavoran.env.presets import training_env_config

    assert gym.make(ENV_ID).unwrapped.config == training_env_config("base", observation="map")
    # with observation="egocentric": the one the MLP generalist trains on
    env = gym.make(ENV_ID, observation="egocentric").unwrapped
    assert env.config == generalist_config("base").env
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4 + 4 * 11 * 11 + 4,)
    assert env.observation_space.shape == obs.shape


def test_reset_draws_start_in_launch_area_and_target_in_target_area():
    env = UavTrajectoryEnv(EnvConfig())
    scenario = env.core.scenario
    for seed in range(20):
        _, info = env.reset(seed=seed)
        assert scenario.launch_area.contains(info["position_xy_m"])
        assert scenario.target_area.contains(info["target_xy_m"])


def test_exploring_starts_leave_the_launch_area_but_never_the_evaluation_set():
    from uavoran.agent.evaluation import EvaluationSet

    config = EnvConfig(exploring_start_fraction=0.5)
    venv = UavTrajectoryVectorEnv(400, config)
    venv.reset(seed=0)
    core = venv.core
    launch = core.scenario.launch_area.contains(core.pos)
    assert 0.3 < 1 - launch.mean() < 0.7  # about half start elsewhere (and in free cells)
    assert core.free(core.pos).all()
    evals = EvaluationSet(config, 50, seed=1)
    assert core.scenario.launch_area.contains(evals.starts).all()
    np.testing.assert_array_equal(evals.starts, EvaluationSet(EnvConfig(), 50, seed=1).starts)


def test_seeding_is_reproducible():
    a, b = UavTrajectoryEnv(EnvConfig()), UavTrajectoryEnv(EnvConfig())
    oa, ia = a.reset(seed=3)
    ob, ib = b.reset(seed=3)
    np.testing.assert_array_equal(oa, ob)
    np.testing.assert_array_equal(ia["target_xy_m"], ib["target_xy_m"])


def test_observation_layout_and_patch_values():
    env = UavTrajectoryEnv(EnvConfig())
    start, target = np.array([500.0, 500.0]), np.array([1000.0, 700.0])
    obs, _ = env.reset(seed=0, options={"start_xy_m": start, "target_xy_m": target})
    rm = env.radio_map
    w, h = rm.size_m
    np.testing.assert_allclose(obs[:2], (start + 5.0) / [w, h], rtol=1e-6)
    np.testing.assert_allclose(obs[2:4], (target + 5.0) / [w, h], rtol=1e-6)
    np.testing.assert_allclose(obs[4:6], (target - start) / 250.0, rtol=1e-6)
    np.testing.assert_array_equal(obs[6:8], [1.0, 1.0])
    fine, coarse = obs[8:].reshape(2, 11, 11)

    def box_mean(center_xy, half_cells):
        iy, ix = rm.to_cell(np.asarray(center_xy))
        h = half_cells
        return rm.outage[iy - h : iy + h + 1, ix - h : ix + h + 1].mean()

    # the fine patch averages 3 x 3 cells every 20 m, the coarse one 9 x 9 cells every 80 m;
    # row +1 is north, column +1 is east
    assert fine[5, 5] == pytest.approx(box_mean(start, 1), rel=1e-5)
    assert fine[6, 5] == pytest.approx(box_mean(start + [0.0, 20.0], 1), rel=1e-5)
    assert fine[5, 6] == pytest.approx(box_mean(start + [20.0, 0.0], 1), rel=1e-5)
    assert coarse[5, 7] == pytest.approx(box_mean(start + [160.0, 0.0], 4), rel=1e-5)


def test_patch_reads_one_outside_the_map():
    env = UavTrajectoryEnv(EnvConfig())
    obs, _ = env.reset(seed=0, options={"start_xy_m": [0.0, 0.0], "target_xy_m": [500.0, 500.0]})
    for patch in obs[8:].reshape(2, 11, 11):
        assert (patch[:5, :] == 1.0).all() and (patch[:, :5] == 1.0).all()


def test_paper_reward_by_hand():
    env = UavTrajectoryEnv(EnvConfig())
    start, target = np.array([500.0, 500.0]), np.array([1000.0, 500.0])
    env.reset(seed=0, options={"start_xy_m": start, "target_xy_m": target})
    _, reward, terminated, truncated, info = env.step(3)  # right: +x
    new = start + [10.0, 0.0]
    np.testing.assert_allclose(info["position_xy_m"], new)
    expected = -1.0 * 490.0 / 1000.0 - 1.0 * env.radio_map.outage_at(new)
    assert reward == pytest.approx(expected)
    assert not terminated and not truncated and not info["refused"]


def test_refused_move_at_the_border_pays_the_outbound_penalty():
    env = UavTrajectoryEnv(EnvConfig())
    env.reset(seed=0, options={"start_xy_m": [0.0, 0.0], "target_xy_m": [500.0, 0.0]})
    _, reward, _, _, info = env.step(2)  # left, off the map
    assert info["refused"]
    np.testing.assert_allclose(info["position_xy_m"], [0.0, 0.0])
    assert reward == pytest.approx(-1.0 - 0.5 - env.radio_map.outage_at(np.zeros(2)))


def test_no_fly_cells_block_moves():
    env = UavTrajectoryEnv(EnvConfig())
    core = env.core
    core._nofly = np.zeros_like(core._nofly)
    iy, ix = core.cells(np.array([510.0, 500.0]))
    core._nofly[0, iy, ix] = True
    env.reset(seed=0, options={"start_xy_m": [500.0, 500.0], "target_xy_m": [900.0, 500.0]})
    _, _, _, _, info = env.step(3)
    assert info["refused"]


def test_start_in_no_fly_cell_is_a_user_error():
    env = UavTrajectoryEnv(EnvConfig())
    env.core._nofly = np.ones_like(env.core._nofly)
    with pytest.raises(UserError, match="no-fly"):
        env.reset(seed=0, options={"start_xy_m": [500.0, 500.0]})


def test_reaching_the_target_terminates_with_the_bonus():
    env = UavTrajectoryEnv(EnvConfig())
    env.reset(seed=0, options={"start_xy_m": [500.0, 500.0], "target_xy_m": [540.0, 500.0]})
    _, reward, terminated, _, info = env.step(3)  # 30 m away: within the tolerance
    assert terminated and info["reached"]
    assert reward == pytest.approx(10.0 - 0.03 - env.radio_map.outage_at(np.array([510.0, 500.0])))


def test_truncation_at_s_max():
    env = UavTrajectoryEnv(EnvConfig(), max_steps=3)
    env.reset(seed=0, options={"start_xy_m": [500.0, 500.0], "target_xy_m": [1500.0, 500.0]})
    flags = [env.step(0)[3] for _ in range(3)]
    assert flags == [False, False, True]


def test_manhattan_distance_and_step_penalty():
    reward = RewardConfig(
        step_penalty=1.0,
        distance_weight=25.0,
        distance_metric="manhattan",
        outage_weight=10.0,
        reach_bonus=0.0,
    )
    env = UavTrajectoryEnv(EnvConfig(reward=reward))
    env.reset(seed=0, options={"start_xy_m": [500.0, 500.0], "target_xy_m": [1000.0, 800.0]})
    _, r, _, _, info = env.step(3)
    out = env.radio_map.outage_at(np.array([510.0, 500.0]))
    assert r == pytest.approx(-1.0 - 25.0 * (490.0 + 300.0) / 1000.0 - 10.0 * out)
    assert info["distance_term_km"] == pytest.approx((490.0 + 300.0) / 1000.0)


def test_vector_env_matches_single_env_step_for_step():
    cfg = EnvConfig()
    venv = UavTrajectoryVectorEnv(4, cfg)
    venv.reset(seed=0)
    starts, targets = venv.core.pos.copy(), venv.core.target.copy()
    singles = [UavTrajectoryEnv(cfg) for _ in range(4)]
    for env, s, t in zip(singles, starts, targets, strict=True):
        env.reset(seed=0, options={"start_xy_m": s, "target_xy_m": t})
    rng = np.random.default_rng(0)
    for _ in range(30):
        actions = rng.integers(0, 4, 4)
        vobs, vrew, vterm, _, _ = venv.step(actions)
        for i, env in enumerate(singles):
            obs, rew, _, _, _ = env.step(actions[i])
            if not vterm[i]:
                np.testing.assert_allclose(vobs[i], obs, rtol=1e-6)
            assert vrew[i] == pytest.approx(rew, rel=1e-5)


def test_vector_env_same_step_autoreset_reports_final_obs():
    venv = UavTrajectoryVectorEnv(3, EnvConfig(max_steps=2))
    venv.reset(seed=1)
    venv.step(np.zeros(3, dtype=int))
    obs, _, _, truncated, infos = venv.step(np.zeros(3, dtype=int))
    assert truncated.all() and infos["_final_obs"].all()
    assert infos["final_obs"].shape == obs.shape
    assert (venv.core.steps == 0).all()  # already reset


def test_flying_the_optimal_plan_in_the_env_costs_what_the_planner_says():
    env = UavTrajectoryEnv(EnvConfig())
    _, info = env.reset(seed=11)
    start, target = info["position_xy_m"], info["target_xy_m"]
    cost = TrajectoryCost()
    plan = Planner(env.radio_map, step_m=10.0, cost=cost).plan(start, target)
    assert plan.reached
    outages, terminated = [], False
    for action in actions_along(plan.path_xy_m, 10.0):
        _, _, terminated, _, info = env.step(action)
        outages.append(info["outage"])
    assert terminated
    assert cost.of(np.array(outages)) == pytest.approx(plan.cost)


def test_config_replace_via_make_kwargs():
    env = gym.make(ENV_ID, scenario="env2", step_m=20.0).unwrapped
    assert env.config == replace(default_env_config(), scenario="env2", step_m=20.0)
    paper = gym.make(ENV_ID, observation="position").unwrapped
    assert paper.config == replace(EnvConfig(), observation="position")


def test_actions_along_a_path_and_a_bad_move():
    path = np.array([[0.0, 0.0], [0.0, 10.0], [10.0, 10.0], [10.0, 0.0], [0.0, 0.0]])
    assert actions_along(path, 10.0).tolist() == [0, 3, 1, 2]
    with pytest.raises(ValueError, match="lattice step"):
        actions_along(np.array([[0.0, 0.0], [10.0, 10.0]]), 10.0)


def test_last_move_is_observed_and_undoing_it_pays_the_reversal_penalty():
    reward = RewardConfig(
        step_penalty=1.0, distance_weight=0.0, outage_weight=0.0, reversal_penalty=5.0
    )
    env = UavTrajectoryEnv(EnvConfig(reward=reward, observe_last_move=True))
    obs, _ = env.reset(
        seed=0, options={"start_xy_m": [505.0, 505.0], "target_xy_m": [1500.0, 1500.0]}
    )
    assert obs.shape == (8 + 2 * 11 * 11 + 4,) and not obs[-4:].any()
    obs, r, *_ = env.step(0)  # forward
    np.testing.assert_array_equal(obs[-4:], [1, 0, 0, 0])
    assert r == -1.0
    obs, r, *_ = env.step(1)  # backward: undoes it
    assert r == -1.0 - 5.0
    np.testing.assert_array_equal(obs[-4:], [0, 1, 0, 0])
    _, r, *_ = env.step(2)  # left: a turn, not a reversal
    assert r == -1.0


def test_a_refused_move_leaves_the_last_move_as_it_was():
    reward = RewardConfig(
        step_penalty=0.0, distance_weight=0.0, outage_weight=0.0, reversal_penalty=5.0
    )
    env = UavTrajectoryEnv(EnvConfig(reward=reward, observe_last_move=True))
    x0, y0 = env.radio_map.origin_m
    env.reset(
        seed=0, options={"start_xy_m": [x0 + 15.0, y0 + 5.0], "target_xy_m": [1500.0, 1500.0]}
    )
    env.step(2)  # left, to the cell at the border
    obs, r, *_ = env.step(2)  # left again: off the map, refused
    assert r == -1.0  # P_outbound only: a refused move is no reversal
    np.testing.assert_array_equal(obs[-4:], [0, 0, 1, 0])


def test_a_reversal_penalty_the_agent_cannot_observe_is_refused():
    with pytest.raises(UserError, match="observe_last_move"):
        UavTrajectoryEnv(EnvConfig(reward=RewardConfig(reversal_penalty=1.0)))
