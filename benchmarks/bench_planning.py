"""Benchmark: the planning generalist zero-shot, and fine-tuned where the map is wrong.

1. **Zero-shot, exact map** (map error 0): the planning generalist in each city on 500
   held-out episodes (seed 4242), success and optimality gap with failures charged their
   cost-to-go; baseline on the same episodes, in the same process: the MLP generalist.
   Target: success >= 99 % and gap <= 10 % in env1, env2, munich, etoile, florence and
   san_francisco.
2. **Fine-tune, wrong map** (``--map-error-db``, default 6 dB at 50 m): per city and seed, the
   reward-only fine-tune (:mod:`uavoran.agent.finetune`) from the planning generalist, its
   episodes and training CPU seconds to convergence (success >= 95 %, gap <= 10 % against the
   planner on the true map), its lowest success, and its gap at the budget beside the planner
   on the given map's on the same evaluation set.

Prints JSON with the machine, the speed index (:mod:`uavoran.speed`) and the counts (episodes,
env steps) beside every time.

Run: ``python benchmarks/bench_planning.py [--model planning-generalist] [--episodes 500]
[--cities ...] [--finetune-cities env1,env2,munich,etoile] [--seeds 3] [--budget 200]
[--map-error-db 6]`` (``--seeds 0``: zero-shot only).
"""

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from uavoran.agent.config import TrainConfig, apply_spec
from uavoran.agent.evaluation import EvaluationSet
from uavoran.agent.finetune import FineTuneConfig, finetune
from uavoran.env.presets import training_env_config
from uavoran.jsonio import strict_json
from uavoran.model.generalist import load_model_ref
from uavoran.model.planning import PlanningPolicy
from uavoran.model.policy import GreedyPolicy
from uavoran.speed import speed_index

HELD_OUT_SEED = 4242
ALL_CITIES = "env1,env2,munich,etoile,florence,san_francisco"


def zero_shot(model_ref: str, baseline_ref: str, cities: list[str], episodes: int) -> dict:
    """Each city's zero-shot scores of the model and of the baseline on the same episodes."""
    model = load_model_ref(model_ref)
    policy = PlanningPolicy.of(model)
    base = load_model_ref(baseline_ref)
    base_env = apply_spec(TrainConfig.from_dict(base.config), base.spec).env
    rows = {}
    for city in cities:
        eval_set = EvaluationSet(training_env_config(city), episodes, HELD_OUT_SEED)
        start = time.process_time()
        flown, _ = eval_set.evaluate(policy)
        cpu_s = time.process_time() - start
        base_set = EvaluationSet(replace(base_env, scenario=city), episodes, HELD_OUT_SEED)
        mlp, _ = base_set.evaluate(GreedyPolicy(base).actions)
        rows[city] = {
            "success_rate": flown.success_rate,
            "optimality_gap": flown.optimality_gap,
            "optimality_gap_successful": flown.optimality_gap_successful,
            "gap_p10_p50_p90": flown.gap_p10_p50_p90,
            "mean_steps": flown.mean_steps,
            "mean_optimal_steps": flown.mean_optimal_steps,
            "mean_outage_events": flown.mean_outage_events,
            "mean_optimal_outage_events": flown.mean_optimal_outage_events,
            "evaluation_cpu_s": cpu_s,
            "meets_target": flown.success_rate >= 0.99 and flown.optimality_gap <= 0.10,
            "mlp_generalist": {
                "success_rate": mlp.success_rate,
                "optimality_gap": mlp.optimality_gap,
            },
        }
    return {"model_id": model.model_id, "baseline_id": base.model_id, "cities": rows}


def fine_tunes(model_ref: str, cities: list[str], seeds: int, budget: int, error_db: float) -> dict:
    """Per city and seed, the fine-tune's summary (its evaluations left out)."""
    model = load_model_ref(model_ref)
    rows: dict = {}
    for city in cities:
        env = replace(training_env_config(city), map_error_db=error_db)
        runs = []
        for seed in range(seeds):
            summary = finetune(model, env, FineTuneConfig(episodes=budget, seed=seed))
            summary.pop("config")
            runs.append(summary)
        rows[city] = runs
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="planning-generalist")
    parser.add_argument("--baseline", default="generalist")
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--cities", default=ALL_CITIES)
    parser.add_argument("--finetune-cities", default="env1,env2,munich,etoile")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--budget", type=int, default=200)
    parser.add_argument("--map-error-db", type=float, default=6.0)
    args = parser.parse_args()
    speed_before = speed_index()
    out = {
        "machine": machine(),
        "speed_index_updates_per_s": speed_before,
        "zero_shot": {
            "episodes": args.episodes,
            "seed": HELD_OUT_SEED,
            **zero_shot(args.model, args.baseline, args.cities.split(","), args.episodes),
        },
    }
    if args.seeds > 0:
        out["fine_tune"] = {
            "map_error_db": args.map_error_db,
            "budget_episodes": args.budget,
            "cities": fine_tunes(
                args.model,
                args.finetune_cities.split(","),
                args.seeds,
                args.budget,
                args.map_error_db,
            ),
        }
    out["speed_index_after_updates_per_s"] = speed_index()
    print(strict_json(out, indent=2))


if __name__ == "__main__":
    main()
