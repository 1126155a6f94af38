"""The budgets of a training request that does not set them (the rApp's settings from the
environment are :class:`~services.non_rt_ric.settings.RappSettings`)."""

from __future__ import annotations

from dataclasses import dataclass

from uavoran.agent.config import DqnConfig, RunConfig


@dataclass(frozen=True)
class TrainingDefaults:
    """Budgets of a training job whose request leaves them out, the bootstrap's included
    (the library's defaults; a test or a small machine passes smaller ones).

    Attributes:
        max_episodes: episode budget of each stage.
        num_envs: UAVs collected in parallel.
        eval_episodes: size of the fixed evaluation set.
    """

    max_episodes: int = RunConfig.max_episodes
    num_envs: int = DqnConfig.num_envs
    eval_episodes: int = RunConfig.eval_episodes
