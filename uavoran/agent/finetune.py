"""Fine-tuning a planning network in one city, by reward alone.

The network plans over the map it is given; where that map is wrong
(:mod:`uavoran.radio.map_error`), the rewards the UAV is paid say so. The fine-tune keeps a
**residual reward map** per lattice the city is flown on, zero at first (so it starts exactly as
the pre-trained network flies), and after every batch of training episodes sets the residual of
each node entered to what entering it was paid, less what the network predicted (the reward of a
move that was refused says nothing of the node, and the reversal penalty is the move's, not the
node's). Then it plans again with the corrected reward. The network's weights stay as they are:
what a city teaches is where its map is wrong, which is the city's, not the network's.

Nothing but the rewards of its own flights enters: no planner, no true map. Every
``eval_every`` episodes (and at episode 0) the greedy policy flies the fixed evaluation set
every arm shares, scored against the planner on the true map (failures charged their
cost-to-go); those evaluations are not training and their CPU time is not counted.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch

from uavoran.agent.evaluation import EvaluationSet
from uavoran.agent.threads import use_cpu_threads
from uavoran.env.config import EnvConfig
from uavoran.env.core import TrajectoryCore
from uavoran.env.map_observation import MapObserver
from uavoran.errors import UserError
from uavoran.lattice import REVERSE
from uavoran.model.checkpoint import SavedModel, new_model_id
from uavoran.model.planning import PlanningPolicy, q_tables
from uavoran.model.residual import ResidualMaps
from uavoran.radio.radiomap import RadioMap
from uavoran.speed import speed_index


@dataclass(frozen=True)
class FineTuneConfig:
    """Settings of a fine-tune.

    Attributes:
        episodes: training episodes (the budget).
        batch: episodes flown at once between two corrections of the residual map.
        epsilon: random moves in the training flights.
        eval_every: training episodes between two evaluations (a multiple of ``batch``).
        eval_episodes: size of the evaluation set.
        eval_seed: its seed.
        seed: seeds the training episodes and moves.
        success_threshold: converged needs greedy success >= this...
        gap_threshold: ...and an optimality gap (failures charged) <= this.
        stop_on_convergence: stop at the first converged evaluation (else fly the budget).
    """

    episodes: int = 120
    batch: int = 8
    epsilon: float = 0.05
    eval_every: int = 24
    eval_episodes: int = 200
    eval_seed: int = 12345
    seed: int = 0
    success_threshold: float = 0.95
    gap_threshold: float = 0.10
    stop_on_convergence: bool = False


class FineTuner:
    """A fine-tune of a planning model in one env (module docstring), flying ``given_maps`` in
    place of the scenario's maps where given (a twin's fused map)."""

    def __init__(
        self,
        model: SavedModel,
        env: EnvConfig,
        config: FineTuneConfig,
        given_maps: list[RadioMap] | None = None,
    ) -> None:
        self.config = config
        self.env = env
        self.parent = model
        self.network = PlanningPolicy.of(model).network
        self.scale = model.planning_spec.reward_scale
        self.residuals = ResidualMaps()
        self.core = TrajectoryCore(env, config.batch, given_maps)
        self.observer = MapObserver(self.core)
        self.rng = np.random.default_rng(config.seed)
        self.episodes = 0
        self.env_steps = 0

    def policy(self) -> PlanningPolicy:
        """The greedy policy with the residuals learned so far (a fresh cache of plans)."""
        return PlanningPolicy(self.network, residuals=self.residuals)

    def model(self, metrics: dict[str, Any]) -> SavedModel:
        """The fine-tuned model: the parent's network and spec, the residuals learned in
        this city, ``metrics``."""
        residuals = self.residuals.tensors()
        return SavedModel(
            state_dict=self.parent.state_dict,
            model_id=new_model_id(self.env.scenario, residuals),
            scenario=self.env.scenario,
            parent=self.parent.model_id,
            spec=self.parent.spec,
            config={"fine_tune": asdict(self.config), "env": asdict(self.env)},
            metrics=metrics,
            residuals=residuals,
        )

    def fly_batch(self) -> dict[str, float]:
        """Fly ``batch`` training episodes with the current residual, then learn from what
        entering each node was paid; the batch's success and steps."""
        cfg, core, network = self.config, self.core, self.network
        n = cfg.batch
        core.reset(self.rng, np.arange(n))
        obs = self.observer.observe()
        maps = torch.from_numpy(obs.maps())
        targets = torch.from_numpy(obs.targets)
        plan = network.replan(
            network.plan(maps, targets), self.residuals.of(obs.raster_keys, maps.shape[-2:])
        )
        assert plan.residual is not None  # replan sets it
        base = (plan.reward - plan.residual).numpy()
        tables = q_tables(network, maps, targets, plan)  # acting is a lookup
        index = obs.index
        active = np.ones(n, dtype=bool)
        reached = np.zeros(n, dtype=bool)
        entered: list[tuple[int, np.ndarray, float]] = []  # (map, node, residual)
        state = obs
        with torch.no_grad():
            while active.any():
                who = np.flatnonzero(active)
                b, a = state.nodes[who, 0], state.nodes[who, 1]
                q = tables[index[who], state.last_move[who] + 1, :, b, a]
                actions = np.zeros(n, dtype=np.int64)
                actions[who] = q.argmax(axis=1)
                explore = who[self.rng.random(len(who)) < cfg.epsilon]
                actions[explore] = self.rng.integers(4, size=len(explore))
                last = state.last_move.copy()
                before = core.pos.copy()
                out = core.step(actions)
                core.pos[~active] = before[~active]
                self.env_steps += len(who)
                state = self.observer.observe()
                nodes = state.nodes
                for i in who[~out["refused"][who]]:
                    reward = self.scale * float(out["reward"][i])
                    if last[i] >= 0 and REVERSE[last[i]] == actions[i]:
                        reward += self.scale * self.env.reward.reversal_penalty
                    m, (b, a) = int(index[i]), nodes[i]
                    entered.append((m, nodes[i].copy(), reward - float(base[m, b, a])))
                reached |= active & out["reached"]
                active &= ~(out["terminated"] | out["truncated"])
        for m in range(len(obs.keys)):
            rows = [(node, value) for mm, node, value in entered if mm == m]
            if rows:
                raster = obs.sources[m][0]
                self.residuals.learn(
                    obs.raster_keys[m],
                    raster.shape,
                    np.array([r[0] for r in rows]),
                    np.array([r[1] for r in rows], dtype=np.float32),
                )
        self.episodes += n
        return {"success_rate": float(reached.mean())}


