"""The runner of the studies: each run a task in a scratch folder, its outputs written home by
the submitting process, runs kept on a rerun, a failed task reported with its seed, city and
error and retried once; on a real local Ray (2 CPUs) a study gives the same runs as in this
process."""

import csv
import json
import logging
from pathlib import Path

import pytest

from uavoran.studies.runner import LocalRunner, RayRunner, Run, RunsFailed, run_all


def write_run(study: str, name: str, parent: str | None = None) -> None:
    """A toy run: its summary says which process made it and what its parent held."""
    import os

    folder = Path(study) / "runs" / name
    folder.mkdir(parents=True, exist_ok=True)
    seen = None
    if parent is not None:
        seen = json.loads((Path(study) / "runs" / parent / "summary.json").read_text())["name"]
    (folder / "model.safetensors").write_bytes(name.encode())
    summary = {"name": name, "parent": seen, "pid": os.getpid(), "files": [str(folder)]}
    (folder / "summary.json").write_text(json.dumps(summary))


def flaky_run(study: str, name: str, tries: str, fail_times: int) -> None:
    """A toy run that fails its first ``fail_times`` tries (counted in the file ``tries``)."""
    count = Path(tries)
    n = int(count.read_text()) + 1 if count.exists() else 1
    count.write_text(str(n))
    if n <= fail_times:
        raise ValueError(f"no radio map for try {n}")
    write_run(study, name)


def toy_runs(tmp_path: Path, fail_times: int = 0) -> list[Run]:
    tries = str(tmp_path / "tries")
    return [
        Run("base-scratch-seed0", 0, "base", write_run, ("base-scratch-seed0",)),
        Run(
            "env1-base-seed0",
            0,
            "env1",
            write_run,
            ("env1-base-seed0", "base-scratch-seed0"),
            needs=("base-scratch-seed0",),
        ),
        Run("env2-scratch-seed1", 1, "env2", flaky_run, ("env2-scratch-seed1", tries, fail_times)),
    ]


def test_runs_come_home_after_their_parents_and_a_rerun_keeps_them(tmp_path):
    out = tmp_path / "study"
    run_all(out, toy_runs(tmp_path), LocalRunner(), progress=False)
    child = json.loads((out / "runs" / "env1-base-seed0" / "summary.json").read_text())
    assert child["parent"] == "base-scratch-seed0"  # its parent's outputs were there
    # the run worked in a scratch folder; its summary names the study's folder
    assert child["files"] == [str(out / "runs" / "env1-base-seed0")]
    assert not list(out.rglob("*.part"))
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    run_all(out, toy_runs(tmp_path), LocalRunner(), progress=False)  # nothing to do
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == stamps
    # a run whose outputs are gone runs again; the others are kept
    (out / "runs" / "env1-base-seed0" / "summary.json").unlink()
    run_all(out, toy_runs(tmp_path), LocalRunner(), progress=False)
    assert (out / "runs" / "env1-base-seed0" / "summary.json").is_file()
    base = out / "runs" / "base-scratch-seed0" / "summary.json"
    assert base.stat().st_mtime_ns == stamps[base]


def test_a_parent_is_not_trained_again_for_children_that_are_all_done(tmp_path):
    """A committed study keeps its runs' summaries, not its parents' models."""
    out = tmp_path / "study"
    run_all(out, toy_runs(tmp_path), LocalRunner(), progress=False)
    (out / "runs" / "base-scratch-seed0" / "model.safetensors").unlink()
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    run_all(out, toy_runs(tmp_path), LocalRunner(), progress=False)
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()} == stamps
    (out / "runs" / "env1-base-seed0" / "summary.json").unlink()  # a child to redo: it is
    run_all(out, toy_runs(tmp_path), LocalRunner(), progress=False)
    assert (out / "runs" / "base-scratch-seed0" / "model.safetensors").is_file()


def _check_failures(tmp_path: Path, runner, caplog) -> None:
    out = tmp_path / "study"
    caplog.set_level(logging.WARNING, logger="uavoran.studies.runner")
    # fails once: reported with its seed, city and error, retried, done
    run_all(out, toy_runs(tmp_path, fail_times=1), runner, progress=False)
    assert (out / "runs" / "env2-scratch-seed1" / "summary.json").is_file()
    [retry] = [r.getMessage() for r in caplog.records if r.name == "uavoran.studies.runner"]
    assert "env2-scratch-seed1 (seed 1, city env2) failed" in retry
    assert "ValueError: no radio map for try 1" in retry and "retrying it once" in retry
    # fails twice: given up, the other runs done, the study says which failed and why
    caplog.clear()
    (tmp_path / "tries").unlink()
    (out / "runs" / "env2-scratch-seed1" / "summary.json").unlink()
    (out / "runs" / "env1-base-seed0" / "summary.json").unlink()
    with pytest.raises(RunsFailed) as failed:
        run_all(out, toy_runs(tmp_path, fail_times=2), runner, progress=False)
    [failure] = failed.value.failures
    assert failure.run.seed == 1 and failure.run.city == "env2" and failure.attempts == 2
    text = "env2-scratch-seed1 (seed 1, city env2) failed after 2 tries: ValueError: no radio map"
    assert text + " for try 2" in str(failed.value) and "same command again" in str(failed.value)
    assert (tmp_path / "tries").read_text() == "2"  # retried once, no more
    assert (out / "runs" / "env1-base-seed0" / "summary.json").is_file()
    # the retry, then the failure
    assert len([r for r in caplog.records if r.name == "uavoran.studies.runner"]) == 2


