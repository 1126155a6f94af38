"""Hyper-parameters of one training run (from scratch or transfer), saved with its results, and
the spec of the network it trains (:func:`model_spec`, :func:`apply_spec`)."""

from __future__ import annotations

import dataclasses
import json
import typing
from dataclasses import asdict, dataclass, field
from typing import Any

from uavoran.env.config import EnvConfig
from uavoran.env.presets import training_env_config
from uavoran.errors import UserError
from uavoran.lattice import OFFSET_CLIP, OFFSET_INDEX
from uavoran.model.spec import ModelSpec, ObservationSpec, PriorSpec


@dataclass(frozen=True)
class TrainConfig:
    """One training run.

    Attributes:
        env: environment settings (scenario, observation, reward).
        seed: seeds python, numpy, torch and the env.
        num_envs: UAVs collected in parallel.
        max_episodes: stop after this many finished training episodes.
        max_time_s: stop after this much training time [s], evaluations excluded (0 = no limit).
        stop_on_convergence: stop at the first converged evaluation.
        keep_best: without stopping on convergence, save the best evaluated snapshot, not the last.
        keep_best_success: the success rate a snapshot needs for keep_best to rank it by its gap.
        hidden: widths of the shared MLP layers.
        gamma: discount factor.
        n_step: length of the multi-step return.
        n_step_cut_exploration: end a multi-step return before an exploratory action (Watkins).
        lr: Adam learning rate.
        batch_size: replay minibatch size.
        buffer_size: replay capacity [transitions].
        learning_starts: transitions collected before the first update.
        target_tau: soft target-network update rate per gradient update.
        grad_clip: gradient-norm clip.
        deploy_target_network: evaluate and save the target network instead of the online one.
        eps_start: epsilon-greedy exploration's first epsilon.
        eps_end: its last epsilon.
        eps_decay_episodes: episodes over which epsilon decays linearly.
        warm_eps_start: first epsilon of a transfer whose parent already flies the scenario.
        warm_eps_decay_episodes: episodes of that transfer's decay.
        reward_scale: rewards are multiplied by this before learning.
        eval_every_episodes: evaluate the greedy policy every this many training episodes.
        eval_episodes: size of the fixed evaluation set (>= 200 for reported metrics).
        eval_seed: seed of the evaluation set (fixed across runs, so runs compare).
        eval_in_background: evaluate in a child process while training goes on, where exact.
        success_threshold: converged needs greedy success >= this...
        gap_threshold: ...and optimality gap <= this.
        torch_threads: CPU threads for torch and numba's episode draws.
        straight_prior: add the exact straight-flight prior to Q (patch observations, Manhattan).
        per_step_correction: learn the prior's correction per discounted step left.
        grid_levels: cells per side of each learned position grid (empty = none).
        grid_features: features per grid vertex.
        explore_hold_steps: steps an exploratory action is held (1 = plain epsilon-greedy).
        mirror_frame: compute Q in the frame mirrored so the target lies ahead and to the right.
        generalist_base: add the correction to a frozen generalist's (a generalist's transfer).
    """

    env: EnvConfig = field(default_factory=training_env_config)
    seed: int = 0
    num_envs: int = 64
    max_episodes: int = 6000
    max_time_s: float = 0.0
    stop_on_convergence: bool = True
    keep_best: bool = False
    keep_best_success: float = 0.99
    hidden: tuple[int, ...] = (128, 128)
    gamma: float = 0.99
    n_step: int = 3
    n_step_cut_exploration: bool = True
    lr: float = 1e-3
    batch_size: int = 128
    buffer_size: int = 200_000
    learning_starts: int = 2_000
    target_tau: float = 0.01
    grad_clip: float = 10.0
    deploy_target_network: bool = True
    eps_start: float = 0.2
    eps_end: float = 0.02
    eps_decay_episodes: int = 400
    warm_eps_start: float = 0.05
    warm_eps_decay_episodes: int = 50
    reward_scale: float = 0.1
    eval_every_episodes: int = 100
    eval_episodes: int = 200
    eval_seed: int = 12345
    eval_in_background: bool = True
    success_threshold: float = 0.95
    gap_threshold: float = 0.10
    torch_threads: int = 1
    straight_prior: bool = True
    per_step_correction: bool = True
    grid_levels: tuple[int, ...] = (8, 16, 32, 64, 128)
    grid_features: int = 4
    explore_hold_steps: int = 20
    mirror_frame: bool = False
    generalist_base: bool = False

    @property
    def uses_prior(self) -> bool:
        """Whether the Q-network has the straight-flight prior: ``straight_prior``, where the
        prior exists (patch observations and the Manhattan distance reward)."""
        env = self.env
        return (
            self.straight_prior
            and env.observation in ("patch", "egocentric")
            and env.reward.distance_metric == "manhattan"
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (saved in the model's metadata and the run summary)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """The config :meth:`to_dict` wrote (nested env, reward, cost and demand settings);
        keys it does not know are ignored, missing ones take their defaults (a config is a
        run's record: a saved network is rebuilt from its spec, never from this)."""
        return _from_dict(cls, data)

    def with_settings(self, settings: list[str]) -> TrainConfig:
        """This config with ``PATH=JSON`` settings applied, nested fields by dots (e.g.
        ``env.reward.distance_weight=10``); :class:`UserError` naming a path that is no
        field or a value that is not JSON."""
        data = self.to_dict()
        for item in settings:
            path, eq, value = item.partition("=")
            *parents, leaf = path.split(".")
            node: Any = data
            for key in parents:
                node = node.get(key) if isinstance(node, dict) else None
            if not eq or not isinstance(node, dict) or leaf not in node:
                raise UserError(f"{item!r}: no config field {path!r} (PATH=JSON expected)")
            try:
                node[leaf] = json.loads(value)
            except json.JSONDecodeError:
                raise UserError(f"{item!r}: {value!r} is not JSON") from None
        return TrainConfig.from_dict(data)


def field_docs(cls: type) -> dict[str, str]:
    """Each field's line in the ``Attributes:`` section of dataclass ``cls``'s docstring."""
    docs, inside = {}, False
    for line in (cls.__doc__ or "").splitlines():
        text = line.strip()
        if text == "Attributes:":
            inside = True
        elif inside and ":" in text:
            name, _, doc = text.partition(":")
            docs[name.strip()] = doc.strip()
    return {f.name: docs.get(f.name, "") for f in dataclasses.fields(cls)}


def _from_dict(cls: type, data: dict[str, Any]) -> Any:
    """Rebuild dataclass ``cls`` from its :func:`asdict` form, recursing into nested ones."""
    hints = typing.get_type_hints(cls)
    values = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        value, hint = data[f.name], hints[f.name]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint) and isinstance(value, dict):
            value = _from_dict(hint, value)
        elif typing.get_origin(hint) is tuple and isinstance(value, list):
            value = tuple(value)
        values[f.name] = value
    return cls(**values)


def generalist_config(scenario: str = "generated", **overrides: Any) -> TrainConfig:
    """The generalist: the egocentric observation (no position, so no position grid), trained
    over the pre-training pool (:data:`uavoran.env.generated.PRETRAIN_POOL`) or
    fine-tuned in ``scenario``."""
    config = TrainConfig(
        env=training_env_config(scenario, "egocentric"),
        grid_levels=(),
        mirror_frame=True,
    )
    return dataclasses.replace(config, **overrides)


def observation_spec(env: EnvConfig, obs_dim: int) -> ObservationSpec:
    """The observation ``env`` gives, ``obs_dim`` long."""
    return ObservationSpec(
        kind=env.observation,
        obs_dim=obs_dim,
        step_m=env.step_m,
        offset_scale_m=env.offset_scale_m,
        offset_clip=OFFSET_CLIP,
        patch_cells=env.patch_cells,
        patch_spacings_m=tuple(env.patch_spacings_m),
        observe_last_move=env.observe_last_move,
    )


def model_spec(config: TrainConfig, obs_dim: int, n_actions: int) -> ModelSpec:
    """The spec of the network ``config`` trains over an observation ``obs_dim`` long; its
    prior charges the config's reward distance weight."""
    env, rw = config.env, config.env.reward
    prior = None
    if config.uses_prior:
        prior = PriorSpec(
            reward_scale=config.reward_scale,
            gamma=config.gamma,
            step_m=env.step_m,
            offset_scale_m=env.offset_scale_m,
            step_penalty=rw.step_penalty,
            distance_weight_per_km=rw.distance_weight,
            reach_bonus=rw.reach_bonus,
            reach_tolerance_m=env.reach_tolerance_m,
            reversal_penalty=rw.reversal_penalty,
            offset_index=OFFSET_INDEX[env.observation],
        )
    return ModelSpec(
        observation=observation_spec(env, obs_dim),
        n_actions=n_actions,
        hidden=tuple(config.hidden),
        grid_levels=tuple(config.grid_levels),
        grid_features=config.grid_features,
        mirror_frame=config.mirror_frame,
        generalist_base=config.generalist_base,
        per_step_correction=config.per_step_correction and prior is not None,
        prior=prior,
    )


def apply_spec(config: TrainConfig, spec: ModelSpec) -> TrainConfig:
    """``config`` training the network ``spec`` describes: its observation, layers and prior
    (with the reward constants the prior is built from) taken from the spec, whatever
    ``config`` said; every other setting kept."""
    obs = spec.observation
    env = dataclasses.replace(
        config.env,
        observation=obs.kind,
        step_m=obs.step_m,
        offset_scale_m=obs.offset_scale_m,
        patch_cells=obs.patch_cells,
        patch_spacings_m=obs.patch_spacings_m,
        observe_last_move=obs.observe_last_move,
    )
    network: dict[str, Any] = {
        "hidden": spec.hidden,
        "grid_levels": spec.grid_levels,
        "grid_features": spec.grid_features,
        "mirror_frame": spec.mirror_frame,
        "generalist_base": spec.generalist_base,
        "straight_prior": spec.prior is not None,
    }
    if (p := spec.prior) is not None:
        reward = dataclasses.replace(
            env.reward,
            distance_metric="manhattan",
            step_penalty=p.step_penalty,
            distance_weight=p.distance_weight_per_km,
            reach_bonus=p.reach_bonus,
            reversal_penalty=p.reversal_penalty,
        )
        env = dataclasses.replace(env, reward=reward, reach_tolerance_m=p.reach_tolerance_m)
        network |= {
            "gamma": p.gamma,
            "reward_scale": p.reward_scale,
            "per_step_correction": spec.per_step_correction,
        }
    return dataclasses.replace(config, env=env, **network)