def finetune(
    model: SavedModel,
    env: EnvConfig,
    config: FineTuneConfig,
    progress: bool = False,
    held_out: EvaluationSet | None = None,
    on_batch: Callable[[int], None] | None = None,
    given_maps: list[RadioMap] | None = None,
) -> tuple[dict[str, Any], SavedModel]:
    """Fine-tune ``model`` in ``env`` for ``config.episodes`` episodes. The summary: every
    evaluation, convergence (episode and training CPU seconds), the lowest success seen, the
    planner on the given map as the baseline, the counts beside the times, and (``held_out``)
    the final policy's score on those episodes; and the fine-tuned model (its residuals, the
    summary but the evaluations as its metrics). ``on_batch`` is called with the episodes
    flown after every batch (an exception it raises ends the fine-tune). ``given_maps``: the
    maps the UAV is given in place of the scenario's (a twin's fused map; the truth, and so the
    rewards and the oracle, still the scenario's with the env's map error)."""
    from tqdm import tqdm

    if config.eval_every % config.batch or config.episodes % config.batch:
        raise UserError(
            f"the fine-tune flies {config.batch} episodes at a time: its budget and evaluation "
            f"interval must be multiples of {config.batch}"
        )
    use_cpu_threads(1)
    tuner = FineTuner(model, env, config, given_maps)
    eval_set = EvaluationSet(env, config.eval_episodes, config.eval_seed, given_maps)
    speed = speed_index()
    evaluations: list[dict[str, Any]] = []
    cpu_s = 0.0

    def evaluate() -> None:
        result, _ = eval_set.evaluate(tuner.policy())
        evaluations.append(
            {
                "episode": tuner.episodes,
                "env_steps": tuner.env_steps,
                "train_cpu_s": cpu_s,
                "success_rate": result.success_rate,
                "optimality_gap": result.optimality_gap,
                "nodes_corrected": tuner.residuals.nodes_known,
            }
        )

    def converged(evaluation: dict[str, Any]) -> bool:
        return (
            evaluation["success_rate"] >= config.success_threshold
            and evaluation["optimality_gap"] <= config.gap_threshold
        )

    evaluate()
    bar = tqdm(total=config.episodes, disable=not progress, desc="fine-tune", unit="episode")
    while tuner.episodes < config.episodes and not (
        config.stop_on_convergence and converged(evaluations[-1])
    ):
        t0 = time.process_time()
        tuner.fly_batch()
        cpu_s += time.process_time() - t0
        bar.update(config.batch)
        if on_batch is not None:
            on_batch(tuner.episodes)
        if tuner.episodes % config.eval_every == 0 or tuner.episodes == config.episodes:
            evaluate()
    bar.close()
    first = next((e for e in evaluations if converged(e)), None)
    baseline = eval_set.given_map_baseline()
    policy = tuner.policy()
    scored = None if held_out is None else held_out.evaluate(policy)[0].to_dict()
    summary: dict[str, Any] = {
        "parent": model.model_id,
        "scenario": env.scenario,
        "area_km2": tuner.core.area_km2,
        "map_error": tuner.core.map_errors[0].to_dict(),
        "episodes": tuner.episodes,
        "env_steps": tuner.env_steps,
        "train_cpu_s": cpu_s,
        "speed_index": speed,
        "converged": first is not None,
        "convergence_episode": None if first is None else first["episode"],
        "convergence_cpu_s": None if first is None else first["train_cpu_s"],
        "initial_success_rate": evaluations[0]["success_rate"],
        "initial_optimality_gap": evaluations[0]["optimality_gap"],
        "lowest_success_rate": min(e["success_rate"] for e in evaluations),
        "final_success_rate": evaluations[-1]["success_rate"],
        "final_optimality_gap": evaluations[-1]["optimality_gap"],
        "planner_on_given_map": {
            "success_rate": baseline.success_rate,
            "optimality_gap": baseline.optimality_gap,
        },
        "nodes_corrected": tuner.residuals.nodes_known,
        "config": asdict(config),
    }
    if held_out is not None and scored is not None:
        summary["held_out"] = scored | {"episodes": len(held_out.optimal_cost)}
    tuned = tuner.model(summary)
    return {"model_id": tuned.model_id, **summary, "evaluations": evaluations}, tuned
