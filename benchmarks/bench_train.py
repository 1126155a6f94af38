"""Benchmark: training from scratch on ``base`` within a time budget (issue target: converged,
i.e. greedy success >= 95 % and optimality gap <= 10 %, in at most 60 s on 2 CPU cores). The
budget is training time, the greedy evaluations every 100 episodes excluded (as in the
summary's ``convergence_time_s``); ``wall_s`` is the whole call, set-up and evaluations
included. The run evaluates in its background process as a user's run does
(``eval_in_background``; ``--set eval_in_background=false`` evaluates between training steps
instead). Prints JSON with the evaluations along the way.

Baseline in the same process: the straight-flight prior alone (the untrained network) and the
exact planner, on the same evaluation set.

Run: ``python benchmarks/bench_train.py [--budget-s 60] [--max-episodes N] [--torch-threads 1]
[--set FIELD=JSON ...] [--heldout-episodes N]``. ``--set`` overrides a config field for an
ablation, nested fields by dots, e.g. ``--set grid_levels=[] --set env.patch_spacings_m=[20,80]
--set stop_on_convergence=false`` (no position grid, coarser patches, trained to the episode
budget). The final-policy target (success >= 99 %, cost within 5 %) is checked
on held-out episodes: ``--budget-s 0 --max-episodes 15000 --set stop_on_convergence=false --set
keep_best=true --heldout-episodes 1000``.
"""

import argparse
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from uavoran.agent.config import model_spec
from uavoran.agent.evaluation import EvaluationSet
from uavoran.agent.trainer import train
from uavoran.agent.transfer import default_config
from uavoran.jsonio import strict_json
from uavoran.model.network import build_network
from uavoran.model.policy import GreedyPolicy

HELDOUT_SEED = 777
"""Seed of the held-out episodes (the evaluation set's is ``RunConfig.eval_seed``)."""


def main() -> dict:
    parser = argparse.ArgumentParser()
    parser.add_argument("--budget-s", type=float, default=60.0)
    parser.add_argument("--max-episodes", type=int, default=100_000)
    parser.add_argument("--scenario", default="base")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--torch-threads", type=int, default=1)
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=JSON")
    parser.add_argument(
        "--heldout-episodes",
        type=int,
        default=0,
        help="also score the final model on this many held-out episodes (seed "
        f"{HELDOUT_SEED}, none of them in the evaluation set the run was scored on)",
    )
    args = parser.parse_args()
    config = default_config(
        args.scenario,
        seed=args.seed,
        max_time_s=args.budget_s,
        max_episodes=args.max_episodes,
        torch_threads=args.torch_threads,
    )
    config = config.with_settings(args.set)
    eval_set = EvaluationSet(config.env, config.run.eval_episodes, config.run.eval_seed)
    net = build_network(model_spec(config, eval_set.core.obs_dim, 4))
    prior, _ = eval_set.evaluate(lambda o: net(torch.as_tensor(o)).argmax(1).numpy())
    start_s = time.perf_counter()
    result = train(config, progress=False)
    wall_s = time.perf_counter() - start_s
    s = result.summary
    heldout = None
    if args.heldout_episodes:
        held = EvaluationSet(config.env, args.heldout_episodes, HELDOUT_SEED)
        heldout = held.evaluate(GreedyPolicy(result.model))[0].to_dict()
    return {
        "benchmark": "train_from_scratch",
        "scenario": args.scenario,
        "budget_s": args.budget_s,
        "torch_threads": args.torch_threads,
        "overrides": args.set,
        "converged": s["converged"],
        "convergence_time_s": s["convergence_time_s"],
        "wall_s": wall_s,
        "convergence_episode": s["convergence_episode"],
        "episodes_to_gap": s["episodes_to_gap"],
        "final": {
            k: s[k]
            for k in (
                "success_rate",
                "optimality_gap",
                "episodes",
                "train_time_s",
                "gradient_updates",
                "energy_wh",
                "energy_method",
            )
        },
        "model_episode": s["model_episode"],
        "heldout": heldout,
        "evaluations": [e.to_dict() for e in result.evaluations],
        "baseline_prior_only": prior.to_dict(),
        "machine": machine(),
    }


if __name__ == "__main__":
    print(strict_json(main(), indent=2))
