"""The ``uavoran`` commands, in-process (``services.cli.main``) and once as the console script."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from services.cli import main
from uavoran.radio.radiomap import RadioMap


def run_json(capsys, *argv: str) -> dict:
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_radiomap_generate_prints_shape_coverage_and_mean_outage(capsys, tmp_path):
    out = tmp_path / "base.npz"
    stats = run_json(capsys, "radiomap", "generate", "--scenario", "base", "--out", str(out))
    assert stats["shape"] == [201, 201]
    assert 0 < stats["coverage_fraction"] < 1 and 0 < stats["mean_outage"] < 1
    assert RadioMap.load(out).stats()["mean_outage"] == pytest.approx(stats["mean_outage"])


def test_radiomap_plot_with_trajectory(capsys, tmp_path):
    traj = tmp_path / "traj.json"
    traj.write_text(json.dumps([[200, 200], [600, 200], [600, 900]]))
    png = tmp_path / "map.png"
    assert main(["radiomap", "plot", "base", "--out", str(png), "--trajectory", str(traj)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plan_json_is_consistent(capsys, tmp_path):
    res = run_json(
        capsys,
        "plan",
        "--scenario",
        "base",
        "--start",
        "200,200",
        "--target",
        "1600,1700",
        "--plot",
        str(tmp_path / "p.png"),
    )
    path = np.array(res["path"])
    assert res["reached"] and res["steps"] == len(path) - 1
    assert np.all(np.abs(np.diff(path, axis=0)).sum(axis=1) == pytest.approx(10.0))
    assert res["cost"] == pytest.approx(res["steps"] + 10.0 * res["outage_events"])
    assert (tmp_path / "p.png").is_file()


def test_demand_json(capsys, tmp_path):
    users = tmp_path / "users.json"
    users.write_text(json.dumps([{"x_m": 1500, "y_m": 1500}, [1600, 1650], [1700, 1500]]))
    res = run_json(capsys, "demand", "--scenario", "base", "--users", str(users))
    assert res["served_users"] == 3 and res["target"]["altitude_m"] == 100.0


def test_scenarios_lists_the_simulated_ones(capsys):
    names = [s["name"] for s in run_json(capsys, "scenarios")["scenarios"]]
    assert {"base", "env1", "env2"} <= set(names)


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["plan", "--scenario", "nowhere", "--start", "1,1", "--target", "2,2"],
            "unknown scenario",
        ),
        (["plan", "--scenario", "base", "--start=-100,5", "--target", "2,2"], "outside the map"),
        (["radiomap", "plot", "nowhere", "--out", "x.png"], "unknown scenario"),
    ],
)
def test_user_errors_exit_2_with_a_clear_message(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_users_outside_the_area_and_malformed_users(capsys, tmp_path):
    f = tmp_path / "u.json"
    f.write_text(json.dumps([[5000, 5000]]))
    assert main(["demand", "--scenario", "base", "--users", str(f)]) == 2
    assert "outside" in capsys.readouterr().err
    f.write_text("{not json")
    assert main(["demand", "--scenario", "base", "--users", str(f)]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_start_in_a_no_fly_cell_is_refused(capsys, tmp_path):
    rm = RadioMap(
        np.zeros((20, 20)),
        np.zeros((20, 20)),
        10.0,
        altitude_m=50.0,
        building_height_m=np.full((20, 20), 80.0),
    )
    from uavoran.cli import _check_free
    from uavoran.errors import UserError

    with pytest.raises(UserError, match="no-fly"):
        _check_free(rm, (55.0, 55.0), "start")


@pytest.mark.slow
def test_console_script_reports_errors_without_traceback():
    beside = Path(sys.executable).with_name("uavoran")
    exe = str(beside) if beside.exists() else shutil.which("uavoran")
    if exe is None:
        pytest.skip("console script not installed (pip install -e .)")
    proc = subprocess.run(
        [exe, "plan", "--scenario", "atlantis", "--start", "1,1", "--target", "2,2"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "unknown scenario 'atlantis'" in proc.stderr and "Traceback" not in proc.stderr


def test_import_p2m_command_end_to_end(capsys, tmp_path):
    """Two transmitters' power grids -> SINR -> outage map, rescaled, written as .npz."""
    pts = [(i * 4 + j + 1, 2.5 + 5 * j, 2.5 + 5 * i) for i in range(3) for j in range(4)]
    files = []
    for tx, level in ((1, -60.0), (2, -70.0)):
        lines = ["# Wireless InSite receiver set", "# <Receiver> X Y Z Distance Power Phase"]
        lines += [f"{rid} {x:g} {y:g} 80 100 {level + (rid % 3):.4e} 0" for rid, x, y in pts]
        path = tmp_path / f"city_tx{tx}.p2m"
        path.write_text("\n".join(lines) + "\n")
        files.append(str(path))
    out = tmp_path / "city.npz"
    stats = run_json(
        capsys, "radiomap", "import-p2m", *files, "--out", str(out), "--area-m", "40,30", "--sir"
    )
    rm = RadioMap.load(out)
    assert rm.size_m == pytest.approx((40.0, 30.0)) and rm.altitude_m == 80.0
    assert stats["mean_outage"] == pytest.approx(rm.stats()["mean_outage"])
    assert rm.outage.min() >= 0.0 and rm.outage.max() <= 1.0


