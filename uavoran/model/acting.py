"""What every policy of the project offers beside acting: the environment it reads
(:meth:`EnvReader.make_env`, built with the model's own observation settings, so a model
trained with other settings than today's defaults still fits), and Stable-Baselines3's
``predict`` (so ``stable_baselines3.common.evaluation.evaluate_policy`` runs on a project
model)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from uavoran.errors import UserError

if TYPE_CHECKING:
    import gymnasium as gym


class EnvReader:
    """A mixin of the greedy policies: ``self(obs)`` acts; :attr:`env_kwargs` names the
    observation it reads."""

    model_id: str

    def __call__(self, obs: Any) -> np.ndarray | int:  # (the policies define it)
        raise NotImplementedError

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The ``gym.make("uavoran/UavTrajectory-v0", ...)`` keywords of the observation this
        policy reads (``observation`` and its settings)."""
        raise NotImplementedError

    def make_env(self, **kwargs: Any) -> gym.Env:
        """The registered env reading this policy's observation; ``kwargs`` (``scenario``,
        ``render_mode``, any EnvConfig field) are passed on, and may not change it."""
        import gymnasium as gym  # (the model package loads no simulator until an env is made)

        from uavoran.env import ENV_ID

        clash = {k for k in kwargs if k in self.env_kwargs and kwargs[k] != self.env_kwargs[k]}
        if clash:
            raise UserError(
                f"model {self.model_id} reads {self.env_kwargs}: {sorted(clash)} would change "
                "its observation"
            )
        return gym.make(ENV_ID, **{**self.env_kwargs, **kwargs})

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """Stable-Baselines3's ``predict``: the greedy actions of a batch of observations (a
        ``Dict`` observation batched as a dict of arrays, as a VecEnv gives it) or of one,
        and no recurrent state. The policy is greedy: ``deterministic=False`` acts the same."""
        del state, episode_start, deterministic
        if isinstance(observation, dict):
            batch = {k: np.asarray(v) for k, v in observation.items()}
            if batch["node"].ndim == 1:  # one observation
                return np.asarray(self(batch)), None
            n = len(batch["node"])
            return np.array([self({k: v[i] for k, v in batch.items()}) for i in range(n)]), None
        return np.asarray(self(np.asarray(observation))), None
