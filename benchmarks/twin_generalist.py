"""Why fine-tunes from the fused map do not get cheaper mission after mission: the planning
generalist, zero-shot, on the maps a twin sequence gives it.

One sequence of the twin study (a city, a seed: its map-error world), 30 missions planned on
the map fused from the flights before (:mod:`uavoran.studies.twin`'s protocol, the same
draws); then, on the study's 50-episode evaluation set, the gap against the oracle of

- the planner on the prediction, on the fused map after the last mission, and on the truth;
- the shipped generalist given the same three maps;
- the generalist given the prediction with the fused map's correction (or the truth's) as
  its residual reward (what a fine-tune learns: :mod:`uavoran.agent.finetune`), entering
  each node pays ``-outage_weight * (P_other - P_prediction)`` more.

Prints one JSON object. ``python benchmarks/twin_generalist.py [--city env1] [--seed 0]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from uavoran.agent.evaluation import EvaluationSet
from uavoran.env.map_observation import MapObserver
from uavoran.env.rasters import LatticeRaster
from uavoran.model.generalist import NAME, load_model_ref
from uavoran.model.planning import PlanningPolicy
from uavoran.model.residual import ResidualMaps
from uavoran.radio.radiomap import RadioMap
from uavoran.speed import speed_index
from uavoran.studies.twin import EVAL_SEED, TwinConfig, flown_missions, twin_world


def fused_after(city: str, seed: int, config: TwinConfig) -> tuple[EvaluationSet, RadioMap]:
    """The study's evaluation set of ``city`` for world ``seed`` and the map fused after its
    ``missions`` (the study's sequence, the same random draws)."""
    evaluation = twin_world(city, seed, config, observation="map")
    *_, last = flown_missions(evaluation, city, seed, config)
    return evaluation, last.fused.radio_map


def correction(evaluation: EvaluationSet, other: RadioMap, scale: float) -> ResidualMaps:
    """The residual reward that turns the prediction's outage into ``other``'s at every node
    of the rasters the evaluation set flies."""
    core = evaluation.core
    n = len(evaluation.starts)
    core.reset(
        np.random.default_rng(0),
        np.arange(n),
        evaluation.starts,
        evaluation.targets,
        evaluation.cities,
    )
    seen = MapObserver(core).observe()
    weight = evaluation.env_config.reward.outage_weight
    residuals = ResidualMaps()
    for key, (raster, _target) in zip(seen.raster_keys, seen.sources, strict=True):
        theirs = LatticeRaster.of(other, np.array(raster.origin_xy_m), raster.step_m)
        h, w = raster.shape
        b, a = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
        delta = theirs.outage.astype(np.float64) - raster.outage.astype(np.float64)
        nodes = np.stack([b.ravel(), a.ravel()], axis=1)
        residuals.learn(key, (h, w), nodes, (-scale * weight * delta).ravel().astype(np.float32))
    return residuals


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--city", default="env1")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    t0 = time.process_time()
    config = TwinConfig()
    evaluation, fused = fused_after(args.city, args.seed, config)
    truth = evaluation.core.true_maps[0]
    model = load_model_ref(NAME)
    network = PlanningPolicy.of(model).network
    figures: dict[str, float] = {}
    for name, given in (("prediction", None), ("fused", fused), ("truth", truth)):
        scored = EvaluationSet(
            evaluation.env_config,
            config.eval_episodes,
            EVAL_SEED,
            None if given is None else [given],
        )
        figures[f"planner_on_{name}"] = scored.given_map_baseline().optimality_gap
        figures[f"generalist_on_{name}"] = scored.evaluate(PlanningPolicy(network))[
            0
        ].optimality_gap
    for name, other in (("fused", fused), ("truth", truth)):
        residuals = correction(evaluation, other, model.planning_spec.reward_scale)
        policy = PlanningPolicy(network, residuals=residuals)
        figures[f"generalist_on_prediction_with_{name}_correction"] = evaluation.evaluate(policy)[
            0
        ].optimality_gap
    report = {
        "city": args.city,
        "seed": args.seed,
        "missions": config.missions,
        "eval_episodes": config.eval_episodes,
        "optimality_gap": figures,
        "cpu_s": time.process_time() - t0,
        "speed_index": speed_index(),
    }
    print(json.dumps(report, indent=1))


if __name__ == "__main__":
    main()
