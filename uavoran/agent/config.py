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
from uavoran.model.spec import (
    FlatObservation,
    ModelSpec,
    NetworkConfig,
    ObservationSpec,
    PriorSpec,
)


@dataclass(frozen=True)
class RunConfig:
    """One run: its seed, budget, stopping rule, evaluation and threads. A transfer takes these
    from the defaults (and its overrides), never from its parent's run.

    Attributes:
        seed: seeds python, numpy, torch and the env.
        max_episodes: stop after this many finished training episodes.
        max_time_s: stop after this much training time [s], evaluations excluded (0 = no limit).
        stop_on_convergence: stop at the first converged evaluation.
        keep_best: without stopping on convergence, save the best evaluated snapshot, not the last.
        keep_best_success: the success rate a snapshot needs for keep_best to rank it by its gap.
        eval_every_episodes: evaluate the greedy policy every this many training episodes.
        eval_episodes: size of the fixed evaluation set (>= 200 for reported metrics).
        eval_seed: seed of the evaluation set (fixed across runs, so runs compare).
        eval_in_background: evaluate in a child process while training goes on, where exact.
        success_threshold: converged needs greedy success >= this...
        gap_threshold: ...and optimality gap <= this.
        torch_threads: CPU threads for torch and numba's episode draws.
    """

    seed: int = 0
    max_episodes: int = 6000
    max_time_s: float = 0.0
    stop_on_convergence: bool = True
    keep_best: bool = False
    keep_best_success: float = 0.99
    eval_every_episodes: int = 100
    eval_episodes: int = 200
    eval_seed: int = 12345
    eval_in_background: bool = True
    success_threshold: float = 0.95
    gap_threshold: float = 0.10
    torch_threads: int = 1


@dataclass(frozen=True)
class DqnConfig:
    """The learner's hyper-parameters (Dueling Double DQN with n-step returns), which a
    transfer inherits from its parent.

    Attributes:
        num_envs: UAVs collected in parallel.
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
        explore_hold_steps: steps an exploratory action is held (1 = plain epsilon-greedy).
    """

    num_envs: int = 64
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
    explore_hold_steps: int = 20


PARTS = ("run", "dqn", "network")
"""The parts of a :class:`TrainConfig` besides its env; every field name is unique across them,
so a flat ``name=value`` override finds its part (:meth:`TrainConfig.override`)."""


