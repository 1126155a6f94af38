"""A parent model for a run, checked before any training: its spaces and observation fit the
environment, it means Q the way the run's network does, or it is the frozen base the run
builds on."""

from __future__ import annotations

from dataclasses import asdict, replace

from uavoran.agent.config import TrainConfig, observation_spec
from uavoran.env.config import EnvConfig
from uavoran.errors import UserError
from uavoran.model.checkpoint import SavedModel
from uavoran.model.spec import q_form


def check_compatible(
    model: SavedModel,
    obs_dim: int,
    n_actions: int,
    observation: str,
    env: EnvConfig | None = None,
) -> None:
    """Refuse a model whose spaces do not match the environment's, before any training;
    given ``env``, also one whose observation has other settings (patches, offset scale,
    last move, ...) than the env gives, naming them."""
    problems = []
    if model.obs_dim != obs_dim:
        problems.append(f"observation size {model.obs_dim} != env's {obs_dim}")
    if model.n_actions != n_actions:
        problems.append(f"{model.n_actions} actions != env's {n_actions}")
    if model.observation != observation:
        problems.append(f"observation mode {model.observation!r} != env's {observation!r}")
    elif env is not None:
        ours, theirs = asdict(model.flat_spec.observation), asdict(observation_spec(env, obs_dim))
        problems += [
            f"observation {k} {v!r} != env's {theirs[k]!r}"
            for k, v in ours.items()
            if k != "obs_dim" and v != theirs[k]
        ]
    if problems:
        raise UserError(
            f"model {model.model_id} does not fit this environment: " + "; ".join(problems)
        )


def is_base_of(model: SavedModel, config: TrainConfig) -> bool:
    """Whether ``model`` is a generalist that ``config``'s network takes as its frozen base:
    the parent sees the egocentric observation, mirrored, with the same trunk and no base of
    its own; the child the patch observation with the same patches, and a generalist base."""
    spec, env = model.flat_spec, config.env
    parent, po = spec.network, spec.observation
    child = observation_spec(env, po.obs_dim)
    return (
        config.network.generalist_base
        and po.kind == "egocentric"
        and env.observation == "patch"
        and parent.mirror_frame
        and not parent.generalist_base
        and replace(po, kind="patch") == child
        and parent.hidden == tuple(config.network.hidden)
    )


def check_same_q_form(model: SavedModel, config: TrainConfig) -> None:
    """Refuse a parent whose network means something else than the one ``config`` trains
    (with or without the straight-flight prior, its correction per step left or in total),
    before any training: its weights would load, and be wrong."""
    parent = model.flat_spec.q_form()
    child = q_form(config.uses_prior, config.network.per_step_correction and config.uses_prior)
    if parent != child:
        raise UserError(
            f"model {model.model_id} was trained {parent}, this run trains {child}: train the "
            "transfer as its parent was (--no-prior goes with a parent trained with --no-prior)"
        )
