"""The twin study: a short sequence fuses what it flew (the map's error falls on the cells
flown, every position flown measured once), its prediction arm is the planner on the map
given, its fine-tunes fly the map each mission is given, the report compares the fine-tunes'
episodes at both ends of the sequences (censored ones censored), and the command refuses
options that are not its own."""

from __future__ import annotations

import json

import pytest

from uavoran.cli import main
from uavoran.studies.twin import TwinConfig, twin_run, twin_sequence, write_twin_report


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


def _tune(episodes: int | None) -> dict:
    return {"episodes_needed": episodes, "train_cpu_s": 1.0}


def test_the_report_compares_the_fine_tunes_first_and_last_missions(tmp_path) -> None:
    config = TwinConfig(missions=20, finetune_episodes=480)
    runs = [twin_sequence("env2", s, TwinConfig(missions=1, eval_episodes=4)) for s in (0, 1)]
    for run in runs:  # the planner's figures of one mission stand for every mission here
        run["missions"] = [{**run["missions"][0], "mission": m} for m in range(1, 21)]
    fused = [48] * 10 + [0] * 10, [72] * 10 + [24] * 9 + [None]
    prediction = [48] * 10 + [48] * 10, [None] * 20
    tunes = [
        {
            "speed_index": 700.0,
            "missions": [
                {
                    "mission": m + 1,
                    "finetune_fused": _tune(f[m]),
                    "finetune_prediction": _tune(p[m]),
                }
                for m in range(20)
            ],
        }
        for f, p in zip(fused, prediction, strict=True)
    ]
    summary = write_twin_report(tmp_path, {"env2": runs}, config, {"env2": tunes})
    (row,) = summary["finetune_rows"]
    assert row["fused_first_median"] == 60 and row["fused_last_median"] == 12
    assert row["target_met"] and row["fused_censored"] == 1 and row["prediction_censored"] == 20
    assert row["prediction_first_median"] == float("inf")  # half or more censored: "> 480"
    # the last missions' medians per seed, censored ones at the budget: 0 - 48, 24 - 480
    assert row["difference_last_median"] == pytest.approx((-48 - 456) / 2)
    table = (tmp_path / "table.md").read_text()
    assert "| env2 | 2 | 60 / 12 | yes | > 480 / > 480 | 1 / 20 of 40 |" in table
    assert json.loads((tmp_path / "summary.json").read_text())["finetune_rows"][0]["p"] == 1.0 / 2


@pytest.mark.slow
def test_a_fine_tuned_sequence_writes_each_missions_fine_tunes(tmp_path) -> None:
    config = TwinConfig(missions=2, eval_episodes=6, finetune_episodes=16, finetune_seeds=1)
    twin_run(str(tmp_path), "env2", 0, config.__dict__)
    folder = tmp_path / "runs" / "env2-twin-seed0"
    tunes = json.loads((folder / "finetunes.json").read_text())["missions"]
    assert [t["mission"] for t in tunes] == [1, 2]
    first = tunes[0]  # the first mission is given the prediction: both arms fly the same
    same = lambda tune: {k: v for k, v in tune.items() if k != "train_cpu_s"}  # noqa: E731
    assert same(first["finetune_fused"]) == same(first["finetune_prediction"])
    for tune in (t[arm] for t in tunes for arm in ("finetune_fused", "finetune_prediction")):
        assert tune["episodes"] <= 16 and tune["env_steps"] > 0
        assert tune["episodes_needed"] is None or tune["episodes_needed"] == tune["episodes"]
    summary = json.loads((folder / "summary.json").read_text())
    assert "finetune_fused" not in summary["missions"][0]
    twin_run(str(tmp_path), "env2", 1, config.__dict__)  # a seed past finetune_seeds
    assert not (tmp_path / "runs" / "env2-twin-seed1" / "finetunes.json").exists()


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
