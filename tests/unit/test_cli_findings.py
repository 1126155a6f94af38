"""Inputs a newcomer gave the commands in their second hour, each of which once ended in a
traceback, a run that could never learn, or a silent acceptance: now one ``error:`` line and
exit status 2 before any work, or an honest answer."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from services.cli import main


def _refused(capsys: pytest.CaptureFixture[str], argv: list[str], message: str) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and message in err[0], err


def test_a_target_no_path_reaches_is_said_in_words_and_in_json(capsys) -> None:
    argv = ["plan", "--scenario", "env1", "--start", "100,100", "--target", "1503,1507"]
    argv += ["--tolerance-m", "1"]  # off the 10-m lattice: within 1 m of no node
    assert main(argv) == 0
    assert capsys.readouterr().out.startswith("UNREACHABLE: no path from (100.0, 100.0) m")
    assert main([*argv, "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["reached"] is False and result["cost"] is None
    assert main([*argv, "--map-error-db", "6", "--json"]) == 0  # strict JSON: no Infinity
    true_map = json.loads(capsys.readouterr().out)["true_map"]
    assert true_map["cost"] is None and true_map["optimality_gap"] is None


@pytest.mark.parametrize(
    ("more", "message"),
    [
        (["--chain", ","], "names no scenario"),
        (["--chain", "env1,nowhere"], "unknown scenario 'nowhere'"),  # before env1 trains
        (["--chain", "env1,env2", "--scenario", "env2"], "not both"),
        (["--from", "generalist", "--chain", "env1,env2"], "a planning parent"),
    ],
)
def test_a_chain_is_checked_whole_before_any_stage_trains(
    capsys, tmp_path: Path, more: list[str], message: str
) -> None:
    _refused(capsys, ["transfer", "--out", str(tmp_path / "run"), *more], message)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("points", "message"),
    [
        ([[1, 2], [3]], "non-empty list of finite"),
        ([], "non-empty list of finite"),
        ([[9000, 9000], [9100, 9100]], "outside the map 'env1'"),
    ],
)
def test_a_plot_trajectory_that_is_ragged_or_off_the_map_is_refused(
    capsys, tmp_path: Path, points: list, message: str
) -> None:
    path = tmp_path / "t.json"
    path.write_text(json.dumps(points))
    argv = ["radiomap", "plot", "env1", "--out", str(tmp_path / "p.png"), "--trajectory", str(path)]
    _refused(capsys, argv, message)
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize(
    ("more", "message"),
    [
        (["--num-envs", "100000000"], "GiB (the bound is 8 GiB)"),
        (["--buffer-size", "100000000"], "GiB (the bound is 8 GiB)"),
        (["--batch-size", "500", "--buffer-size", "100"], "nothing would be learned"),
        (["--learning-starts", "5000", "--buffer-size", "1000"], "would never start"),
    ],
)
def test_a_run_that_could_not_learn_or_fit_is_refused_up_front(
    capsys, tmp_path: Path, more: list[str], message: str
) -> None:
    out = tmp_path / "run"
    _refused(capsys, ["train", "--scenario", "env1", "--out", str(out), *more], message)
    assert not out.exists()


def test_an_import_past_the_grid_bound_is_refused_before_the_grid_is_made(
    capsys, tmp_path: Path
) -> None:
    argv = ["radiomap", "import-p2m", str(_power_file(tmp_path)), "--out", str(tmp_path / "m.npz")]
    _refused(capsys, [*argv, "--cell-size-m", "0.001"], "past the bound of 25,000,000 cells")


def _power_file(tmp_path: Path) -> Path:
    lines = ["# Wireless InSite receiver set", "# <Receiver> X Y Z Distance Power Phase"]
    points = [(i * 4 + j + 1, 2.5 + 5 * j, 2.5 + 5 * i) for i in range(3) for j in range(4)]
    lines += [f"{rid} {x:g} {y:g} 80 100 -60.0 0" for rid, x, y in points]
    p2m = tmp_path / "city_tx1.p2m"
    p2m.write_text("\n".join(lines) + "\n")
    return p2m


@pytest.mark.parametrize(
    ("more", "message"),
    [
        (["--sir", "--noise-dbm", "-90"], "not both"),
        (["--kind", "sinr"], "header names a power column"),  # (it read as outage 1.000)
    ],
)
def test_p2m_options_that_disagree_are_refused(
    capsys, tmp_path: Path, more: list[str], message: str
) -> None:
    argv = ["radiomap", "import-p2m", str(_power_file(tmp_path)), "--out", str(tmp_path / "m.npz")]
    _refused(capsys, [*argv, *more], message)
    assert not (tmp_path / "m.npz").exists()


@pytest.mark.parametrize("more", [["--cities", "env1"], ["--arms", "scratch"], ["--report-only"]])
def test_transfer_study_options_on_the_paper_experiment_are_refused(
    capsys, tmp_path: Path, more: list[str]
) -> None:
    argv = ["experiment", "paper", "--seeds", "1", "--out", str(tmp_path / "e"), *more]
    _refused(capsys, argv, "for experiment transfer")  # (they were ignored)


@pytest.mark.parametrize(
    ("argv", "message"),
    [  # found by benchmarks/fuzz_cli.py
        (
            ["plan", "--scenario", "env1", "--start", "100,100", "--target", "1500,1500"]
            + ["--step-m=1e-320"],  # (a ZeroDivisionError)
            "--step-m",
        ),
        (["radiomap", "plot", "env1", "--out", "{tmp}/p.png", "--trajectory=\x00"], "cannot read"),
        (["evaluate", "mlp-generalist", "--episodes", "99999999999999999999"], "--episodes"),
    ],
)
def test_the_fuzz_finds_are_refused(capsys, tmp_path: Path, argv: list[str], message: str) -> None:
    argv = [a.format(tmp=tmp_path) for a in argv]
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's refusal: its usage line, then the error
        status = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and message in err[-1] and "error:" in err[-1], err
