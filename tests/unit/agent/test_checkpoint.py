import json

import pytest
import torch
from safetensors.torch import save_file

from uavoran.agent.config import TrainConfig, model_spec
from uavoran.agent.parent import check_compatible, check_same_q_form
from uavoran.errors import UserError
from uavoran.model.checkpoint import (
    SavedModel,
    load_model,
    model_from_bytes,
    model_to_bytes,
    save_model,
)
from uavoran.model.wire import model_artifact, model_from_artifact
from uavoran.wire.errors import WireError


def model(config: TrainConfig | None = None, obs_dim: int = 250, **kw) -> SavedModel:
    config = config or TrainConfig()
    args = dict(
        state_dict={"w": torch.arange(6, dtype=torch.float32).reshape(2, 3)},
        model_id="base-1",
        scenario="base",
        parent=None,
        spec=model_spec(config, obs_dim, 4),
        config=config.to_dict(),
        metrics={"x": 1.5},
    )
    args.update(kw)
    return SavedModel(**args)


def test_round_trip_keeps_weights_and_metadata(tmp_path):
    path = save_model(tmp_path / "m.safetensors", model(parent="root-0"))
    loaded = load_model(path)
    torch.testing.assert_close(loaded.state_dict["w"], model().state_dict["w"])
    assert (loaded.model_id, loaded.parent, loaded.hidden, loaded.metrics) == (
        "base-1",
        "root-0",
        (128, 128),
        {"x": 1.5},
    )
    assert loaded.spec == model().spec


def _with_metadata(path, **changes: str | None) -> None:
    """Rewrite a model file's metadata: each key set to its value, or dropped for None."""
    from safetensors.torch import load_file

    from uavoran.model.checkpoint import header_metadata

    meta = header_metadata(path.read_bytes())
    for key, value in changes.items():
        if value is None:
            meta.pop(key)
        else:
            meta[key] = value
    save_file(load_file(str(path)), str(path), metadata=meta)


def test_a_model_carries_its_spec_and_loading_fills_no_gap(tmp_path):
    path = save_model(tmp_path / "m.safetensors", model())
    spec = model().spec.to_dict()
    del spec["prior"]["reversal_penalty"]
    _with_metadata(path, spec=json.dumps(spec))
    with pytest.raises(UserError, match=r"spec\.prior lacks reversal_penalty"):
        load_model(path)
    spec = model().spec.to_dict() | {"dropout": 0.1}
    _with_metadata(path, spec=json.dumps(spec))
    with pytest.raises(UserError, match="unknown keys dropout"):
        load_model(path)
    _with_metadata(path, spec=None)
    with pytest.raises(UserError, match="malformed"):
        load_model(path)


def test_a_model_of_the_old_format_is_refused_with_a_way_to_a_new_one(tmp_path):
    path = save_model(tmp_path / "m.safetensors", model())
    _with_metadata(path, format="uavoran-dqn-v1")
    with pytest.raises(UserError, match=r"old format uavoran-dqn-v1.*retrain.*convert_model_v1"):
        load_model(path)


def test_the_network_is_rebuilt_from_the_spec_whatever_the_config_says(tmp_path):
    """The config is a record: a model whose config no longer parses, or says something else
    than its network, is still rebuilt as it was trained."""
    import numpy as np

    from uavoran.model.network import build_network
    from uavoran.model.policy import GreedyPolicy

    config = TrainConfig().override(per_step_correction=False, hidden=(16,), grid_levels=(4,))
    spec = model_spec(config, 250, 4)
    net = build_network(spec)
    saved = model(config, state_dict=net.state_dict())
    saved.config = {"per_step_correction": True}
    loaded = load_model(save_model(tmp_path / "m.safetensors", saved))
    obs = np.random.default_rng(0).random((8, 250), dtype=np.float32)
    with torch.no_grad():
        expected = net(torch.from_numpy(obs)).numpy()
    np.testing.assert_allclose(GreedyPolicy(loaded).q_values(obs), expected)