def test_a_failed_task_is_reported_with_seed_city_and_error_and_retried_once(tmp_path, caplog):
    _check_failures(tmp_path, LocalRunner(), caplog)


def test_a_run_whose_parent_failed_fails_without_running(tmp_path):
    tries = str(tmp_path / "tries")
    runs = [
        Run("base-scratch-seed0", 0, "base", flaky_run, ("base-scratch-seed0", tries, 2)),
        Run("env1-base-seed0", 0, "env1", write_run, ("env1-base-seed0",), ("base-scratch-seed0",)),
    ]
    with pytest.raises(RunsFailed) as failed:
        run_all(tmp_path / "study", runs, LocalRunner(), progress=False)
    child = next(f for f in failed.value.failures if f.run.city == "env1")
    assert "the run it starts from failed: base-scratch-seed0" in child.error
    assert not (tmp_path / "study" / "runs" / "env1-base-seed0").exists()


# ------------------------------------------------------------------ on a real local Ray
@pytest.fixture(scope="module")
def local_ray():
    """A real local Ray with 2 CPUs for this module's tests (the runner uses it as it is)."""
    import sys

    ray = pytest.importorskip("ray")
    # the toy runs travel by value: Ray's workers cannot import a test module by name
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    ray.init(address="local", num_cpus=2, include_dashboard=False, logging_level=logging.WARNING)
    try:
        yield ray
    finally:
        ray.shutdown()


@pytest.mark.slow
def test_on_ray_a_failed_task_is_reported_and_retried_once(local_ray, tmp_path, caplog):
    _check_failures(tmp_path, RayRunner(), caplog)
    # the toy runs ran in Ray's worker processes, not here
    import os

    summary = json.loads((tmp_path / "study/runs/base-scratch-seed0/summary.json").read_text())
    assert summary["pid"] != os.getpid()


def _same_run(a: Path, b: Path) -> None:
    """Two runs of the same seed: the same evaluations, episodes and held-out scores (their
    clocks, energies and ids differ)."""
    sa, sb = (json.loads((p / "summary.json").read_text()) for p in (a, b))
    scores = ("episode", "success_rate", "optimality_gap")
    assert [[e[k] for k in scores] for e in sa["evaluations"]] == [
        [e[k] for k in scores] for e in sb["evaluations"]
    ]
    assert sa["gradient_updates"] == sb["gradient_updates"] and sa["episodes"] == sb["episodes"]
    cols = ("episode", "return", "steps", "reached", "outage_events", "cost")
    rows = []
    for p in (a, b):
        with open(p / "episodes.csv", newline="") as f:
            rows.append([[r[c] for c in cols] for r in csv.DictReader(f)])
    assert rows[0] == rows[1]
    assert (a / "heldout.json").read_text() == (b / "heldout.json").read_text()


@pytest.mark.slow
def test_a_study_on_ray_gives_the_same_runs_as_in_process(local_ray, tmp_path):
    from uavoran.studies.study import run_transfer_study

    kw = dict(cities=("env2",), arms=("scratch", "base"), budget=8, quick=True, progress=False)
    on_ray = run_transfer_study(1, tmp_path / "ray", runner=RayRunner(), **kw)
    here = run_transfer_study(1, tmp_path / "here", runner=LocalRunner(), **kw)
    for name in ("env2-scratch-seed0", "env2-base-seed0"):
        _same_run(tmp_path / "ray" / "runs" / name, tmp_path / "here" / "runs" / name)
    assert (
        on_ray["rows"][0]["jumpstart_optimality_gap"] == here["rows"][0]["jumpstart_optimality_gap"]
    )
    # the outputs came home: the summaries name the study's folder, not a task's scratch one
    summary = json.loads((tmp_path / "ray/runs/env2-base-seed0/summary.json").read_text())
    assert summary["files"]["model"] == str(tmp_path / "ray/runs/env2-base-seed0/model.safetensors")
