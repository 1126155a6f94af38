from dataclasses import replace

import numpy as np
import pytest
import torch

from uavoran.agent.config import TrainConfig, model_spec, training_env_config
from uavoran.agent.convergence import episodes_to_success, table_metrics
from uavoran.agent.dqn import DQNAgent, double_q_targets
from uavoran.agent.record import Evaluation
from uavoran.agent.replay import Transitions
from uavoran.agent.trainer import epsilon_at
from uavoran.env.core import TrajectoryCore
from uavoran.lattice import REVERSE
from uavoran.model.network import DuelingQNetwork, build_network


class Fixed(torch.nn.Module):
    """A "network" returning a fixed Q table per observation row (obs[:, 0] indexes it)."""

    def __init__(self, table):
        super().__init__()
        self.table = torch.as_tensor(table, dtype=torch.float32)

    def forward(self, obs):
        return self.table[obs[:, 0].long()]


def test_dueling_head_subtracts_the_mean_advantage_per_sample():
    net = DuelingQNetwork(3, 4, (8,))
    torch.nn.init.normal_(net.value.weight)
    torch.nn.init.normal_(net.advantage.weight)
    obs = torch.randn(5, 3)
    z = net.trunk(obs)
    adv, value = net.advantage(z), net.value(z)
    q = net(obs)
    torch.testing.assert_close(q, value + adv - adv.mean(dim=1, keepdim=True))
    # the mean over actions of Q is V, sample by sample
    torch.testing.assert_close(q.mean(dim=1, keepdim=True), value)


def test_untrained_network_is_zero_or_its_prior():
    assert torch.count_nonzero(DuelingQNetwork(3, 4, (8,))(torch.randn(2, 3))) == 0


def test_double_q_target_uses_online_argmax_and_target_value():
    online = Fixed([[0.0, 5.0, 1.0, 2.0]])  # argmax: action 1
    target = Fixed([[9.0, 3.0, 7.0, 8.0]])  # target's own argmax would be 0 (9.0)
    batch = Transitions(
        obs=np.zeros((2, 1), np.float32),
        action=np.zeros(2, np.int64),
        ret=np.array([1.0, 2.0]),
        next_obs=np.zeros((2, 1), np.float32),
        discount=np.array([0.5, 0.0]),
    )
    targets = double_q_targets(online, target, batch)
    # 1 + 0.5 * Q_target(s', 1) = 1 + 1.5; a terminal transition keeps its return
    torch.testing.assert_close(targets, torch.tensor([2.5, 2.0]))


def test_epsilon_decays_linearly_then_stays():
    cfg = TrainConfig().override(eps_start=1.0, eps_end=0.1, eps_decay_episodes=100)
    assert epsilon_at(cfg, 0) == pytest.approx(1.0)
    assert epsilon_at(cfg, 50) == pytest.approx(0.55)
    assert epsilon_at(cfg, 100) == pytest.approx(0.1)
    assert epsilon_at(cfg, 10_000) == pytest.approx(0.1)


def test_target_network_tracks_the_online_one_softly():
    agent = DQNAgent(250, 4, TrainConfig().override(target_tau=0.5))
    rng = np.random.default_rng(0)
    batch = Transitions(
        rng.random((64, 250), dtype=np.float32),
        rng.integers(0, 4, 64),
        rng.normal(size=64),
        rng.random((64, 250), dtype=np.float32),
        np.full(64, 0.9),
    )
    before = [p.clone() for p in agent.target.parameters()]
    agent.update(batch)
    for b, p_t, p in zip(before, agent.target.parameters(), agent.online.parameters(), strict=True):
        torch.testing.assert_close(p_t, 0.5 * b + 0.5 * p)


