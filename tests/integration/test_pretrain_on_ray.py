"""``uavoran pretrain --address``: the distillation runs as a task on a Ray head started as an
operator starts one, and writes its planning model into the shared folder."""

from __future__ import annotations

import json

import pytest

from services.cli import main
from uavoran.model.checkpoint import load_model

pytestmark = pytest.mark.slow


def test_pretrain_runs_on_a_ray_head(ray_head, tmp_path, capsys) -> None:
    out = tmp_path / "pre"
    argv = ["pretrain", "--out", str(out), "--cities", "1", "--updates", "2"]
    assert main([*argv, "--address", ray_head, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["updates"] == 2 and summary["best_updates"] == 2
    assert load_model(out / "model.safetensors").plans
    assert json.loads((out / "summary.json").read_text())["model_id"] == summary["model_id"]
