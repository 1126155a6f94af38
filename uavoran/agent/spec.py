"""What a saved model's network means: its spec, frozen and written with its weights.

A model's Q-values depend on more than its weights: the observation it reads, the layers
around the learned ones (the position grid, the mirror frame, a generalist base), and the
straight-flight prior with the reward constants it is computed from, none of which the
state dict holds. :class:`ModelSpec` records all of it when the model is built; the network
is rebuilt from the spec alone (:func:`uavoran.agent.dqn.build_network`), so a model means
the same whatever today's defaults are. :func:`spec_from_dict` is strict: a missing or an
unknown key is an error, never a default.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import asdict, dataclass
from typing import Any, Literal

from uavoran.agent.config import TrainConfig
from uavoran.agent.network import PriorSpec
from uavoran.env.core import OFFSET_CLIP, OFFSET_INDEX, EnvConfig
from uavoran.errors import UserError


@dataclass(frozen=True)
class ObservationSpec:
    """The observation a network reads (see :class:`uavoran.env.core.EnvConfig`).

    Attributes:
        kind: "patch", "egocentric" or "position".
        obs_dim: its length.
        step_m: distance of one move [m] (the offset in steps is clipped to one of them).
        offset_scale_m: the target offset is divided by this [m].
        offset_clip: ...and clipped to +-this.
        patch_cells: side of each outage patch [samples].
        patch_spacings_m: one patch per spacing [m].
        observe_last_move: the observation ends with the last move (one-hot).
    """

    kind: Literal["patch", "egocentric", "position"]
    obs_dim: int
    step_m: float
    offset_scale_m: float
    offset_clip: float
    patch_cells: int
    patch_spacings_m: tuple[float, ...]
    observe_last_move: bool


@dataclass(frozen=True)
class ModelSpec:
    """Everything that fixes what ``Q(obs)`` of a saved model means, besides its weights.

    Attributes:
        observation: the observation it reads.
        n_actions: number of discrete actions.
        hidden: widths of the shared MLP trunk.
        grid_levels: cells per side of each learned position grid (empty = none).
        grid_features: features per grid vertex.
        mirror_frame: Q is computed in the mirrored frame (see
            :class:`~uavoran.agent.network.MirrorFrame`).
        generalist_base: the network adds its correction to a frozen generalist's.
        per_step_correction: the correction is learned per discounted step left (with a prior).
        prior: the straight-flight prior's constants, or None without a prior.
    """

    observation: ObservationSpec
    n_actions: int
    hidden: tuple[int, ...]
    grid_levels: tuple[int, ...]
    grid_features: int
    mirror_frame: bool
    generalist_base: bool
    per_step_correction: bool
    prior: PriorSpec | None

    @property
    def obs_dim(self) -> int:
        """Length of the observation."""
        return self.observation.obs_dim

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (what a model file stores)."""
        return asdict(self)

    def q_form(self) -> str:
        """In words, what the network adds its learned correction to (:func:`q_form`)."""
        return q_form(self.prior is not None, self.per_step_correction)


def q_form(prior: bool, per_step_correction: bool) -> str:
    """In words, what a network adds its learned correction to: the straight-flight prior
    (``prior``), its correction per step left or in total, or nothing."""
    if not prior:
        return "without the straight-flight prior"
    per = "per step left" if per_step_correction else "in total"
    return f"with the straight-flight prior and its correction {per}"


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


def spec_from_dict(data: Any, source: str = "model") -> ModelSpec:
    """The spec :meth:`ModelSpec.to_dict` wrote; :class:`UserError` naming ``source`` and the
    key if one is missing, unknown or of the wrong type (nothing is filled in)."""
    return _strict(ModelSpec, data, f"{source}: spec")


def _strict(cls: type, data: Any, where: str) -> Any:
    """Dataclass ``cls`` from its :func:`asdict` form, every field given and nothing else."""
    if not isinstance(data, dict):
        raise UserError(f"{where} is not a JSON object")
    names = [f.name for f in dataclasses.fields(cls)]
    missing = [n for n in names if n not in data]
    unknown = sorted(set(data) - set(names))
    if missing:
        raise UserError(f"{where} lacks {', '.join(missing)}")
    if unknown:
        raise UserError(f"{where} has unknown keys {', '.join(unknown)}")
    hints = typing.get_type_hints(cls)
    return cls(**{n: _value(hints[n], data[n], f"{where}.{n}") for n in names})


def _value(hint: Any, value: Any, where: str) -> Any:
    """``value`` as type ``hint`` (a dataclass, optional, tuple, literal or scalar)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        (hint,) = [a for a in args if a is not type(None)]
        return _value(hint, value, where)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return _strict(hint, value, where)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise UserError(f"{where} is not a list")
        return tuple(_value(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
    if origin is Literal:
        if value not in args:
            raise UserError(f"{where} is {value!r}, not one of {', '.join(map(repr, args))}")
        return value
    if hint is bool:
        ok = isinstance(value, bool)
    elif hint is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif hint is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        value = float(value) if ok else value
    else:
        ok = isinstance(value, hint)
    if not ok:
        raise UserError(f"{where} is {value!r}, not a {hint.__name__}")
    return value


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