@pytest.mark.parametrize("target_x_m", [1500.0, 500.0])  # the second: straight ahead
def test_straight_prior_is_the_exact_value_of_a_clear_flight(target_x_m):
    cfg = TrainConfig()
    start, target = np.array([500.0, 500.0]), np.array([target_x_m, 1300.0])
    core = TrajectoryCore(cfg.env, 1)
    net = build_network(model_spec(cfg, core.obs_dim, 4))
    core.reset(np.random.default_rng(0), np.array([0]), start, target)
    prior = net(torch.as_tensor(core.observe())).detach().numpy()[0]
    for action in range(4):
        clear = TrajectoryCore(cfg.env, 1)
        clear.reset(np.random.default_rng(0), np.array([0]), start, target)
        clear._outage[:] = 0.0
        out, ret, disc = clear.step(np.array([action])), 0.0, 1.0
        ret += out["reward"][0]
        last = action
        while not out["terminated"][0]:
            # a shortest flight on, along the longer axis first, never undoing its last move
            d = clear.target[0] - clear.pos[0]
            useful = [m for m, go in enumerate((d[1] > 0, d[1] < 0, d[0] < 0, d[0] > 0)) if go]
            length = [abs(d[1]), abs(d[1]), abs(d[0]), abs(d[0])]
            ok = [m for m in useful if m != REVERSE[last]] or useful
            a = last = max(ok, key=lambda m: length[m])
            disc *= cfg.dqn.gamma
            out = clear.step(np.array([a]))
            ret += disc * out["reward"][0]
        assert prior[action] == pytest.approx(cfg.dqn.reward_scale * ret, rel=1e-3)


def test_per_step_correction_scales_the_heads_by_the_discounted_steps_left():
    cfg = TrainConfig().override(per_step_correction=True)
    core = TrajectoryCore(cfg.env, 3)
    net = build_network(model_spec(cfg, core.obs_dim, 4))
    torch.nn.init.normal_(net.value.weight)
    torch.nn.init.normal_(net.advantage.weight)
    # 100 m, 40 m and 20 m (inside the 30 m reach tolerance) of Manhattan distance to go
    start = np.array([[500.0, 500.0], [500.0, 500.0], [500.0, 500.0]])
    target = np.array([[560.0, 540.0], [520.0, 520.0], [510.0, 510.0]])
    core.reset(np.random.default_rng(0), np.arange(3), start, target)
    obs = torch.as_tensor(core.observe())
    with torch.no_grad():
        z = net.trunk(torch.cat([obs, net.grid(obs)], dim=1))
        adv, value = net.advantage(z), net.value(z)
        heads = value + adv - adv.mean(dim=1, keepdim=True)
        correction = net(obs) - net.prior(obs)
    # straight flight ends 3 steps short of the target (reach tolerance): 7, 1 and (at least) 1
    # steps left, discounted by gamma = 0.99
    steps = torch.tensor([(1 - 0.99**7) / 0.01, 1.0, 1.0])
    torch.testing.assert_close(correction, heads * steps[:, None], rtol=1e-4, atol=1e-5)


def test_convergence_definition():
    evals = [
        Evaluation(50, 10.0, 0.1, 0.99, 0.2),
        Evaluation(100, 20.0, 0.2, 0.96, 0.08),
        Evaluation(150, 30.0, 0.3, 0.99, 0.05),
    ]
    m = table_metrics(evals, np.ones(150, bool), 0.95, 0.10)
    assert m["converged"] and m["convergence_episode"] == 100
    assert m["convergence_time_s"] == 20.0 and m["energy_wh"] == 0.2
    assert m["episodes_to_95_success"] == 100
    none = table_metrics(evals[:1], np.zeros(50, bool), 0.95, 0.10)
    assert not none["converged"] and none["convergence_episode"] is None


def test_episodes_to_95_success_uses_a_trailing_window_of_100():
    reached = np.r_[np.zeros(100), np.ones(200)]
    assert episodes_to_success(reached) == 100 + 95
    assert episodes_to_success(np.ones(99)) is None


def test_position_grid_interpolates_its_vertices_bilinearly():
    from uavoran.model.network import PositionGrid

    grid = PositionGrid((2,), features=1)
    with torch.no_grad():  # vertex (row j = y, column i = x) holds 10 j + i
        grid.tables[0].copy_(torch.tensor([[0.0, 1, 2], [10, 11, 12], [20, 21, 22]])[None, None])
    # normalised positions (x, y); the grid has 2 cells per side, so x = 0.25 is column 0.5
    obs = torch.tensor([[0.0, 0.0], [1.0, 1.0], [0.25, 0.0], [0.5, 0.75], [0.25, 0.25]])
    torch.testing.assert_close(grid(obs)[:, 0], torch.tensor([0.0, 22, 0.5, 16, 5.5]))


def test_position_grid_features_reach_the_trunk_and_learn():
    net = DuelingQNetwork(4, 4, (8,), grid_levels=(4, 8), grid_features=2)
    assert net.trunk[0].in_features == 4 + 2 * 2
    obs = torch.rand(16, 4)
    net.value.weight.data.normal_()
    net(obs).sum().backward()
    assert all(t.grad is not None and t.grad.abs().sum() > 0 for t in net.grid.tables)


