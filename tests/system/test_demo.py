"""``uavoran demo``, the README's main job, end to end with small budgets: it starts the
system, flies one mission through every service and writes the summary and the picture
(with ``--json``: the summary on stdout, the readable lines on stderr)."""

from __future__ import annotations

import json

from services.cli import main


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
            "--bootstrap-episodes",
            "24",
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
    assert len(summary["lineage"]) == 2  # fine-tuned <- base (from scratch)
    assert summary["finetune"]["scenario"] == "env2"
    # beside the fine-tune: from scratch in env2 at its gap, or a line; never base's training
    assert "from_scratch" not in summary
    compared = summary["scratch_reference"]
    none = "no from-scratch reference at this quality in env2"
    assert (compared["reference"] is None) == (compared["note"] == none)
    assert summary["finetune"]["episodes"] >= 16
    assert (out / "demo_trajectory.png").read_bytes()[:4] == b"\x89PNG"
    captured = capsys.readouterr()
    # --json: stdout holds the summary alone, the readable lines went to stderr
    assert json.loads(captured.out) == summary
    printed = captured.err
    assert "lineage" in printed and "gap" in printed
    assert none in printed or "from scratch in env2, to the same gap (reference, " in printed
