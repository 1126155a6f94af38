"""The rApp's configuration: the system's :class:`~uavoran.wire.settings.Settings` (REST
host/port [UAVORAN_RAPP_HOST, UAVORAN_RAPP_PORT], bootstrap [UAVORAN_RAPP_BOOTSTRAP,
UAVORAN_RAPP_BOOTSTRAP_EPISODES] and Zenoh) plus the budgets of a training request that does
not set them."""

from __future__ import annotations

from dataclasses import dataclass

from uavoran.agent.config import TrainConfig


@dataclass(frozen=True)
class TrainingDefaults:
    """Budgets of a training job whose request leaves them out, the bootstrap's included
    (the library's defaults; a test or a small machine passes smaller ones).

    Attributes:
        max_episodes: episode budget of each stage.
        num_envs: UAVs collected in parallel.
        eval_episodes: size of the fixed evaluation set.
    """

    max_episodes: int = TrainConfig.max_episodes
    num_envs: int = TrainConfig.num_envs
    eval_episodes: int = TrainConfig.eval_episodes
