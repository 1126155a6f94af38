"""Convert a model file of the old format (``uavoran-dqn-v1``) to the current one.

A v1 file has no spec: its network was rebuilt from the training config it recorded, with
today's defaults for any key missing. This reads the spec from that config: every setting the
spec needs must be in it (a missing one is named and nothing is written), except the
switches added while v1 was written (:data:`ADDED_LATER`), which a config saved before them
lacks, and which are then off, as they were in its network. So the new file means what the
old one did when it was saved. The weights, model id, parent, config
and metrics are kept as they are.

The offset clip is not in a v1 config: it is taken as ``--offset-clip`` (default: this
version's, :data:`uavoran.lattice.OFFSET_CLIP`, that of every model trained since the
egocentric observation; earlier ones clipped at 10).

Run: ``python scripts/convert_model_v1.py OLD.safetensors NEW.safetensors [--offset-clip X]``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from safetensors.torch import load

from uavoran.errors import UserError
from uavoran.lattice import OFFSET_CLIP, OFFSET_INDEX
from uavoran.model.checkpoint import OLD_FORMATS, SavedModel, header_metadata, save_model
from uavoran.model.spec import ModelSpec, NetworkConfig, ObservationSpec, PriorSpec

ADDED_LATER: dict[str, Any] = {
    "fourier_octaves": 0,
    "grid_levels": [],
    "per_step_correction": False,
    "mirror_frame": False,
    "generalist_base": False,
    "env.observe_last_move": False,
    "env.reward.reversal_penalty": 0.0,
}
"""Switches added while v1 was written, as off: a config without one was saved before it
existed, so its network did not have it (today's default may well be on)."""


def _get(data: dict[str, Any], path: str) -> Any:
    """``data``'s value at dotted ``path``; :data:`ADDED_LATER`'s if it is one of those and
    missing; UserError naming it if another is missing."""
    node: Any = data
    for key in path.split("."):
        if not isinstance(node, dict) or key not in node:
            if path in ADDED_LATER:
                return ADDED_LATER[path]
            raise UserError(f"the v1 config lacks {path}: cannot tell what the network was")
        node = node[key]
    return node


def spec_of_v1(meta: dict[str, str], offset_clip: float = OFFSET_CLIP) -> ModelSpec:
    """The spec of the network a v1 file's metadata describes (as v1 rebuilt it)."""
    config = json.loads(meta["config"])

    def get(path: str) -> Any:
        return _get(config, path)

    if get("fourier_octaves"):
        raise UserError("the model has Fourier features, which this version no longer builds")
    kind = meta["observation"]
    if kind != get("env.observation"):
        said = get("env.observation")
        raise UserError(f"the file says observation {kind!r}, its config {said!r}")
    uses_prior = (
        get("straight_prior")
        and kind in ("patch", "egocentric")
        and get("env.reward.distance_metric") == "manhattan"
    )
    prior = None
    if uses_prior:
        prior = PriorSpec(
            reward_scale=float(get("reward_scale")),
            gamma=float(get("gamma")),
            step_m=float(get("env.step_m")),
            offset_scale_m=float(get("env.offset_scale_m")),
            step_penalty=float(get("env.reward.step_penalty")),
            distance_weight_per_km=float(get("env.reward.distance_weight")),
            reach_bonus=float(get("env.reward.reach_bonus")),
            reach_tolerance_m=float(get("env.reach_tolerance_m")),
            reversal_penalty=float(get("env.reward.reversal_penalty")),
            offset_index=OFFSET_INDEX[kind],
        )
    return ModelSpec(
        observation=ObservationSpec(
            kind=kind,
            obs_dim=int(meta["obs_dim"]),
            step_m=float(get("env.step_m")),
            offset_scale_m=float(get("env.offset_scale_m")),
            offset_clip=float(offset_clip),
            patch_cells=int(get("env.patch_cells")),
            patch_spacings_m=tuple(float(s) for s in get("env.patch_spacings_m")),
            observe_last_move=bool(get("env.observe_last_move")),
        ),
        n_actions=int(meta["n_actions"]),
        network=NetworkConfig(
            hidden=tuple(int(h) for h in json.loads(meta["hidden"])),
            grid_levels=tuple(int(g) for g in get("grid_levels")),
            grid_features=int(get("grid_features")),
            mirror_frame=bool(get("mirror_frame")),
            generalist_base=bool(get("generalist_base")),
            straight_prior=prior is not None,
            per_step_correction=bool(get("per_step_correction")) and prior is not None,
        ),
        prior=prior,
    )


def convert(old: Path, new: Path, offset_clip: float = OFFSET_CLIP) -> SavedModel:
    """Write ``old`` (a v1 file) as a current-format file at ``new``; returns the model."""
    data = old.read_bytes()
    meta = header_metadata(data)
    if meta.get("format") not in OLD_FORMATS:
        old_formats = ", ".join(OLD_FORMATS)
        raise UserError(f"{old} is not a uav-oran model of an old format ({old_formats})")
    model = SavedModel(
        state_dict=load(data),
        model_id=meta["model_id"],
        scenario=meta["scenario"],
        parent=meta["parent"] or None,
        spec=spec_of_v1(meta, offset_clip),
        config=json.loads(meta["config"]),
        metrics=json.loads(meta["metrics"]),
    )
    from uavoran.model.policy import GreedyPolicy

    GreedyPolicy(model)  # the weights fit the network the spec describes
    save_model(new, model)
    return model


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path, help="model file of the old format")
    parser.add_argument("new", type=Path, help="where to write the converted model")
    parser.add_argument("--offset-clip", type=float, default=OFFSET_CLIP)
    args = parser.parse_args()
    try:
        model = convert(args.old, args.new, args.offset_clip)
    except UserError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {args.new} ({model.model_id})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
