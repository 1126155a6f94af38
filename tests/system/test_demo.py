"""``uavoran demo``, the README's main job, end to end with small budgets: it starts the
system, flies one mission through every service and writes the summary and the picture
(with ``--json``: the summary on stdout, the readable lines on stderr)."""

from __future__ import annotations

import json

from services.cli import main
from uavoran.model.generalist import load_model_ref


def test_demo_flies_a_mission_through_the_system(tmp_path, capsys) -> None:
    out = tmp_path / "out"
    code = main(
        [
            "demo",
            "--json",
            "--scenario",
            "env2",
            "--data-dir",
            str(tmp_path / "data"),
            "--out",
            str(out),
            "--finetune-episodes",
            "16",
        ]
    )
    assert code == 0, capsys.readouterr()
    summary = json.loads((out / "demo_summary.json").read_text())
    assert summary["scenario"] == "env2" and summary["steps"] > 0
    assert summary["xapp_actions"] + summary["local_fallback_actions"] == summary["steps"]
    assert summary["telemetry_samples"] == summary["steps"] + 1
    assert summary["cost"] >= summary["optimal_cost"] > 0
    # fine-tuned <- the shipped generalist, the rApp's root of missions
    assert summary["lineage"][1] == load_model_ref("generalist").model_id
    assert len(summary["lineage"]) == 2 and summary["finetune"]["scenario"] == "env2"
    # the demo's world: the map it is given is wrong by 6 dB at 50 m, as in the study
    assert summary["map_error"] == {"db": 6.0, "corr_m": 50.0, "seed": 0}
    assert summary["finetune"]["map_error"] == summary["map_error"]
    # on the same mission, the planner with only the map given, flown on the true map
    assert summary["planner_on_given_map"]["cost"] >= summary["optimal_cost"] - 1e-9
    # parent and fine-tune on the same evaluation set, as the gate compared them
    tested = summary["evaluation_set"]
    assert 0 <= tested["parent"]["success_rate"] <= 1
    assert tested["finetune"]["optimality_gap"] == summary["finetune"]["optimality_gap"]
    # beside the fine-tune: from scratch in env2 at its gap and map error, or a line
    assert "from_scratch" not in summary
    compared = summary["scratch_reference"]
    none = "no from-scratch reference at this quality in env2"
    assert (compared["reference"] is None) == (compared["note"] == none)
    assert summary["finetune"]["episodes"] == 16
    assert (out / "demo_trajectory.png").read_bytes()[:4] == b"\x89PNG"
    captured = capsys.readouterr()
    # --json: stdout holds the summary alone, the readable lines went to stderr
    assert json.loads(captured.out) == summary
    printed = captured.err
    assert "lineage" in printed and "gap" in printed
    assert none in printed or "from scratch in env2, to the same gap (reference, " in printed
