"""The from-scratch reference a fine-tune is compared with: same city and map error, the gap
it reached (success >= 95 %), Kaplan-Meier medians over the seeds, censored runs counted."""

import json
import math

import pytest

from uavoran.studies.reference import (
    REFERENCE_FILE,
    compare_with_scratch,
    finetune_figures,
    load_reference,
    scratch_reference,
)


def _evaluation(episode: int, success: float, gap: float | None) -> dict:
    # time and energy grow with the episodes: 0.1 CPU-s and 1 mWh each
    return {
        "episode": episode,
        "train_time_s": episode / 8,
        "train_cpu_s": episode / 10,
        "energy_wh": episode / 1000,
        "success_rate": success,
        "optimality_gap": gap,  # null: no episode reached the target
    }


def _run(seed: int, evaluations: list[dict]) -> dict:
    return {
        "seed": seed,
        "command": "uavoran experiment transfer --seeds 3 --arms scratch --out study",
        "episodes": 300,
        "train_time_s": 37.5,
        "train_cpu_s": 30.0,
        "energy_wh": 0.3,
        "energy_method": "estimate: cpu time",
        "energy_measured": False,
        "evaluations": evaluations,
    }


@pytest.fixture
def reference(tmp_path):
    runs = [
        # gap <= 0.3 at episode 200 (episode 100 misses the target: gap null)
        _run(
            0,
            [_evaluation(0, 1.0, 0.9), _evaluation(100, 0.5, None), _evaluation(200, 1.0, 0.3)]
            + [_evaluation(300, 1.0, 0.12)],
        ),
        # at episode 100
        _run(
            1, [_evaluation(0, 1.0, 0.8), _evaluation(100, 1.0, 0.28), _evaluation(200, 0.96, 0.2)]
        ),
        # never at success >= 95 % below 0.9: censored at its budget, 300
        _run(
            2, [_evaluation(0, 1.0, 0.9), _evaluation(100, 0.9, 0.1), _evaluation(200, 0.2, None)]
        ),
    ]
    path = tmp_path / "scratch_reference.json"
    world = {"db": 6.0, "corr_m": 50.0, "seed": 0}
    path.write_text(
        json.dumps({"map_error": world, "about": "hand-made", "cities": {"testville": runs}})
    )
    return path


def test_medians_to_the_gap_count_the_censored_seeds(reference) -> None:
    r = scratch_reference("testville", 0.3, path=reference)
    # events at 100 and 200, one censored at 300: survival 2/3, then 1/3 at 200
    assert (r["n"], r["reached"]) == (3, 2)
    assert r["episodes"] == 200 and r["train_cpu_s"] == 20.0 and r["energy_wh"] == 0.2
    assert r["seeds"] == [0, 1, 2] and r["budget_episodes"] == [300, 300, 300]
    assert r["commands"] == ["uavoran experiment transfer --seeds 3 --arms scratch --out study"]
    assert r["energy_measured"] is False
    assert r["label"] == "from scratch in testville, to the same gap (reference, 3 seeds, median)"


def test_success_under_95_percent_does_not_count(reference) -> None:
    # seed 2's gap of 0.1 came at 90 % success: no seed got to 0.1, no median
    r = scratch_reference("testville", 0.1, path=reference)
    assert (r["reached"], r["episodes"], r["train_cpu_s"], r["energy_wh"]) == (0, None, None, None)
    # a loose gap: every seed is there before any training
    assert scratch_reference("testville", 0.95, path=reference)["episodes"] == 0


def test_another_city_has_no_reference(reference, tmp_path) -> None:
    assert scratch_reference("munich", 0.3, path=reference) is None
    assert scratch_reference("testville", 0.3, path=tmp_path / "absent.json") is None
    with pytest.raises(ValueError):
        scratch_reference("testville", math.inf, path=reference)


def _finetune(**changes) -> dict:
    figures = {
        "model_id": "testville-ft",
        "scenario": "testville",
        "episodes": 50,
        "train_cpu_s": 10.0,
        "energy_wh": 0.05,
        "success_rate": 1.0,
        "optimality_gap": 0.3,
        "map_error": {"db": 6.0, "corr_m": 50.0, "seed": 0},
    }
    return figures | changes


def test_a_fine_tune_beside_its_city_at_its_gap(reference) -> None:
    c = compare_with_scratch(_finetune(), path=reference)
    assert c["label"] == c["reference"]["label"] and c["note"] is None
    assert c["ratio"] == {"episodes": 0.25, "train_cpu_s": 0.5, "energy_wh": 0.25}
    assert c["finetune"]["episodes"] == 50
    json.dumps(c, allow_nan=False)


@pytest.mark.parametrize(
    "changes",
    [
        {"scenario": "elsewhere"},  # never another city's runs
        {"success_rate": 0.8},  # no quality to match
        {"optimality_gap": None},
        {"optimality_gap": math.inf},
        {"map_error": {"db": 0.0, "corr_m": 50.0, "seed": 0}},  # another world
        {"map_error": {"db": 6.0, "corr_m": 50.0, "seed": 1}},
    ],
)
def test_no_reference_is_a_line_not_a_figure(reference, changes) -> None:
    c = compare_with_scratch(_finetune(**changes), path=reference)
    city = changes.get("scenario", "testville")
    assert c["note"] == f"no from-scratch reference at this quality in {city}" and c["reason"]
    assert c["reference"] is None and c["ratio"] is None and c["label"] is None
    json.dumps(c, allow_nan=False)  # an infinite gap is null


def test_a_median_not_reached_has_no_ratio(reference) -> None:
    c = compare_with_scratch(_finetune(optimality_gap=0.1), path=reference)
    assert c["reference"]["reached"] == 0 and c["label"] is not None
    assert c["ratio"] == {"episodes": None, "train_cpu_s": None, "energy_wh": None}


def test_the_shipped_reference_is_strict_json_of_from_scratch_runs() -> None:
    def refuse(constant: str) -> None:
        raise AssertionError(f"{constant} in {REFERENCE_FILE}")

    json.loads(REFERENCE_FILE.read_text(), parse_constant=refuse)
    for city, runs in load_reference()["cities"].items():
        assert runs, city
        for run in runs:
            assert {"seed", "command", "episodes", "train_cpu_s", "energy_wh"} <= set(run)
            assert run["evaluations"], (city, run["seed"])


def test_the_figures_of_either_kind_of_fine_tune_name_the_world_it_flew() -> None:
    planning = {
        "episodes": 48,
        "train_cpu_s": 2.5,
        "total_energy_wh": 0.01,
        "final_success_rate": 1.0,
        "final_optimality_gap": 0.04,
        "initial_optimality_gap": 0.2,
        "map_error": {"db": 6.0, "corr_m": 50.0, "seed": 3},
    }
    f = finetune_figures("m", "munich", planning, {})
    assert (f["success_rate"], f["optimality_gap"], f["train_cpu_s"]) == (1.0, 0.04, 2.5)
    assert f["map_error"] == {"db": 6.0, "corr_m": 50.0, "seed": 3}
    flat = {"episodes": 400, "train_cpu_s": 9.0, "success_rate": 0.97, "optimality_gap": 0.2}
    f = finetune_figures("m", "munich", flat, {"env": {"map_error_db": None}})
    assert f["optimality_gap"] == 0.2 and f["map_error"] == {"db": 0.0, "corr_m": 50.0, "seed": 0}
