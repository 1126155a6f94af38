"""Short real trainings: the CLI writes every output, transfer records its parent, the
experiment writes Table I. (Budgets are tiny: these check plumbing and honesty, not quality.)"""

import csv
import json

import pytest

from services.cli import main
from uavoran.model.checkpoint import load_model

pytestmark = pytest.mark.slow  # every test here trains, but two quick refusals

QUICK = ["--max-episodes", "16", "--eval-episodes", "20", "--num-envs", "16"]


@pytest.fixture(scope="module")
def base_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("base")
    assert main(["train", "--scenario", "env2", "--seed", "1", "--out", str(out), *QUICK]) == 0
    return out


def test_train_writes_model_curve_csv_and_summary(base_run):
    summary = json.loads((base_run / "summary.json").read_text())
    for key in (
        "convergence_episode",
        "convergence_time_s",
        "episodes_to_95_success",
        "energy_wh",
        "energy_wh_per_km2",
        "energy_method",
        "success_rate",
        "optimality_gap",
        "converged",
    ):
        assert key in summary
    assert summary["energy_wh"] > 0
    # no hardware counter here: the figure must say it is an estimate
    if not summary["energy_measured"]:
        assert summary["energy_method"].startswith("estimate")
    rows = list(csv.DictReader((base_run / "episodes.csv").read_text().splitlines()))
    assert len(rows) >= 16 and set(rows[0]) >= {
        "return",
        "steps",
        "reached",
        "outage_events",
        "epsilon",
        "energy_wh",
    }
    energies = [float(r["energy_wh"]) for r in rows]
    assert energies == sorted(energies)  # cumulative
    assert (base_run / "reward_curve.png").read_bytes()[:4] == b"\x89PNG"
    model = load_model(base_run / "model.safetensors")
    assert model.scenario == "env2" and model.parent is None
    assert model.metrics["episodes"] == summary["episodes"]


