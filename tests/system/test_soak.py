"""A short fault soak (``benchmarks/bench_soak.py``'s ``run_soak``): 3 UAVs flying missions
back to back at 20 Hz for about 30 s while the SDL, the xApp, the rApp or a UAV agent are
SIGKILLed and restarted, the Zenoh router is closed, or the whole system is stopped and started
again, at seeded random times; on SQLite and, with
UAVORAN_TEST_POSTGRES_URL set, on a fresh PostgreSQL schema (the server itself is not
restarted here: other tests may share it). Every mission settles, is stored with its result,
loses no telemetry sample and stores none twice; every uploaded model has a stored parent and
was announced; the rApp and the SDL agree. Nothing about time is asserted."""

from __future__ import annotations

import json

import pytest

from benchmarks.bench_soak import SoakConfig, run_soak

UAVS = 3
MINUTES = 0.5


@pytest.mark.slow
def test_missions_survive_parts_dying_at_random(database_url: str, tmp_path) -> None:
    config = SoakConfig(
        uavs=UAVS,
        minutes=MINUTES,
        seed=0,
        database_url=database_url,
        finetune_every=3,
        fault_gap_s=(4.0, 12.0),
        down_s=(1.0, 6.0),
        settle_timeout_s=120.0,
        step_interval_ms=50,
        log_path=tmp_path / "soak.log",
    )
    report = run_soak(config, data_dir=tmp_path / "data")
    summary = {k: v for k, v in report.items() if k not in ("log_errors", "fault_log")}
    print(json.dumps(summary, indent=2))
    context = json.dumps(
        {k: report[k] for k in ("checks", "missions", "sdl", "disagreements", "crashes")},
        indent=1,
    )
    missions, telemetry, models = report["missions"], report["telemetry"], report["models"]
    assert sum(report["faults"].values()) >= 1, context
    assert report["checks"]["missions_flown"], context
    assert missions["stuck"] == [], context
    assert missions["failed_without_reason"] == [], context
    assert report["sdl"]["missions_missing"] == [] and report["sdl"]["results_missing"] == []
    assert report["sdl"]["stored_more_than_once"] == []
    assert telemetry["lost"] == 0 and telemetry["duplicated"] == 0, context
    assert telemetry["stored"] == telemetry["sent"] > 0
    assert models["uploaded"] == models["with_parent"], context
    assert models["named_by_results_not_stored"] == models["training_runs_missing"] == []
    assert models["unannounced"] == [], context
    assert telemetry["steps_missing_in_missions_without_result"] == {}, context
    assert report["disagreements"] == [], context
    assert report["crashes"] == [], context
    assert report["ok"], context
