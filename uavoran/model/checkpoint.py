"""Models on disk: safetensors weights plus JSON metadata (never pickle).

Metadata keys (all strings, as safetensors stores them): ``format`` (:data:`FORMAT`, or
:data:`PLANNING_FORMAT` for a planning network),
``model_id``, ``scenario``, ``parent`` (model id or empty), ``spec`` (the
:class:`~uavoran.model.spec.ModelSpec` as JSON: what the network is and reads, which it is
rebuilt from), ``config`` (the TrainConfig of the run that trained it, as JSON: a record, never
read to rebuild the network) and ``metrics`` (JSON).

A ``uavoran-dqn-v2`` file is read as it is (its spec kept the layers beside the observation,
:func:`~uavoran.model.spec.spec_from_v2`). A file of the old format (:data:`OLD_FORMATS`) has no
spec and is refused; ``python scripts/convert_model_v1.py`` converts one whose config records
every setting the spec needs.
"""

from __future__ import annotations

import hashlib
import json
import re
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load, save

from uavoran.errors import UserError
from uavoran.jsonio import strict_json
from uavoran.model.spec import (
    ModelSpec,
    PlanningSpec,
    planning_spec_from_dict,
    spec_from_dict,
    spec_from_v2,
)

FORMAT = "uavoran-dqn-v3"
"""The model file format this version writes for Q-networks over a flat observation."""
PLANNING_FORMAT = "uavoran-planning-v1"
"""The model file format of planning networks (:class:`~uavoran.model.spec.PlanningSpec`)."""
READABLE_FORMATS: dict[str, Callable[[dict[str, Any], str], ModelSpec | PlanningSpec]] = {
    FORMAT: spec_from_dict,
    PLANNING_FORMAT: planning_spec_from_dict,
    "uavoran-dqn-v2": spec_from_v2,
}
"""Formats read, each with its spec parser (v2 kept the layers beside the observation)."""
RESIDUAL = "residual:"
"""Prefix of a residual's tensor name in a planning model file (no weight's name has a
colon)."""
OLD_FORMATS = ("uavoran-dqn-v1",)
"""Earlier formats, refused with a way to a new file."""


@dataclass
class SavedModel:
    """A loaded model: weights, the spec they are the weights of, and metadata.

    Attributes:
        state_dict: the network's weights.
        model_id: unique id (:func:`new_model_id`).
        scenario: the scenario it was trained in.
        parent: the model it was warm-started from, or None.
        spec: what the network is and reads; it is rebuilt from this alone (a
            :class:`~uavoran.model.spec.PlanningSpec` for a planning network).
        config: the training run's config (:meth:`TrainConfig.to_dict`), a record.
        metrics: the run's metrics.
        residuals: a fine-tuned planning network's residual reward per raster of the maps
            it was fine-tuned on (:mod:`uavoran.model.residual`); empty otherwise.
    """

    state_dict: dict[str, torch.Tensor]
    model_id: str
    scenario: str
    parent: str | None
    spec: ModelSpec | PlanningSpec
    config: dict[str, Any]
    metrics: dict[str, Any]
    residuals: dict[str, torch.Tensor] = field(default_factory=dict)

    @property
    def plans(self) -> bool:
        """Whether this is a planning network (it reads maps, not a flat observation)."""
        return isinstance(self.spec, PlanningSpec)

    @property
    def obs_dim(self) -> int:
        """Length of the flat observation the network reads (0 for a planning network)."""
        return 0 if isinstance(self.spec, PlanningSpec) else self.spec.obs_dim

    @property
    def n_actions(self) -> int:
        """Number of discrete actions."""
        return self.spec.n_actions

    @property
    def hidden(self) -> tuple[int, ...]:
        """Widths of the network's shared trunk (a planning network's head)."""
        if isinstance(self.spec, PlanningSpec):
            return (self.spec.network.head_hidden,)
        return self.spec.network.hidden

    @property
    def flat_spec(self) -> ModelSpec:
        """The spec of a Q-network over a flat observation (:class:`UserError` for a planning
        network, which reads the map)."""
        if isinstance(self.spec, PlanningSpec):
            raise UserError(f"model {self.model_id} is a planning network: it reads the map")
        return self.spec

    @property
    def planning_spec(self) -> PlanningSpec:
        """The spec of a planning network (:class:`UserError` for any other)."""
        if not isinstance(self.spec, PlanningSpec):
            raise UserError(f"model {self.model_id} is not a planning network")
        return self.spec

    @property
    def observation(self) -> str:
        """The observation's kind ("patch", "egocentric", "position", or "map" for a
        planning network)."""
        return "map" if isinstance(self.spec, PlanningSpec) else self.spec.observation.kind


