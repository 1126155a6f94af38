"""The generalist's network is equivariant under the lattice's mirror symmetry."""

import numpy as np
import torch

from uavoran.agent.config import generalist_config, model_spec
from uavoran.env.core import TrajectoryCore
from uavoran.model.network import build_network

CELLS, SCALES = 11, 4


def mirrored(obs: np.ndarray, flip_x: bool, flip_y: bool) -> np.ndarray:
    """The observation of the mirror-image world, written out by hand."""
    out = obs.copy()
    patches = obs[:, 4 : 4 + SCALES * CELLS * CELLS].reshape(-1, SCALES, CELLS, CELLS)
    last = obs[:, -4:].copy()
    if flip_x:
        out[:, [0, 2]] *= -1
        patches = patches[:, :, :, ::-1]
        last[:, [2, 3]] = last[:, [3, 2]]
    if flip_y:
        out[:, [1, 3]] *= -1
        patches = patches[:, :, ::-1, :]
        last[:, [0, 1]] = last[:, [1, 0]]
    out[:, 4 : 4 + SCALES * CELLS * CELLS] = patches.reshape(len(obs), -1)
    out[:, -4:] = last
    return out


def test_mirrored_worlds_get_mirrored_q_values():
    config = generalist_config("base")
    core = TrajectoryCore(config.env, 32)
    core.reset(np.random.default_rng(1), np.arange(32))
    for _ in range(5):
        core.step(np.random.default_rng(2).integers(4, size=32))
    obs = core.observe()
    torch.manual_seed(0)
    net = build_network(model_spec(config, obs.shape[1], 4))
    with torch.no_grad():
        for p in net.parameters():
            p.normal_(0.0, 0.1)  # heads start at zero: give them something to get wrong
        q = net(torch.from_numpy(obs)).numpy()
        for flip_x, flip_y in ((True, False), (False, True), (True, True)):
            q_m = net(torch.from_numpy(mirrored(obs, flip_x, flip_y))).numpy()
            expect = q.copy()
            if flip_x:
                expect[:, [2, 3]] = expect[:, [3, 2]]
            if flip_y:
                expect[:, [0, 1]] = expect[:, [1, 0]]
            np.testing.assert_allclose(q_m, expect, rtol=1e-5, atol=1e-5)
    assert np.abs(q - net.prior(torch.from_numpy(obs)).numpy()).max() > 0.1  # not the prior


def test_a_transfer_from_the_generalist_starts_as_the_generalist_flies():
    from uavoran.agent.parent import is_base_of
    from uavoran.agent.transfer import transfer_config
    from uavoran.model.checkpoint import SavedModel

    config = generalist_config("base")
    core = TrajectoryCore(config.env, 16)
    torch.manual_seed(0)
    parent_spec = model_spec(config, core.obs_dim, 4)
    parent_net = build_network(parent_spec)
    with torch.no_grad():
        for p in parent_net.parameters():
            p.normal_(0.0, 0.1)
    parent = SavedModel(
        state_dict=parent_net.state_dict(),
        model_id="generated-x",
        scenario="generated",
        parent=None,
        spec=parent_spec,
        config=config.to_dict(),
        metrics={},
    )
    child = transfer_config(parent, "env2")
    assert is_base_of(parent, child)
    assert (
        child.env.observation == "patch"
        and child.network.grid_levels
        and not child.network.mirror_frame
    )
    city = TrajectoryCore(child.env, 16)
    city.reset(np.random.default_rng(0), np.arange(16))
    obs = city.observe()
    net = build_network(model_spec(child, obs.shape[1], 4))
    net.load_base(parent_net.state_dict())
    with torch.no_grad():
        before = parent_net(torch.from_numpy(obs[:, 4:])).numpy()
        np.testing.assert_allclose(net(torch.from_numpy(obs)).numpy(), before, atol=1e-5)
    # only the city's own stream learns; the generalist stays as it was
    assert all(not p.requires_grad for p in net.base.parameters())
    assert any(p.requires_grad for p in net.parameters())
    assert not is_base_of(parent, transfer_config(parent, "env2", generalist_base=False))
