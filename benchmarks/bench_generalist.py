"""Benchmark: the shipped generalist flying cities it never trained in (zero-shot).

Target: greedy success >= 95 % and optimality gap <= 25 % on 500 held-out episodes (seed 777)
in each held-out city. Baseline on the same episodes, in the same process: the straight-flight
prior alone (the untrained network of the same form). Prints JSON, with the machine's speed
index (:mod:`uavoran.speed`) and the generalist's own training cost.

Run: ``python benchmarks/bench_generalist.py [--model generalist] [--episodes 500]
[--cities env1,env2,munich,etoile,florence,san_francisco]``.
"""

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from uavoran.agent.config import TrainConfig, apply_spec
from uavoran.agent.evaluation import EvaluationSet
from uavoran.jsonio import strict_json
from uavoran.model.generalist import load_model_ref
from uavoran.model.network import build_network
from uavoran.model.policy import GreedyPolicy
from uavoran.model.spec import ModelSpec
from uavoran.speed import speed_index

HELD_OUT_SEED = 777


def prior_policy(spec: ModelSpec):
    """The untrained network of the same form: the straight-flight prior alone."""
    network = build_network(spec).eval()

    def act(obs):
        with torch.inference_mode():
            return network(torch.from_numpy(obs)).argmax(dim=1).numpy()

    return act


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="generalist")
    parser.add_argument("--episodes", type=int, default=500)
    parser.add_argument("--cities", default="env1,env2,munich,etoile,florence,san_francisco")
    args = parser.parse_args()
    model = load_model_ref(args.model)
    config = apply_spec(TrainConfig.from_dict(model.config), model.spec)
    policy = GreedyPolicy(model)
    rows = {}
    for city in args.cities.split(","):
        start = time.perf_counter()
        eval_set = EvaluationSet(replace(config.env, scenario=city), args.episodes, HELD_OUT_SEED)
        flown, _ = eval_set.evaluate(policy)
        prior, _ = eval_set.evaluate(prior_policy(model.spec))
        rows[city] = {
            "success_rate": flown.success_rate,
            "optimality_gap": flown.optimality_gap,
            "gap_p10_p50_p90": flown.gap_p10_p50_p90,
            "mean_steps": flown.mean_steps,
            "mean_outage_events": flown.mean_outage_events,
            "mean_optimal_steps": flown.mean_optimal_steps,
            "mean_optimal_outage_events": flown.mean_optimal_outage_events,
            "prior_success_rate": prior.success_rate,
            "prior_optimality_gap": prior.optimality_gap,
            "gap_vs_prior": flown.optimality_gap / prior.optimality_gap,
            "meets_target": flown.success_rate >= 0.95 and flown.optimality_gap <= 0.25,
            "wall_s": time.perf_counter() - start,
        }
    m = model.metrics
    print(
        strict_json(
            {
                "machine": machine(),
                "speed_index_updates_per_s": speed_index(),
                "model_id": model.model_id,
                "pretraining": {
                    "episodes": m.get("episodes"),
                    "gradient_updates": m.get("gradient_updates"),
                    "train_time_s": m.get("train_time_s"),
                    "energy_wh": m.get("total_energy_wh"),
                    "energy_method": m.get("energy_method"),
                },
                "episodes": args.episodes,
                "seed": HELD_OUT_SEED,
                "cities": rows,
            },
            indent=2,
        )
    )


if __name__ == "__main__":
    main()