def test_a_warm_start_in_another_city_forgets_only_the_position_grid():
    cfg = TrainConfig().override(hidden=(8,), grid_levels=(2, 4))
    parent = DQNAgent(12, 4, cfg)
    with torch.no_grad():
        for p in parent.online.parameters():
            p.normal_()
    state = parent.online.state_dict()
    same, other = DQNAgent(12, 4, cfg), DQNAgent(12, 4, cfg)
    same.load_weights(state)
    other.load_weights(state, keep_map_memory=False)
    for name, value in state.items():
        torch.testing.assert_close(same.online.state_dict()[name], value)
        torch.testing.assert_close(same.target.state_dict()[name], value)
        reloaded = other.online.state_dict()[name]
        if name.startswith("grid."):
            assert reloaded.abs().max() <= 1e-4  # back to its initial values
        else:
            torch.testing.assert_close(reloaded, value)
        torch.testing.assert_close(other.target.state_dict()[name], reloaded)


@pytest.mark.parametrize("deploy_target", [False, True])
def test_policy_flies_and_saves_the_network_the_config_deploys(deploy_target):
    agent = DQNAgent(
        250, 4, TrainConfig().override(target_tau=0.5, deploy_target_network=deploy_target)
    )
    rng = np.random.default_rng(1)
    obs = rng.random((64, 250), dtype=np.float32)
    for _ in range(20):  # online and target drift apart
        agent.update(
            Transitions(obs, rng.integers(0, 4, 64), rng.normal(size=64), obs, np.full(64, 0.9))
        )
    deployed = agent.target if deploy_target else agent.online
    assert agent.policy_network is deployed
    with torch.no_grad():
        expected = deployed(torch.as_tensor(obs)).argmax(dim=1).numpy()
        other = (agent.online if deploy_target else agent.target)(torch.as_tensor(obs))
    np.testing.assert_array_equal(agent.policy(obs), expected)
    assert not torch.equal(other, deployed(torch.as_tensor(obs)))


def test_update_acts_with_the_online_network_from_before_its_step():
    agent = DQNAgent(250, 4, TrainConfig().override(lr=0.1))
    torch.nn.init.normal_(agent.online.advantage.weight)
    rng = np.random.default_rng(2)
    obs = rng.random((64, 250), dtype=np.float32)
    act_obs = rng.random((32, 250), dtype=np.float32)
    batch = Transitions(obs, rng.integers(0, 4, 64), rng.normal(size=64), obs, np.full(64, 0.9))
    before = agent.greedy(act_obs)
    greedy = agent.update(batch, act_obs)
    np.testing.assert_array_equal(greedy, before)
    assert agent.update(batch) is None
    assert not np.array_equal(agent.greedy(act_obs), before)  # the step moved the network


def test_a_warm_schedule_starts_lower_and_decays_faster_to_the_same_end():
    cfg = TrainConfig().override(eps_start=0.2, eps_end=0.02, eps_decay_episodes=400)
    cfg = cfg.override(warm_eps_start=0.05, warm_eps_decay_episodes=50)
    assert epsilon_at(cfg, 0, warm=True) == pytest.approx(0.05)
    assert epsilon_at(cfg, 25, warm=True) == pytest.approx(0.035)
    assert epsilon_at(cfg, 50, warm=True) == pytest.approx(0.02)
    assert epsilon_at(cfg, 400) == pytest.approx(0.02)
    assert epsilon_at(cfg, 25) == pytest.approx(0.2 - 25 / 400 * 0.18)


def test_the_prior_charges_the_reversal_penalty_to_the_move_undoing_the_last_one():
    env = training_env_config("base")
    with_last = replace(env, reward=replace(env.reward, reversal_penalty=0.0))
    penalised = replace(env, reward=replace(env.reward, reversal_penalty=5.0))
    core = TrajectoryCore(with_last, 4)
    core.reset(np.random.default_rng(0), np.arange(4))
    core.step(np.arange(4))  # the four UAVs last moved forward, backward, left, right
    obs = torch.as_tensor(core.observe())
    plain = build_network(model_spec(TrainConfig(env=with_last), core.obs_dim, 4)).prior(obs)
    charged = build_network(model_spec(TrainConfig(env=penalised), core.obs_dim, 4)).prior(obs)
    scale = TrainConfig().dqn.reward_scale
    expected = -5.0 * scale * torch.eye(4)[[1, 0, 3, 2]]  # UAV i pays for undoing move i
    torch.testing.assert_close(charged - plain, expected)
