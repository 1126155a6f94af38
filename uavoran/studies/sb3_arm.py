"""The transfer study's off-the-shelf arm: Stable-Baselines3's DQN from scratch.

It trains on the registered env (``uavoran/UavTrajectory-v0``) built from the ``scratch``
arm's own :class:`~uavoran.env.config.EnvConfig` (the same city, map error, training reward,
exploring starts and patch observation), for the same budget of episodes, and is scored on
the same evaluation set at the same episodes; only the learner differs. Its settings are
SB3's defaults (an MLP of 2 x 64, Adam 1e-4, batch 32, a move every 4 steps trained once,
the target network copied every 10,000 steps, epsilon from 1 to 0.05 over the first 10 % of
the steps), except the replay's capacity, which is the ``scratch`` learner's (SB3's default
of a million transitions of 492 floats would take 4 GB per run). Those 10 % are of the most
steps the budget allows (every episode at S_max): SB3 counts steps, the study episodes.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from uavoran.agent.config import TrainConfig
from uavoran.agent.evaluation import EvaluationSet
from uavoran.env.core import TrajectoryCore
from uavoran.jsonio import strict_json


def sb3_dqn_run(
    path: Path,
    config: TrainConfig,
    held_out: EvaluationSet,
) -> str:
    """Train SB3's DQN in ``config``'s env for ``config.run.max_episodes`` episodes (seed
    ``config.run.seed``), evaluated at episode 0 and every ``config.run.eval_every_episodes``
    on the city's evaluation set, then on ``held_out``; writes ``summary.json`` (the
    evaluations, each with ``episode`` and ``train_cpu_s``, and the totals) and
    ``heldout.json`` into ``path``. A run already there is kept."""
    if (path / "summary.json").is_file() and (path / "heldout.json").is_file():
        return str(path)
    import gymnasium as gym
    import torch
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback

    from uavoran.env import ENV_ID

    torch.set_num_threads(config.run.torch_threads or 1)
    env = gym.make(ENV_ID, config=config.env)
    s_max = TrajectoryCore(config.env, 1).max_steps
    budget, every = config.run.max_episodes, config.run.eval_every_episodes
    eval_set = EvaluationSet(config.env, config.run.eval_episodes, config.run.eval_seed)
    model = DQN(
        "MlpPolicy",
        env,
        buffer_size=config.dqn.buffer_size,
        seed=config.run.seed,
        device="cpu",
    )

    def act(obs: np.ndarray) -> np.ndarray:
        return model.predict(obs, deterministic=True)[0]

    class Schedule(BaseCallback):
        """Counts episodes, evaluates on schedule (outside the CPU clock), stops at the
        budget."""

        def __init__(self) -> None:
            super().__init__()
            self.episodes = 0
            self.excluded_cpu_s = 0.0
            self.cpu0_s = time.process_time()
            self.evaluations: list[dict[str, Any]] = []

        def train_cpu_s(self) -> float:
            return time.process_time() - self.cpu0_s - self.excluded_cpu_s

        def evaluate(self) -> None:
            start_s = time.process_time()
            result, _ = eval_set.evaluate(act)
            self.excluded_cpu_s += time.process_time() - start_s
            record = {"episode": self.episodes, "train_cpu_s": self.train_cpu_s()}
            self.evaluations.append(record | result.to_dict())

        def _on_training_start(self) -> None:
            self.cpu0_s = time.process_time()
            self.evaluate()

        def _on_step(self) -> bool:
            self.episodes += int(np.sum(self.locals["dones"]))
            due = self.episodes % every == 0 or self.episodes >= budget
            if due and self.evaluations[-1]["episode"] != self.episodes:
                self.evaluate()
            return self.episodes < budget

    schedule = Schedule()
    model.learn(total_timesteps=budget * s_max, callback=schedule)
    summary = {
        "learner": "stable-baselines3 DQN (MlpPolicy, SB3 defaults, the scratch arm's replay size)",
        "evaluations": schedule.evaluations,
        "episodes": schedule.episodes,
        "env_steps": int(model.num_timesteps),
        "updates": int(model._n_updates),
        "train_cpu_s": schedule.train_cpu_s(),
    }
    result, _ = held_out.evaluate(act)
    path.mkdir(parents=True, exist_ok=True)
    (path / "heldout.json").write_text(
        strict_json(result.to_dict() | {"episodes": len(held_out.starts)})
    )
    (path / "summary.json").write_text(strict_json(summary))
    return str(path)
