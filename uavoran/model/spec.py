"""What a saved model's network means: its spec, frozen and written with its weights.

A model's Q-values depend on more than its weights: the observation it reads, the layers
around the learned ones (the position grid, the mirror frame, a generalist base), and the
straight-flight prior with the reward constants it is computed from, none of which the
state dict holds. :class:`ModelSpec` records all of it when the model is built; the network
is rebuilt from the spec alone (:func:`uavoran.model.network.build_network`), so a model means
the same whatever today's defaults are. :func:`spec_from_dict` is strict: a missing or an
unknown key is an error, never a default.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from dataclasses import asdict, dataclass
from typing import Any, Literal

from uavoran.errors import UserError

FlatObservation = Literal["patch", "egocentric", "position"]
"""The observations a Q-network over a flat vector reads (the map observation is a Dict)."""


@dataclass(frozen=True)
class PriorSpec:
    """Constants of the straight-flight prior (all from the training config)."""

    reward_scale: float
    gamma: float
    step_m: float
    offset_scale_m: float
    step_penalty: float
    distance_weight_per_km: float
    reach_bonus: float
    reach_tolerance_m: float
    reversal_penalty: float = 0.0
    offset_index: int = 4
    """Where the observation keeps the target offset (:data:`uavoran.lattice.OFFSET_INDEX`)."""


@dataclass(frozen=True)
class ObservationSpec:
    """The observation a network reads (see :class:`uavoran.env.config.EnvConfig`).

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

    kind: FlatObservation
    obs_dim: int
    step_m: float
    offset_scale_m: float
    offset_clip: float
    patch_cells: int
    patch_spacings_m: tuple[float, ...]
    observe_last_move: bool


@dataclass(frozen=True)
class NetworkConfig:
    """The layers of a Q-network: set in a run's config, stored whole in its model's spec.

    Attributes:
        hidden: widths of the shared MLP layers.
        grid_levels: cells per side of each learned position grid (empty = none).
        grid_features: features per grid vertex.
        mirror_frame: compute Q in the frame mirrored so the target lies ahead and to the right.
        generalist_base: add the correction to a frozen generalist's (a generalist's transfer).
        straight_prior: add the exact straight-flight prior to Q (patch observations, Manhattan).
        per_step_correction: learn the prior's correction per discounted step left.
    """

    hidden: tuple[int, ...] = (128, 128)
    grid_levels: tuple[int, ...] = (8, 16, 32, 64, 128)
    grid_features: int = 4
    mirror_frame: bool = False
    generalist_base: bool = False
    straight_prior: bool = True
    per_step_correction: bool = True


@dataclass(frozen=True)
class ModelSpec:
    """Everything that fixes what ``Q(obs)`` of a saved model means, besides its weights.

    Attributes:
        observation: the observation it reads.
        n_actions: number of discrete actions.
        network: its layers, as built (``straight_prior`` and ``per_step_correction`` are
            false where the network has no prior).
        prior: the straight-flight prior's constants, or None without a prior.
    """

    observation: ObservationSpec
    n_actions: int
    network: NetworkConfig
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
        return q_form(self.prior is not None, self.network.per_step_correction)


@dataclass(frozen=True)
class PlanningConfig:
    """The planning network's layers and the MDP its propagation solves.

    Attributes:
        gamma: discount of the propagation and of the teacher's labels. 0.999, not the DQN
            learner's 0.99: at 0.99 the exact optimal Q of the training reward itself circles
            forever far from the target in the larger cities (success 0 of 50 in gen-1000,
            0.6 in gen-1002), where a discounted loop costs less than the way there; at 0.999
            it reaches every target (gaps 4-7 %).
        step_m: lattice spacing, one node per step [m].
        distance_metric: the distance the reward charges, "manhattan" or "euclidean".
        encoder_channels: widths of the 3 x 3 convolutions of the encoder.
        patch_radius: the head reads the map's outage and no-fly within this many nodes.
        head_hidden: width of the head's hidden layer.
    """

    gamma: float = 0.999
    step_m: float = 10.0
    distance_metric: str = "manhattan"
    encoder_channels: tuple[int, ...] = (16, 16)
    patch_radius: int = 1
    head_hidden: int = 32


@dataclass(frozen=True)
class PlanningSpec:
    """What a planning model is and reads (:class:`uavoran.model.planning.PlanningQNetwork`):
    the city's map on the flown lattice (:data:`uavoran.env.rasters.CHANNELS`), its node, the
    target and the last move, never a flat observation.

    Attributes:
        network: its layers and the MDP its propagation solves.
        n_actions: number of discrete actions (the 4 moves).
        reach_tolerance_m: the radius the map's target channel marks [m].
        reward_scale: its Q-values are the training reward times this.
    """

    network: PlanningConfig
    n_actions: int
    reach_tolerance_m: float
    reward_scale: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (what a model file stores)."""
        return asdict(self)


def planning_spec_from_dict(data: Any, source: str = "model") -> PlanningSpec:
    """The spec :meth:`PlanningSpec.to_dict` wrote (strict, as :func:`spec_from_dict`)."""
    return _strict(PlanningSpec, data, f"{source}: spec")


def q_form(prior: bool, per_step_correction: bool) -> str:
    """In words, what a network adds its learned correction to: the straight-flight prior
    (``prior``), its correction per step left or in total, or nothing."""
    if not prior:
        return "without the straight-flight prior"
    per = "per step left" if per_step_correction else "in total"
    return f"with the straight-flight prior and its correction {per}"


def spec_from_dict(data: Any, source: str = "model") -> ModelSpec:
    """The spec :meth:`ModelSpec.to_dict` wrote; :class:`UserError` naming ``source`` and the
    key if one is missing, unknown or of the wrong type (nothing is filled in)."""
    return _strict(ModelSpec, data, f"{source}: spec")


NETWORK_KEYS_V2 = ("hidden", "grid_levels", "grid_features", "mirror_frame", "generalist_base")
"""The layer keys a ``uavoran-dqn-v2`` spec kept beside the observation, not in ``network``."""


def spec_from_v2(data: Any, source: str = "model") -> ModelSpec:
    """The spec of a ``uavoran-dqn-v2`` file: the same facts with the layers at the top level
    (and no ``straight_prior``: a v2 network has the prior exactly when it records one)."""
    if not isinstance(data, dict):
        raise UserError(f"{source}: spec is not a JSON object")
    layers = (*NETWORK_KEYS_V2, "per_step_correction")
    network = {k: data[k] for k in layers if k in data}
    network["straight_prior"] = data.get("prior") is not None
    rest = {k: v for k, v in data.items() if k not in layers}
    return spec_from_dict({**rest, "network": network}, source)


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