def test_import_p2m_malformed_is_a_clear_error(capsys, tmp_path):
    bad = tmp_path / "bad.p2m"
    bad.write_text("# header\n1 0 0 80 10 not-a-number 0\n")
    assert main(["radiomap", "import-p2m", str(bad), "--out", str(tmp_path / "o.npz")]) == 2
    err = capsys.readouterr().err
    assert "bad.p2m" in err and "Traceback" not in err


def test_every_train_config_field_is_an_option_of_train_and_transfer():
    from uavoran.agent.config import TrainConfig
    from uavoran.cli import _train_config, build_parser

    parser = build_parser()
    fields = list(TrainConfig().flat())
    assert {"seed", "gamma", "hidden"} <= set(fields)  # one of each part
    for command in ("train", "transfer"):
        sub = parser._subparsers._group_actions[0].choices[command]
        flags = {s for a in sub._actions for s in a.option_strings}
        assert {"--" + name.replace("_", "-") for name in fields} <= flags
        assert {"--no-stop", "--no-prior", "--keep-best", "--set"} <= flags
    argv = ["train", "--scenario", "base", "--out", "x", "--lr", "3e-4", "--hidden", "64"]
    args = parser.parse_args([*argv, "--grid-levels", "--no-stop", "--set", "env.n_users=7"])
    config = _train_config(args, "base")
    assert (config.dqn.lr, config.network.hidden, config.network.grid_levels) == (3e-4, (64,), ())
    assert not config.run.stop_on_convergence and config.env.n_users == 7
    assert config.dqn.n_step == TrainConfig().dqn.n_step  # an option not given keeps the default
    from uavoran.errors import UserError

    with pytest.raises(UserError, match=r"no config field 'env\.nope'"):
        _train_config(parser.parse_args([*argv, "--set", "env.nope=1"]), "base")


def test_version_and_defaults_in_help(capsys) -> None:
    from uavoran import __version__
    from uavoran.cli import build_parser, run

    with pytest.raises(SystemExit) as exit_:
        run(build_parser(), ["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"uavoran {__version__}"
    with pytest.raises(SystemExit):
        run(build_parser(), ["plan", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "w2 of eq. 1 (default: 10.0)" in text
    assert "(A*, eq. 1 cost)" in " ".join(build_parser().format_help().split())


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["train", "--scenario", "base", "--out", "o", "--max-episodes", "-5"], "-5 is not >= 1"),
        (["train", "--scenario", "base", "--out", "o", "--max-episodes", "0"], "0 is not >= 1"),
        (["train", "--scenario", "base", "--out", "o", "--max-time-s", "-1"], "-1 is not >= 0"),
        (["train", "--scenario", "base", "--out", "o", "--num-envs", "0"], "0 is not >= 1"),
        (["train", "--scenario", "base", "--out", "o", "--gamma", "1.5"], "1.5 is not <= 1"),
        (["train", "--scenario", "base", "--out", "o", "--lr", "nan"], "not a finite number"),
        (["evaluate", "generalist", "--episodes", "-3"], "-3 is not between 1 and 100000"),
        (["pretrain", "--out", "o", "--cities", "0"], "0 is not between 1 and 4096"),
        (["experiment", "paper", "--out", "o", "--jobs", "0"], "0 is not >= 1"),
    ],
)
def test_numbers_are_checked_while_parsing(argv, says, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert says in err[-1], err


def test_out_is_checked_before_training(tmp_path, capsys) -> None:
    earlier = tmp_path / "run"
    earlier.mkdir()
    (earlier / "summary.json").write_text("{}")
    assert main(["train", "--scenario", "base", "--out", str(earlier)]) == 2
    assert "holds a run already (give --overwrite" in capsys.readouterr().err
    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert main(["train", "--scenario", "base", "--out", str(a_file)]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    stage = tmp_path / "chain" / "1-env1"
    stage.mkdir(parents=True)
    (stage / "model.safetensors").write_bytes(b"")
    assert main(["transfer", "--chain", "base,env1", "--out", str(tmp_path / "chain")]) == 2
    assert "1-env1: holds a run already" in capsys.readouterr().err


def test_a_reader_that_closes_the_pipe_gets_no_traceback():
    """``uavoran ... --json | head``: the command stops quietly when its reader is gone."""
    import subprocess
    import sys

    code = "from uavoran.cli import main; raise SystemExit(main(['scenarios', '--json']))"
    process = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    assert process.stdout is not None
    process.stdout.close()  # the reader is gone before the command writes its JSON
    _, err = process.communicate(timeout=120)
    assert b"Traceback" not in err and b"Exception ignored" not in err, err.decode()
    assert process.returncode == 141
