"""Benchmark: how good can the learner be? The exact optimal Q of the training reward on
``base``, and how well each Q-network holds it when fitted to it directly.

1. Value iteration on the 10 m lattice gives the exact optimal Q of the training MDP (the
   shaped, discounted reward of ``training_env_config``) for each distinct target of the fixed
   evaluation set. Its greedy policy, scored on eq. 1 against the planner, is the best gap this
   reward allows (the planner itself: 0).
2. Each network is then regressed onto that exact Q (Huber loss on all four actions, states
   drawn uniformly over the free cells) for ``--updates`` minibatches, the budget of a 60 s run,
   and its greedy policy is scored the same way: the ceiling of the function class, with no RL
   in the way.

Baseline in the same process: a network without the position grid, on 20/80 m patches, against
the default one (position grid, 10/20/80 m patches).
Run: ``python benchmarks/bench_q_ceiling.py [--scenario base] [--updates 7500]
[--distance-weight PER_KM] [--gamma 0.99]`` (``--updates 0``: the exact Q alone; the weight defaults
to the training reward's).
"""

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from uavoran.agent.config import TrainConfig, model_spec
from uavoran.agent.evaluation import EvaluationSet
from uavoran.agent.transfer import default_config
from uavoran.env.core import TrajectoryCore
from uavoran.env.scenarios import get_scenario
from uavoran.jsonio import strict_json
from uavoran.lattice import MOVES
from uavoran.model.network import build_network

NETWORKS = {
    "no position grid, 20/80 m patches": {"grid_levels": (), "patch_spacings_m": (20.0, 80.0)},
    "default: position grid, 10/20/80 m patches": {},
}


def exact_q(config: TrainConfig, target_xy_m: np.ndarray) -> np.ndarray:
    """The optimal Q ``(4, ny, nx)`` of the training reward (times ``reward_scale``) for one
    target, by value iteration over every free cell centre (0 at no-fly cells). Each move's
    reward and next cell come from the environment's own step, one UAV per free cell, each with
    no last move: so the reversal penalty is never charged, and none is due, since an optimal
    flight never undoes a move."""
    rm = get_scenario(config.env.scenario).radio_map()
    free = np.argwhere(~rm.nofly)
    xs, ys = rm.cell_centers_m()
    index = np.full(rm.shape, -1)
    index[free[:, 0], free[:, 1]] = np.arange(len(free))
    core = TrajectoryCore(config.env, len(free))
    rewards, nexts, ends = [], [], []
    for action in range(len(MOVES)):
        core.reset(
            np.random.default_rng(0),
            np.arange(len(free)),
            np.stack([xs[free[:, 1]], ys[free[:, 0]]], axis=1),
            target_xy_m,
        )
        out = core.step(np.full(len(free), action))
        rewards.append(config.dqn.reward_scale * out["reward"])
        nexts.append(index[core.cells(core.pos)])
        ends.append(out["terminated"])
    value = np.zeros(len(free))
    while True:
        q = np.stack(
            [
                r + config.dqn.gamma * np.where(end, 0.0, value[nxt])
                for r, nxt, end in zip(rewards, nexts, ends, strict=True)
            ]
        )
        new = q.max(axis=0)
        if np.abs(new - value).max() < 1e-6:
            table = np.zeros((len(MOVES), *rm.shape))
            table[:, free[:, 0], free[:, 1]] = q
            return table
        value = new


def main() -> dict:
    parser = argparse.ArgumentParser()
    parser.add_argument("--updates", type=int, default=7500)
    parser.add_argument("--batch-size", type=int, default=128)
    parser.add_argument(
        "--distance-weight",
        type=float,
        default=None,
        help="per km (default: the training reward's)",
    )
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scenario", default="base")
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    base = default_config(args.scenario)
    weight = (
        base.env.reward.distance_weight if args.distance_weight is None else args.distance_weight
    )
    reward = replace(base.env.reward, distance_weight=weight)
    base = base.override(gamma=args.gamma, env=replace(base.env, reward=reward))
    eval_set = EvaluationSet(base.env, base.run.eval_episodes, base.run.eval_seed)
    rm = eval_set.core.radio_map
    targets = np.unique(eval_set.targets, axis=0)
    t0 = time.perf_counter()
    tables = np.stack([exact_q(base, t) for t in tqdm(targets, desc="exact Q")])
    vi_s = time.perf_counter() - t0
    size, origin = np.array(rm.size_m), np.array(rm.origin_m)

    def table_policy(obs: np.ndarray) -> np.ndarray:
        # every observation starts with the normalised UAV and target positions
        iy, ix = eval_set.core.cells(obs[:, :2] * size + origin)
        target = obs[:, 2:4] * size + origin
        k = np.abs(target[:, None, :] - targets[None]).sum(axis=2).argmin(axis=1)
        return tables[k, :, iy, ix].argmax(axis=1)

    exact, _ = eval_set.evaluate(table_policy)
    free = np.argwhere(~rm.nofly)
    xs, ys = rm.cell_centers_m()
    fits = {}
    for name, over in (NETWORKS if args.updates else {}).items():
        spacings = over.get("patch_spacings_m", base.env.patch_spacings_m)
        net_over = {k: v for k, v in over.items() if k != "patch_spacings_m"}
        cfg = replace(base, env=replace(base.env, patch_spacings_m=spacings)).override(**net_over)
        evals = EvaluationSet(cfg.env, cfg.run.eval_episodes, cfg.run.eval_seed)
        core = TrajectoryCore(cfg.env, args.batch_size)
        torch.manual_seed(args.seed)
        rng = np.random.default_rng(args.seed)
        net = build_network(model_spec(cfg, core.obs_dim, 4))
        optimizer = torch.optim.Adam(net.parameters(), lr=cfg.dqn.lr)
        t0 = time.perf_counter()
        for _ in tqdm(range(args.updates), desc=name[:30]):
            cells = free[rng.integers(len(free), size=args.batch_size)]
            k = rng.integers(len(targets), size=args.batch_size)
            core.pos = np.stack([xs[cells[:, 1]], ys[cells[:, 0]]], axis=1)
            core.target = targets[k].copy()
            q = net(torch.as_tensor(core.observe()))
            goal = torch.as_tensor(tables[k, :, cells[:, 0], cells[:, 1]], dtype=torch.float32)
            loss = torch.nn.functional.smooth_l1_loss(q, goal)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
        fit_s = time.perf_counter() - t0
        with torch.no_grad():
            result, _ = evals.evaluate(lambda o, n=net: n(torch.as_tensor(o)).argmax(dim=1).numpy())
        fits[name] = {"fit_s": fit_s, "final_loss": float(loss), **result.to_dict()}
    return {
        "benchmark": "q_ceiling",
        "scenario": args.scenario,
        "distance_weight_per_km": weight,
        "gamma": args.gamma,
        "distinct_targets": len(targets),
        "value_iteration_s": vi_s,
        "exact_q_greedy": exact.to_dict(),
        "updates": args.updates,
        "supervised_fit": fits,
        "machine": machine(),
    }


if __name__ == "__main__":
    print(strict_json(main(), indent=2))