def test_not_safetensors_is_refused_before_training(tmp_path):
    bad = tmp_path / "model.pt"
    bad.write_bytes(b"\x80\x04pickle? no thanks" + bytes(64))
    with pytest.raises(UserError, match="not a safetensors"):
        load_model(bad)
    with pytest.raises(UserError, match="not found"):
        load_model(tmp_path / "missing.safetensors")


def test_foreign_safetensors_is_refused(tmp_path):
    other = tmp_path / "other.safetensors"
    save_file({"x": torch.zeros(2)}, str(other), metadata={"format": "something-else"})
    with pytest.raises(UserError, match="not a uav-oran model"):
        load_model(other)


def test_mismatched_spaces_are_refused():
    with pytest.raises(UserError, match="observation size 250 != env's 4"):
        check_compatible(model(), 4, 4, "patch")
    with pytest.raises(UserError, match="observation mode"):
        check_compatible(model(), 250, 4, "position")
    check_compatible(model(), 250, 4, "patch")


def test_no_pickle_anywhere_in_the_library():
    """Models and maps are loaded without pickle: no torch.load, pickle or allow_pickle=True."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[3]
    offenders = []
    for path in [*root.glob("uavoran/**/*.py"), *root.glob("services/**/*.py")]:
        if path.name.endswith("_pb2.py"):
            continue
        text = path.read_text()
        for needle in ("torch.load(", "import pickle", "allow_pickle=True", "pickle.load"):
            if needle in text:
                offenders.append(f"{path.relative_to(root)}: {needle}")
    assert offenders == []


def test_a_model_of_another_architecture_is_refused_before_training(tmp_path):
    from uavoran.agent.trainer import train
    from uavoran.env.core import TrajectoryCore
    from uavoran.model.network import build_network

    cfg = TrainConfig().override(hidden=(16,), max_episodes=1)
    obs_dim = TrajectoryCore(cfg.env, 1).obs_dim
    other = model(cfg, obs_dim, state_dict=build_network(model_spec(cfg, obs_dim, 4)).state_dict())
    # in the foreground: no evaluation process to start and stop around the refusal
    child = TrainConfig().override(hidden=(32,), max_episodes=1, eval_in_background=False)
    with pytest.raises(UserError, match="does not fit this network"):
        train(child, other, progress=False)


def test_a_parent_of_another_q_form_is_refused_and_the_same_form_is_not():
    from dataclasses import replace

    default = TrainConfig()
    with_prior = model(default)
    check_same_q_form(with_prior, default)
    other_forms = (
        default.override(straight_prior=False),
        default.override(per_step_correction=False),
    )
    for child in other_forms:
        with pytest.raises(UserError, match="train the transfer as its parent was"):
            check_same_q_form(with_prior, child)
    # without the prior, the correction's form does not exist: those networks are the same
    bare = default.override(straight_prior=False)
    check_same_q_form(model(bare), bare.override(per_step_correction=False))
    # nor does the prior exist with the paper's Euclidean distance reward
    euclid = replace(default.env.reward, distance_metric="euclidean")
    no_prior_env = replace(default, env=replace(default.env, reward=euclid))
    assert not no_prior_env.uses_prior
    check_same_q_form(model(bare), no_prior_env)


def _refuse_constant(name: str) -> None:
    raise AssertionError(f"{name} is not standard JSON")


def test_metadata_is_standard_json_even_with_an_infinite_gap():
    bad = model(metrics={"optimality_gap": float("inf"), "curve": [1.0, float("nan")]})
    loaded = model_from_bytes(model_to_bytes(bad))
    assert loaded.metrics == {"optimality_gap": None, "curve": [1.0, None]}
    artifact = model_artifact(bad)
    assert json.loads(artifact.metrics_json, parse_constant=_refuse_constant) == loaded.metrics


def test_artifact_round_trip_verifies_the_sha256():
    artifact = model_artifact(model())
    assert model_from_artifact(artifact).model_id == "base-1"
    artifact.sha256 = "0" * 64
    with pytest.raises(WireError, match="sha256"):
        model_from_artifact(artifact)
    artifact = model_artifact(model())
    artifact.safetensors = artifact.safetensors[:-1] + b"x"
    with pytest.raises(WireError, match="sha256"):
        model_from_artifact(artifact)
