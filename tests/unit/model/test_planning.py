"""The planning network: its dense Q tables are its per-state Q, gradients reach the encoder,
and one network plans maps of any size."""

from __future__ import annotations

import numpy as np
import torch

from uavoran.env.presets import training_env_config
from uavoran.env.rasters import LatticeRaster
from uavoran.env.scenarios import get_scenario
from uavoran.model.planning import MapBatch, PlanningQNetwork, q_tables
from uavoran.model.spec import PlanningConfig
from uavoran.planner import Planner


def base_maps(shape: tuple[int, int] | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    env = training_env_config("base")
    rm = get_scenario("base").radio_map()
    xs, ys = rm.cell_centers_m()
    raster = LatticeRaster.through(Planner(rm, step_m=env.step_m), np.array([xs[2], ys[2]]))
    target = np.array([xs[80], ys[70]])
    maps = raster.channels(target, env.reach_tolerance_m, shape)[None]
    node_target = [
        (target[1] - raster.origin_xy_m[1]) / 10.0,
        (target[0] - raster.origin_xy_m[0]) / 10.0,
    ]
    return torch.from_numpy(maps), torch.tensor([node_target], dtype=torch.float32)


def trained_looking_network(seed: int = 0) -> PlanningQNetwork:
    """A network whose zero-initialised layers are not zero (as after training), so every
    term counts."""
    torch.manual_seed(seed)
    network = PlanningQNetwork(PlanningConfig())
    with torch.no_grad():
        for layer in (network.head_out, network.encoder[-1]):
            layer.weight.normal_(0.0, 0.3)
            layer.bias.normal_(0.0, 0.3)
    return network


def test_q_tables_equal_the_per_state_q() -> None:
    network = trained_looking_network()
    maps, targets = base_maps()
    tables = q_tables(network, maps, targets)
    free = np.argwhere(maps[0, 1].numpy() < 0.5)
    rng = np.random.default_rng(1)
    nodes = free[rng.choice(len(free), size=64, replace=False)]
    last = rng.integers(-1, 4, size=64)
    batch = MapBatch(
        maps,
        torch.zeros(64, dtype=torch.int64),
        torch.from_numpy(nodes),
        targets,
        torch.from_numpy(last),
    )
    with torch.no_grad():
        q = network(batch).numpy()
    np.testing.assert_allclose(q, tables[0, last + 1, :, nodes[:, 0], nodes[:, 1]], atol=1e-4)


def test_gradients_reach_the_encoder_and_the_reward_rates() -> None:
    network = trained_looking_network()
    maps, targets = base_maps()
    batch = MapBatch(
        maps,
        torch.zeros(2, dtype=torch.int64),
        torch.tensor([[0, 5], [40, 30]]),
        targets,
        torch.tensor([-1, 2]),
    )
    network(batch).sum().backward()
    for name in (
        "encoder.0.weight",
        "step_raw",
        "outage_raw",
        "distance_rate",
        "refuse_raw",
        "head_out.weight",
    ):
        grad = dict(network.named_parameters())[name].grad
        assert grad is not None and float(grad.abs().sum()) > 0.0, name


def test_a_larger_canvas_changes_nothing_on_the_map() -> None:
    network = trained_looking_network()
    maps, targets = base_maps()
    h, w = maps.shape[-2:]
    big, _ = base_maps((h + 13, w + 7))
    small_q = q_tables(network, maps, targets)[0]
    big_q = q_tables(network, big, targets)[0][..., :h, :w]
    free = maps[0, 1].numpy() < 0.5
    np.testing.assert_allclose(small_q[..., free], big_q[..., free], atol=1e-4)


def test_plans_stacked_onto_a_canvas_equal_the_plan_on_it() -> None:
    from uavoran.model.planning import stack_plans

    network = trained_looking_network()
    small, targets = base_maps()
    h, w = small.shape[-2:]
    big, _ = base_maps((h + 9, w + 4))
    stacked = stack_plans([network.plan(small, targets)], (h + 9, w + 4))
    direct = network.plan(big, targets)
    free = direct.free[0]
    assert torch.equal(stacked.free[0], free)
    torch.testing.assert_close(stacked.value[0][free], direct.value[0][free])
    torch.testing.assert_close(stacked.reward[0][free], direct.reward[0][free])