def new_model_id(scenario: str, state_dict: dict[str, torch.Tensor]) -> str:
    """``{scenario}-{utc time}-{first 8 hex of the weights' sha256}``.

    A scenario file (a ``.toml`` path) counts by its scenario's name: a path never enters a
    model id, and neither does any character outside ``[A-Za-z0-9_.-]`` (each run of them
    becomes ``-``)."""
    if scenario.lower().endswith(".toml"):
        from uavoran.env.scenarios import get_scenario

        scenario = get_scenario(scenario).name
    scenario = re.sub(r"[^A-Za-z0-9_.-]+", "-", scenario)
    digest = hashlib.sha256()
    for key in sorted(state_dict):
        digest.update(key.encode())
        digest.update(state_dict[key].detach().cpu().numpy().tobytes())
    return f"{scenario}-{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}-{digest.hexdigest()[:8]}"


def _metadata(model: SavedModel) -> dict[str, str]:
    return {
        "format": PLANNING_FORMAT if isinstance(model.spec, PlanningSpec) else FORMAT,
        "model_id": model.model_id,
        "scenario": model.scenario,
        "parent": model.parent or "",
        "spec": strict_json(model.spec.to_dict()),
        "config": strict_json(model.config),
        "metrics": strict_json(model.metrics),
    }


def model_to_bytes(model: SavedModel) -> bytes:
    """``model`` as the bytes of a safetensors file (what the wire and the SDL carry)."""
    tensors = {k: v.detach().cpu().contiguous() for k, v in model.state_dict.items()}
    tensors |= {RESIDUAL + k: v.detach().cpu().contiguous() for k, v in model.residuals.items()}
    return save(tensors, metadata=_metadata(model))


def save_model(path: str | Path, model: SavedModel) -> Path:
    """Write ``model`` as a safetensors file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(model_to_bytes(model))
    return path


def header_metadata(data: bytes) -> dict[str, str]:
    """The ``__metadata__`` of a safetensors file's JSON header (8-byte little-endian size)."""
    if len(data) < 8:
        raise ValueError("shorter than a safetensors header")
    size = int.from_bytes(data[:8], "little")
    if size > len(data) - 8:
        raise ValueError("header size exceeds the data")
    header = json.loads(data[8 : 8 + size])
    if not isinstance(header, dict):
        raise ValueError("header is not a JSON object")
    return header.get("__metadata__") or {}


def model_from_bytes(data: bytes, source: str = "model") -> SavedModel:
    """Parse the bytes of a model file; :class:`UserError` naming ``source`` if they are not
    a safetensors uav-oran model."""
    try:
        meta = header_metadata(data)
        state = load(data)
    except (SafetensorError, ValueError, UnicodeDecodeError) as exc:
        raise UserError(f"{source} is not a safetensors model file: {exc}") from None
    found = meta.get("format")
    if found in OLD_FORMATS:
        raise UserError(
            f"{source} is a uav-oran model of the old format {found}, which does not record "
            f"its network's spec ({FORMAT} does): retrain it (uavoran train / transfer), or "
            "convert it with python scripts/convert_model_v1.py"
        )
    if found not in READABLE_FORMATS:
        raise UserError(f"{source} is a safetensors file but not a uav-oran model ({FORMAT})")
    try:
        spec = READABLE_FORMATS[found](json.loads(meta["spec"]), source)
        residuals = {k[len(RESIDUAL) :]: v for k, v in state.items() if k.startswith(RESIDUAL)}
        return SavedModel(
            state_dict={k: v for k, v in state.items() if not k.startswith(RESIDUAL)},
            residuals=residuals,
            model_id=meta["model_id"],
            scenario=meta["scenario"],
            parent=meta["parent"] or None,
            spec=spec,
            config=json.loads(meta["config"]),
            metrics=json.loads(meta["metrics"]),
        )
    except (KeyError, ValueError) as exc:
        raise UserError(f"{source}: malformed uav-oran model metadata ({exc})") from None


def load_model(path: str | Path) -> SavedModel:
    """Read a model file; :class:`UserError` if it is missing, not safetensors, or not ours."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"model file not found: {path}")
    return model_from_bytes(path.read_bytes(), str(path))