@dataclass(frozen=True)
class TrainConfig:
    """One training run, composed of its parts.

    Attributes:
        env: environment settings (scenario, observation, reward).
        run: the run's seed, budget, stopping rule and evaluation.
        dqn: the learner's hyper-parameters.
        network: the Q-network's layers (stored whole in the model's spec).
    """

    env: EnvConfig = field(default_factory=training_env_config)
    run: RunConfig = field(default_factory=RunConfig)
    dqn: DqnConfig = field(default_factory=DqnConfig)
    network: NetworkConfig = field(default_factory=NetworkConfig)

    @property
    def uses_prior(self) -> bool:
        """Whether the Q-network has the straight-flight prior: ``network.straight_prior``,
        where the prior exists (patch observations and the Manhattan distance reward)."""
        env = self.env
        return (
            self.network.straight_prior
            and env.observation in ("patch", "egocentric")
            and env.reward.distance_metric == "manhattan"
        )

    def override(self, **values: Any) -> TrainConfig:
        """This config with fields replaced by their flat names (``max_episodes=16``,
        ``gamma=0.95``, ``hidden=(64,)``, ``env=...``), each in the part that has it;
        :class:`UserError` naming one that no part has."""
        parts: dict[str, dict[str, Any]] = {name: {} for name in PARTS}
        top = {}
        for name, value in values.items():
            if name == "env":
                top[name] = value
            elif (part := part_of(name)) is not None:
                parts[part][name] = value
            else:
                raise UserError(f"no training config field {name!r}")
        for part, changes in parts.items():
            if changes:
                top[part] = dataclasses.replace(getattr(self, part), **changes)
        return dataclasses.replace(self, **top)

    def flat(self) -> dict[str, Any]:
        """Every field of the parts by its flat name (what :meth:`override` takes)."""
        return {
            name: value for part in PARTS for name, value in asdict(getattr(self, part)).items()
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (saved in the model's metadata and the run summary)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """The config :meth:`to_dict` wrote (nested parts, env, reward, cost and demand
        settings), or a record with the parts' fields at the top level (models trained before
        the config had parts); keys it does not know are ignored, missing ones take their
        defaults (a config is a run's record: a saved network is rebuilt from its spec, never
        from this)."""
        nested: dict[str, Any] = {k: dict(v) for k, v in data.items() if k in PARTS}
        for name, value in data.items():
            if (part := part_of(name)) is not None:
                nested.setdefault(part, {}).setdefault(name, value)
        if "env" in data:
            nested["env"] = data["env"]
        return _from_dict(cls, nested)

    def with_settings(self, settings: list[str]) -> TrainConfig:
        """This config with ``PATH=JSON`` settings applied, nested fields by dots (e.g.
        ``env.reward.distance_weight=10``; a part's field may drop its part: ``gamma=0.95``);
        :class:`UserError` naming a path that is no field or a value that is not JSON."""
        data = self.to_dict()
        for item in settings:
            path, eq, value = item.partition("=")
            *parents, leaf = path.split(".")
            if not parents and (part := part_of(leaf)) is not None:
                parents = [part]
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


def part_of(name: str) -> str | None:
    """The part of :class:`TrainConfig` (``run``, ``dqn`` or ``network``) with field ``name``."""
    return _PART_OF.get(name)


_PART_OF = {
    f.name: part
    for part, cls in zip(PARTS, (RunConfig, DqnConfig, NetworkConfig), strict=True)
    for f in dataclasses.fields(cls)
}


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
        network=NetworkConfig(grid_levels=(), mirror_frame=True),
    )
    return config.override(**overrides)


def observation_spec(env: EnvConfig, obs_dim: int) -> ObservationSpec:
    """The observation ``env`` gives, ``obs_dim`` long: its kind and every setting of the env
    the spec shares by name, the offset clip of this version."""
    if env.observation == "map":
        raise ValueError("the map observation is a Dict: no flat Q-network reads it")
    shared = {n: _frozen(getattr(env, n)) for n in SHARED_OBSERVATION}
    kind = typing.cast(FlatObservation, env.observation)
    return ObservationSpec(kind=kind, obs_dim=obs_dim, offset_clip=OFFSET_CLIP, **shared)


def _frozen(value: Any) -> Any:
    """A list (a config read from JSON) as the tuple a spec keeps."""
    return tuple(value) if isinstance(value, list) else value


SHARED_OBSERVATION = tuple(
    f.name for f in dataclasses.fields(ObservationSpec) if f.name in EnvConfig.__dataclass_fields__
)
"""The observation settings that an :class:`EnvConfig` and an :class:`ObservationSpec` share."""


def model_spec(config: TrainConfig, obs_dim: int, n_actions: int) -> ModelSpec:
    """The spec of the network ``config`` trains over an observation ``obs_dim`` long; its
    prior charges the config's reward distance weight."""
    env, rw = config.env, config.env.reward
    prior = None
    if config.uses_prior:
        prior = PriorSpec(
            reward_scale=config.dqn.reward_scale,
            gamma=config.dqn.gamma,
            step_m=env.step_m,
            offset_scale_m=env.offset_scale_m,
            step_penalty=rw.step_penalty,
            distance_weight_per_km=rw.distance_weight,
            reach_bonus=rw.reach_bonus,
            reach_tolerance_m=env.reach_tolerance_m,
            reversal_penalty=rw.reversal_penalty,
            offset_index=OFFSET_INDEX[env.observation],
        )
    net = config.network
    network = dataclasses.replace(
        net,
        hidden=tuple(net.hidden),
        grid_levels=tuple(net.grid_levels),
        straight_prior=prior is not None,
        per_step_correction=net.per_step_correction and prior is not None,
    )
    return ModelSpec(observation_spec(env, obs_dim), n_actions, network, prior)


def apply_spec(config: TrainConfig, spec: ModelSpec) -> TrainConfig:
    """``config`` training the network ``spec`` describes: its observation, layers and prior
    (with the reward constants the prior is built from) taken from the spec, whatever
    ``config`` said; every other setting kept."""
    obs = spec.observation
    env = dataclasses.replace(
        config.env, observation=obs.kind, **{n: getattr(obs, n) for n in SHARED_OBSERVATION}
    )
    dqn = config.dqn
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
        dqn = dataclasses.replace(dqn, gamma=p.gamma, reward_scale=p.reward_scale)
    return dataclasses.replace(config, env=env, dqn=dqn, network=spec.network)


MEMORY_BOUND_BYTES = 8 * 2**30
"""The most memory a run's replay buffer and its UAVs' batch may be estimated to take (8 GiB;
:func:`check_run_size`)."""
OBS_FLOATS_BOUND = 512
"""The estimate's observation length: the largest flat observation (``egocentric``, 492
floats) rounded up."""


def check_run_size(config: TrainConfig) -> None:
    """Refuse, before any work, a config that could not learn or would not fit: a minibatch
    larger than the replay buffer, learning that starts past its capacity, or a buffer and a
    batch of UAVs estimated past :data:`MEMORY_BOUND_BYTES` (two observations of
    :data:`OBS_FLOATS_BOUND` float32 per transition and per UAV, 16 UAV copies of the
    environment's state)."""
    dqn = config.dqn
    if dqn.batch_size > dqn.buffer_size:
        raise UserError(
            f"batch_size {dqn.batch_size} is larger than buffer_size {dqn.buffer_size}: no "
            "minibatch could be drawn, so nothing would be learned"
        )
    if dqn.learning_starts > dqn.buffer_size:
        raise UserError(
            f"learning_starts {dqn.learning_starts} is past buffer_size {dqn.buffer_size}: "
            "learning would never start"
        )
    per_obs = 2 * OBS_FLOATS_BOUND * 4
    estimate = dqn.buffer_size * per_obs + dqn.num_envs * 16 * per_obs
    if estimate > MEMORY_BOUND_BYTES:
        raise UserError(
            f"buffer_size {dqn.buffer_size} and num_envs {dqn.num_envs} would take about "
            f"{estimate / 2**30:.0f} GiB (the bound is {MEMORY_BOUND_BYTES / 2**30:.0f} GiB): "
            "ask for fewer"
        )
