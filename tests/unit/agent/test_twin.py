"""The twin study: a short sequence fuses what it flew (the map's error falls on the cells
flown, every position flown measured once), its prediction arm is the planner on the map
given, and the command refuses options that are not its own."""

from __future__ import annotations

import json

import pytest

from uavoran.cli import main
from uavoran.studies.twin import TwinConfig, twin_sequence, write_twin_report


def test_a_short_sequence_fuses_what_it_flew() -> None:
    result = twin_sequence("env2", 0, TwinConfig(missions=3, eval_episodes=8))
    rows = result["missions"]
    assert [r["mission"] for r in rows] == [1, 2, 3]
    assert rows[0]["samples"] < rows[1]["samples"] < rows[2]["samples"]
    for row in rows:  # on the cells flown, the fused map is nearer the truth than the prediction
        assert row["rmse_flown_db"] < 0.7 * row["rmse_flown_prediction_db"]
    assert rows[-1]["rmse_eval_cells_db"] < result["prediction"]["rmse_eval_cells_db"]
    assert result["fused"] == rows[-1]
    again = twin_sequence("env2", 0, TwinConfig(missions=3, eval_episodes=8))
    assert again["missions"][-1]["optimality_gap"] == rows[-1]["optimality_gap"]  # seeded


def test_the_report_pairs_the_arms_by_seed(tmp_path) -> None:
    runs = [twin_sequence("env2", s, TwinConfig(missions=2, eval_episodes=6)) for s in (0, 1)]
    summary = write_twin_report(tmp_path, {"env2": runs}, TwinConfig(missions=2))
    (row,) = summary["rows"]
    assert row["seeds"] == 2 and 0 < row["p"] <= 1 and row["p_holm"] >= row["p"]
    assert "| env2 | 2 |" in (tmp_path / "table.md").read_text()
    assert (tmp_path / "curves.png").stat().st_size > 0
    assert json.loads((tmp_path / "summary.json").read_text()) == summary


@pytest.mark.parametrize(
    ("more", "message"),
    [
        (["--arms", "scratch"], "--arms: not options of experiment twin"),
        (["--map-error-db", "0"], "needs a map error"),
        (["--map-error-seed", "3"], "no --map-error-seed"),
        (["--cities", "nowhere"], "nowhere"),
    ],
)
def test_the_twin_command_refuses_what_is_not_its_own(more, message, tmp_path, capsys) -> None:
    assert main(["experiment", "twin", "--out", str(tmp_path / "t"), *more]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "t").exists()


def test_missions_is_the_twin_studys_option_alone(tmp_path, capsys) -> None:
    assert main(["experiment", "transfer", "--out", str(tmp_path), "--missions", "5"]) == 2
    assert "--missions: an option of experiment twin" in capsys.readouterr().err


def test_a_folder_of_other_settings_is_refused_before_any_run(tmp_path, capsys) -> None:
    (tmp_path / "settings.json").write_text(json.dumps(TwinConfig(missions=7).__dict__))
    argv = ["experiment", "twin", "--out", str(tmp_path), "--seeds", "1", "--cities", "env2"]
    assert main(argv) == 2
    assert "holds a twin study of other settings" in capsys.readouterr().err
    assert not (tmp_path / "runs").exists()
    assert main([*argv, "--quick", "--missions", "3"]) == 2
    assert "--quick sets 4 missions" in capsys.readouterr().err
