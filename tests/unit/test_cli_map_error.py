"""The map-error options of every command that takes a scenario: parsed and checked up
front (exit status 2, one line), carried into the env config, and reported."""

import json

import numpy as np
import pytest

from services.cli import main
from tests.support.models import untrained_base
from uavoran.model.checkpoint import save_model
from uavoran.radio.radiomap import RadioMap

MAP_ERROR_COMMANDS = {
    "radiomap generate": ["radiomap", "generate", "--scenario", "env2", "--out", "o.npz"],
    "radiomap plot": ["radiomap", "plot", "env2", "--out", "o.png"],
    "plan": ["plan", "--scenario", "env2", "--start", "205,205", "--target", "1105,1105"],
    "train": ["train", "--scenario", "env2", "--out", "o"],
    "transfer": ["transfer", "--from", "m.safetensors", "--scenario", "env2", "--out", "o"],
    "evaluate": ["evaluate", "generalist", "--scenario", "env2"],
    "experiment": ["experiment", "paper", "--out", "o"],
    "demo": ["demo", "--scenario", "env2"],
}


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    return save_model(tmp_path_factory.mktemp("model") / "base.safetensors", untrained_base())


@pytest.mark.parametrize("command", sorted(MAP_ERROR_COMMANDS))
@pytest.mark.parametrize(
    ("option", "value", "says"),
    [
        ("--map-error-db", "-1", "argument --map-error-db: -1 is not >= 0"),
        ("--map-error-db", "nan", "argument --map-error-db: 'nan' is not a finite number"),
        ("--map-error-corr-m", "0", "argument --map-error-corr-m: 0 is not > 0"),
        ("--map-error-corr-m", "x", "argument --map-error-corr-m: 'x' is not a number"),
        ("--map-error-seed", "-2", "argument --map-error-seed: -2 is not >= 0"),
    ],
)
def test_bad_map_error_values_exit_2_with_one_line(command, option, value, says, capsys):
    with pytest.raises(SystemExit) as exit_:
        main([*MAP_ERROR_COMMANDS[command], option, value])
    assert exit_.value.code == 2
    assert says in capsys.readouterr().err.strip().splitlines()[-1]


def test_the_options_reach_the_training_config_and_a_transfer_does_not_inherit_them(model_file):
    from uavoran.agent.config import TrainConfig
    from uavoran.cli import _train_config, build_parser
    from uavoran.model.checkpoint import load_model

    parser = build_parser()
    argv = ["train", "--scenario", "env2", "--out", "o"]
    config = _train_config(parser.parse_args(argv), "env2")
    assert (config.env.map_error_db, config.env.map_error_corr_m, config.env.map_error_seed) == (
        None,
        None,
        None,
    )
    args = parser.parse_args([*argv, "--map-error-db", "6", "--map-error-corr-m", "80"])
    config = _train_config(args, "env2")
    assert (config.env.map_error_db, config.env.map_error_corr_m) == (6.0, 80.0)
    assert config.env.map_error_seed is None
    assert TrainConfig.from_dict(config.to_dict()).env == config.env  # saved with the run
    # a parent trained with an error: its child flies the world its command gives
    parent = load_model(model_file)
    parent.config["env"]["map_error_db"] = 9.0
    child = _train_config(parser.parse_args(argv), "env2", parent)
    assert child.env.map_error_db is None
    child = _train_config(parser.parse_args([*argv, "--map-error-seed", "3"]), "env2", parent)
    assert (child.env.map_error_db, child.env.map_error_seed) == (None, 3)


def test_evaluate_reports_the_planner_on_the_given_map_beside_the_policy(model_file, capsys):
    argv = ["evaluate", str(model_file), "--scenario", "env2", "--episodes", "6", "--seed", "4"]
    assert main([*argv, "--json", "--map-error-db", "12", "--map-error-corr-m", "100"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["map_error"] == {"db": 12.0, "corr_m": 100.0, "seed": 0}
    for key in ("success_rate", "optimality_gap", "optimality_gap_successful"):
        assert key in report
    given = report["planner_on_given_map"]
    assert given["success_rate"] == 1.0 and given["optimality_gap"] > 0.0
    # without an error the baseline is the oracle itself: not reported
    assert main([*argv, "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert plain["planner_on_given_map"] is None
    assert plain["map_error"] == {"db": 0.0, "corr_m": 50.0, "seed": 0}
    assert plain["mean_optimal_cost"] != report["mean_optimal_cost"]  # the oracle's true map


def test_plan_reports_the_given_maps_plan_on_the_true_map(capsys, tmp_path):
    argv = ["plan", "--scenario", "env2", "--start", "205,205", "--target", "1105,1105"]
    assert main([*argv, "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert "true_map" not in plain and "map_error" not in plain
    png = tmp_path / "plan.png"
    assert main([*argv, "--json", "--map-error-db", "8", "--plot", str(png)]) == 0
    erred = json.loads(capsys.readouterr().out)
    assert erred["path"] == plain["path"]  # planned on the map given
    truth = erred["true_map"]
    assert truth["optimal_cost"] <= truth["cost"]
    assert truth["optimality_gap"] == pytest.approx(truth["cost"] / truth["optimal_cost"] - 1)
    assert truth["cost"] == pytest.approx(erred["steps"] + 10.0 * truth["outage_events"])
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_radiomap_generate_writes_the_true_map_with_an_error(capsys, tmp_path):
    given, true = tmp_path / "given.npz", tmp_path / "true.npz"
    assert main(["radiomap", "generate", "--scenario", "env2", "--out", str(given)]) == 0
    argv = ["radiomap", "generate", "--scenario", "env2", "--out", str(true)]
    assert main([*argv, "--map-error-db", "6", "--json"]) == 0
    capsys.readouterr()
    a, b = RadioMap.load(given), RadioMap.load(true)
    assert b.meta["map_error"] == {"db": 6.0, "corr_m": 50.0, "seed": 0}
    assert np.std(b.sinr_db - a.sinr_db) == pytest.approx(6.0, rel=0.15)
    np.testing.assert_array_equal(a.nofly, b.nofly)
