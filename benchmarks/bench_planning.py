"""Benchmark: the planning generalist zero-shot on the exact map.

In each city the planning generalist flies 500 held-out episodes (seed 4242) with map error 0:
success and optimality gap with failures charged their cost-to-go, the mean steps and outage
events beside the planner's; baselines on the same episodes, in the same process: the MLP
generalist, and the planning network untrained (its initial rates, which have the training
reward's form: what the architecture gives before any learning). Target: success >= 99 % and
gap <= 10 % in env1, env2, munich, etoile, florence and san_francisco. (Fine-tunes where the
map is wrong are the transfer study's: ``uavoran experiment transfer``.)

Prints JSON with the machine, the speed index (:mod:`uavoran.speed`) before and after, and the
evaluation CPU seconds beside the episodes.

Run: ``python benchmarks/bench_planning.py [--model generalist] [--baseline mlp-generalist]
[--episodes 500] [--cities env1,env2,munich,etoile,florence,san_francisco]``.
"""

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import torch
from _machine import machine

from uavoran.agent.config import TrainConfig, apply_spec
from uavoran.agent.evaluation import EvaluationSet
from uavoran.env.presets import training_env_config
from uavoran.jsonio import strict_json
from uavoran.model.generalist import load_model_ref
from uavoran.model.planning import PlanningPolicy, PlanningQNetwork
from uavoran.model.policy import GreedyPolicy
from uavoran.speed import speed_index

HELD_OUT_SEED = 4242
ALL_CITIES = "env1,env2,munich,etoile,florence,san_francisco"


def zero_shot(model_ref: str, baseline_ref: str, cities: list[str], episodes: int) -> dict:
    """Each city's zero-shot scores of the model and of the baseline on the same episodes."""
    model = load_model_ref(model_ref)
    policy = PlanningPolicy.of(model)
    torch.manual_seed(0)
    untrained = PlanningPolicy(PlanningQNetwork(model.spec.network))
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
        prior, _ = eval_set.evaluate(untrained)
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
            "untrained_planning_network": {
                "success_rate": prior.success_rate,
                "optimality_gap": prior.optimality_gap,
            },
        }
    return {"model_id": model.model_id, "baseline_id": base.model_id, "cities": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="generalist")
    parser.add_argument("--baseline", default="mlp-generalist")
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--cities", default=ALL_CITIES)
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
    out["speed_index_after_updates_per_s"] = speed_index()
    print(strict_json(out, indent=2))


if __name__ == "__main__":
    main()