def test_train_keep_best_saves_a_snapshot_and_says_which(tmp_path, capsys):
    out = tmp_path / "best"
    argv = ["train", "--scenario", "env2", "--out", str(out), *QUICK, "--no-stop", "--keep-best"]
    assert main([*argv, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    summary = json.loads((out / "summary.json").read_text())
    episodes = [e["episode"] for e in summary["evaluations"]]
    assert report["model_episode"] == summary["model_episode"] in episodes
    assert load_model(out / "model.safetensors").config["run"]["keep_best"] is True


def test_transfer_records_the_parent(base_run, tmp_path, capsys):
    out = tmp_path / "tl"
    argv = [
        "transfer",
        "--from",
        str(base_run / "model.safetensors"),
        "--scenario",
        "env1",
        "--out",
        str(out),
        "--json",
        *QUICK,
    ]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    parent = load_model(base_run / "model.safetensors")
    assert summary["parent"] == parent.model_id
    assert load_model(out / "model.safetensors").parent == parent.model_id
    # the first evaluation is the parent's zero-shot score, before any training
    first = summary["evaluations"][0]
    assert first["episode"] == 0
    assert summary["initial_optimality_gap"] == first["optimality_gap"]
    # it explores little only if the parent already flies env1
    warm = first["success_rate"] >= summary["success_threshold"]
    assert summary["exploration"] == ("warm" if warm else "full")
    rows = list(csv.DictReader((out / "episodes.csv").read_text().splitlines()))
    assert float(rows[0]["epsilon"]) == pytest.approx(0.05 if warm else 0.2)


def test_transfer_refuses_a_non_safetensors_model_before_training(tmp_path, capsys):
    bad = tmp_path / "model.safetensors"
    bad.write_bytes(b"definitely not a model")
    assert (
        main(
            [
                "transfer",
                "--from",
                str(bad),
                "--scenario",
                "env1",
                "--out",
                str(tmp_path / "o"),
                *QUICK,
            ]
        )
        == 2
    )
    assert "not a safetensors" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_no_prior_trains_the_papers_learner_and_transfers_only_to_its_kind(
    base_run, tmp_path, capsys
):
    out = tmp_path / "bare"
    argv = ["train", "--scenario", "env2", "--out", str(out), "--no-prior", *QUICK]
    assert main([*argv, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["straight_prior"] is False
    assert load_model(out / "model.safetensors").config["network"]["straight_prior"] is False
    # untrained, a network without the prior does not fly straight: it is not the prior's
    # 100 % zero-shot policy (the greedy argmax of zero heads is one fixed action)
    assert summary["evaluations"][0]["success_rate"] < 1.0
    # a transfer must be trained as its parent was, and says so before training
    for parent, flag in ((out, []), (base_run, ["--no-prior"])):
        dest = tmp_path / f"tl-{len(flag)}"
        argv = ["transfer", "--from", str(parent / "model.safetensors"), "--scenario", "env1"]
        assert main([*argv, "--out", str(dest), *QUICK, *flag]) == 2
        err = capsys.readouterr().err
        assert "without the straight-flight prior" in err and "--no-prior" in err
        assert not dest.exists()
    argv = ["transfer", "--from", str(out / "model.safetensors"), "--scenario", "env1"]
    assert main([*argv, "--out", str(tmp_path / "tl"), "--no-prior", *QUICK]) == 0


def test_chain_runs_algorithm_1(base_run, tmp_path, capsys):
    argv = [
        "transfer",
        "--from",
        str(base_run / "model.safetensors"),
        "--chain",
        "env1,env2",
        "--out",
        str(tmp_path),
        "--json",
        *QUICK,
    ]
    assert main(argv) == 0
    stages = json.loads(capsys.readouterr().out)["chain"]
    assert [s["scenario"] for s in stages] == ["env1", "env2"]
    assert stages[1]["parent"] == stages[0]["model_id"]
    assert stages[0]["eta_time"] == pytest.approx(1.0)


def test_experiment_quick_writes_table_i(tmp_path):
    from uavoran.studies.experiment import run_paper_experiment
    from uavoran.studies.runner import LocalRunner

    kw = dict(quick=True, targets=("env2",), progress=False, runner=LocalRunner())
    summary = run_paper_experiment(1, tmp_path, **kw)
    table = (tmp_path / "table.md").read_text()
    assert "env2 scratch" in table and "env2 transfer" in table and "1950" in table
    assert "success at episode 0 (zero-shot)" in table and "episodes to gap <= 25 %" in table
    assert "episodes to convergence (gap <= 10 %), KM median [95 % CI] (n converged / N)" in table
    assert "## Transfer against scratch: reductions" in table
    rows = list(csv.DictReader((tmp_path / "table.csv").read_text().splitlines()))
    assert {(r["scenario"], r["method"]) for r in rows} == {
        ("base", "scratch"),
        ("env2", "scratch"),
        ("env2", "transfer"),
    }
    for name in ("reward_curves.png", "energy.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    assert summary["quick"]
    by = {(r["scenario"], r["method"]): r for r in summary["rows"]}
    transfer = by[("env2", "transfer")]
    assert transfer["convergence_episode_reduction"][3] in ("=", ">=", "<=", "n/a")
    # a median not reached lies past the longest run: the quick budget
    median, bound = transfer["convergence_episode"], transfer["convergence_episode_bound"]
    assert median is not None or bound >= 16  # (16 UAVs in parallel may finish more)
    assert summary["straight_prior"] and "corrects the exact straight-flight prior" in table
    base = json.loads((tmp_path / "runs" / "base-scratch-seed0" / "summary.json").read_text())
    assert base["straight_prior"] is True


def test_experiment_without_the_prior_says_so_and_never_mixes_learners(tmp_path):
    from uavoran.agent.transfer import default_config
    from uavoran.errors import UserError
    from uavoran.studies.experiment import run_dir, run_paper_experiment
    from uavoran.studies.runner import LocalRunner

    kw = dict(quick=True, targets=("env2",), progress=False, runner=LocalRunner())
    summary = run_paper_experiment(1, tmp_path, config=default_config(straight_prior=False), **kw)
    assert summary["straight_prior"] is False
    assert "Learner: no prior (--no-prior)" in (tmp_path / "table.md").read_text()
    for kind in ("scratch", "transfer"):
        run = json.loads((run_dir(tmp_path, "env2", kind, 0) / "summary.json").read_text())
        assert run["straight_prior"] is False
    # resuming this folder with the default learner would put two learners in one table
    with pytest.raises(UserError, match="trained without the straight-flight prior"):
        run_paper_experiment(1, tmp_path, **kw)


def test_evaluate_scores_a_model_against_the_planner_and_draws_routes(base_run, tmp_path, capsys):
    png = tmp_path / "routes.png"
    argv = ["evaluate", str(base_run / "model.safetensors"), "--episodes", "12", "--json"]
    assert main([*argv, "--plot", str(png)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["scenario"] == "env2" and report["episodes"] == 12
    assert 0.0 <= report["success_rate"] <= 1.0
    # a policy can never beat the exact planner
    p10 = report["gap_p10_p50_p90"][0]
    assert report["success_rate"] == 0.0 or p10 >= -1e-9
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert report["seed"] == 12345 and report["held_out"] is False  # the set training saw
    # another seed draws other (held-out) episodes
    assert main([*argv, "--seed", "7"]) == 0
    held_out = json.loads(capsys.readouterr().out)
    assert held_out["seed"] == 7 and held_out["held_out"] is True
    assert held_out["mean_optimal_cost"] != report["mean_optimal_cost"]
    # in another scenario with the same spaces it flies there
    assert main([*argv, "--scenario", "env1"]) == 0
    assert json.loads(capsys.readouterr().out)["scenario"] == "env1"


def test_evaluate_refuses_a_file_that_is_not_a_model(tmp_path, capsys):
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"not safetensors")
    assert main(["evaluate", str(bad)]) == 2
    assert "error:" in capsys.readouterr().err


def test_experiment_runs_on_a_local_ray_and_resumes_from_its_outputs(tmp_path):
    import ray

    from uavoran.studies.experiment import run_dir, run_paper_experiment

    # no address: the experiment starts a local Ray with 2 CPUs, and stops it (one seed: its
    # transfer waits on Ray for its base run)
    first = run_paper_experiment(1, tmp_path, quick=True, targets=("env2",), progress=False, jobs=2)
    assert not ray.is_initialized()
    models = sorted(tmp_path.glob("runs/*/model.safetensors"))
    assert len(models) == 3  # base, env2 scratch, env2 transfer
    transfer = load_model(run_dir(tmp_path, "env2", "transfer", 0) / "model.safetensors")
    assert (
        transfer.parent
        == load_model(run_dir(tmp_path, "base", "scratch", 0) / "model.safetensors").model_id
    )
    assert transfer.config["run"]["torch_threads"] == 1
    assert not transfer.config["run"]["eval_in_background"]
    stamps = {m: m.stat().st_mtime_ns for m in models}
    # a rerun keeps every run it finds and rebuilds the same report
    again = run_paper_experiment(1, tmp_path, quick=True, targets=("env2",), progress=False)
    assert {m: m.stat().st_mtime_ns for m in models} == stamps
    assert again["rows"] == first["rows"]
