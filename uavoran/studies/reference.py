"""What training *from scratch in the same city* needed to reach the quality a fine-tune
reached: the only baseline a fine-tune's episodes, time and energy may be set beside.

A fine-tune is never compared with its parent's training: that ran in another city, for a
budget fixed in advance, to a quality nobody matched. The reference instead ships with the
package, ``data/scratch_reference.json`` (built by ``scripts/scratch_reference.py`` from the
from-scratch runs of ``uavoran experiment transfer``, ``<out>/runs/<city>-scratch-seed<k>``).
It holds the map error the runs flew (``map_error``: a fine-tune is compared with them only
if it flew the same, the same world) and maps each city to its runs: seed, budget, the command
that measured them and the evaluation curve (at each evaluation: episode, training CPU seconds
and energy so far, greedy success rate and optimality gap on the city's fixed evaluation set).

For the gap ``g`` a fine-tune reached, a run's event is its first evaluation with success
>= 95 % and a gap <= ``g``: the episodes, time and energy it had trained by then. A run that
never got there is censored at its totals, never dropped. The figures are Kaplan-Meier
medians over the seeds (:func:`uavoran.studies.survival.km_median`, as in the study's table):
None where fewer than half of the ``n`` seeds got there; ``reached`` counts those that did.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from uavoran.agent.config import RunConfig
from uavoran.agent.convergence import first_within
from uavoran.agent.record import Evaluation
from uavoran.studies.survival import km_median

REFERENCE_FILE = Path(__file__).resolve().parent / "data" / "scratch_reference.json"
"""The shipped reference."""
SUCCESS_THRESHOLD = RunConfig.success_threshold
"""Matched quality needs greedy success >= this (95 %), as convergence does."""
FIGURES = ("episodes", "train_cpu_s", "energy_wh")
"""What a run spends, in the order it is shown."""
EVALUATION_FIELD = {"episodes": "episode"}
"""The :class:`~uavoran.agent.convergence.Evaluation` field of a figure named otherwise."""


def reference_label(city: str, n: int) -> str:
    """How a reference is labelled wherever it is shown."""
    seeds = "seed" if n == 1 else "seeds"
    return f"from scratch in {city}, to the same gap (reference, {n} {seeds}, median)"


def no_reference_line(city: str) -> str:
    """What is shown where there is no reference at the fine-tune's quality."""
    return f"no from-scratch reference at this quality in {city}"


EXACT_MAP = {"db": 0.0, "corr_m": 50.0, "seed": 0}
"""The map error of a reference or a fine-tune that records none: the exact map."""


def describe_map_error(error: Mapping[str, Any]) -> str:
    """A map error in words (``MapError.to_dict()`` form)."""
    if not error.get("db"):
        return "the exact map"
    return f"a {error['db']:g} dB map error at {error['corr_m']:g} m (seed {error['seed']})"


def finetune_figures(
    model_id: str, scenario: str, metrics: Mapping[str, Any], config: Mapping[str, Any]
) -> dict[str, Any]:
    """What a fine-tuned model's run spent and reached, from its stored metrics and config:
    a planning model's fine-tune (:mod:`uavoran.agent.finetune`, scored by its last
    evaluation) or a flat model's training (its best snapshot's evaluation); ``map_error`` the
    world it flew."""
    m = metrics
    if "final_optimality_gap" in m:  # a planning model's fine-tune
        success, gap, error = m["final_success_rate"], m["final_optimality_gap"], m["map_error"]
    else:
        env = config.get("env") or {}
        success, gap = m.get("success_rate"), m.get("optimality_gap")
        error = {
            "db": float(env.get("map_error_db") or 0.0),
            "corr_m": float(env.get("map_error_corr_m") or EXACT_MAP["corr_m"]),
            "seed": int(env.get("map_error_seed") or 0),
        }
    return {
        "model_id": model_id,
        "scenario": scenario,
        "episodes": m.get("episodes"),
        "train_cpu_s": m.get("train_cpu_s"),
        "energy_wh": m.get("total_energy_wh"),
        "energy_method": m.get("energy_method"),
        "energy_measured": m.get("energy_measured"),
        "success_rate": success,
        "optimality_gap": gap,
        "map_error": dict(error),
    }


def load_reference(path: str | Path | None = None) -> dict[str, Any]:
    """The reference file (default the shipped one); an absent file is an empty reference."""
    file = Path(path) if path is not None else REFERENCE_FILE
    if not file.is_file():
        return {"cities": {}}
    return json.loads(file.read_text())


def _gap(value: Any) -> float:
    """A stored gap: null (no episode reached the target) is an infinite gap."""
    return math.inf if value is None else float(value)


def scratch_reference(
    city: str,
    gap: float,
    *,
    success_threshold: float = SUCCESS_THRESHOLD,
    path: str | Path | None = None,
) -> dict[str, Any] | None:
    """The from-scratch runs of ``city`` to a gap <= ``gap`` at success >=
    ``success_threshold``: Kaplan-Meier medians of their episodes, training time [s] and
    energy [Wh] (None where under half of them got there), with ``n`` (seeds), ``reached``
    (how many got there), the seeds, budgets, commands, energy methods and whether every
    run's energy was measured (not estimated); None if the reference has no run of
    ``city``.

    Raises:
        ValueError: ``gap`` is not a finite number >= 0 (there is no quality to match).
    """
    if not math.isfinite(gap) or gap < 0:
        raise ValueError(f"a matched quality needs a finite gap >= 0, not {gap}")
    runs = load_reference(path).get("cities", {}).get(city) or []
    if not runs:
        return None
    times: dict[str, list[float]] = {k: [] for k in FIGURES}
    observed: list[bool] = []
    for run in runs:
        evaluations = [
            Evaluation(**{**e, "optimality_gap": _gap(e["optimality_gap"])})
            for e in run["evaluations"]
        ]
        first = first_within(evaluations, success_threshold, gap)
        observed.append(first is not None)
        for key in FIGURES:
            # censored at the run's totals (episodes: its budget) where it never got there
            at = getattr(first, EVALUATION_FIELD.get(key, key)) if first else run[key]
            times[key].append(float(at))
    medians = {k: km_median(np.array(v), np.array(observed)) for k, v in times.items()}
    if medians["episodes"] is not None:
        medians["episodes"] = int(medians["episodes"])
    return {
        "city": city,
        "gap": gap,
        "success_threshold": success_threshold,
        "n": len(runs),
        "reached": int(sum(observed)),
        **medians,
        "seeds": [int(r["seed"]) for r in runs],
        "budget_episodes": [int(r["episodes"]) for r in runs],
        "commands": sorted({r["command"] for r in runs}),
        "energy_methods": sorted({r["energy_method"] for r in runs if r.get("energy_method")}),
        "energy_measured": all(bool(r.get("energy_measured")) for r in runs),
        "label": reference_label(city, len(runs)),
    }


def _ratio(a: Any, b: Any) -> float | None:
    if a is None or b is None or not b:
        return None
    r = float(a) / float(b)
    return r if math.isfinite(r) else None


def compare_with_scratch(
    finetune: Mapping[str, Any],
    *,
    success_threshold: float = SUCCESS_THRESHOLD,
    path: str | Path | None = None,
) -> dict[str, Any]:
    """A fine-tune beside the from-scratch reference in its own city at the quality it
    reached.

    Args:
        finetune: the fine-tune's ``scenario``, ``episodes``, ``train_cpu_s``,
            ``energy_wh``, ``success_rate``, ``optimality_gap`` (None: unknown or infinite)
            and ``map_error`` (:func:`finetune_figures`; absent: the exact map); other keys
            are kept as they are.
        success_threshold: the success its quality needs.
        path: the reference file (default the shipped one).

    Returns:
        ``finetune``; ``reference`` (:func:`scratch_reference`, or None); ``ratio``
        (fine-tune / reference per figure, None where a median is missing or zero);
        ``label`` (the reference's, or None); ``note`` (:func:`no_reference_line` where
        there is no reference, else None) and ``reason`` (why not). Strict JSON: no NaN or
        infinity.
    """
    city = str(finetune["scenario"])
    success, gap = finetune.get("success_rate"), finetune.get("optimality_gap")
    out: dict[str, Any] = {
        "finetune": dict(finetune),
        "reference": None,
        "ratio": None,
        "label": None,
        "note": no_reference_line(city),
        "reason": None,
    }
    if gap is None or not math.isfinite(gap) or success is None:
        out["finetune"]["optimality_gap"] = None
        out["reason"] = "the fine-tune's success rate or optimality gap is unknown"
        return out
    if success < success_threshold:
        out["reason"] = (
            f"the fine-tune's success {100 * success:.0f} % is under "
            f"{100 * success_threshold:.0f} %: no quality to match"
        )
        return out
    flown = {**EXACT_MAP, **(finetune.get("map_error") or {})}
    measured = {**EXACT_MAP, **(load_reference(path).get("map_error") or {})}
    if flown != measured:
        out["reason"] = (
            f"the reference was measured on {describe_map_error(measured)}, the fine-tune "
            f"flew {describe_map_error(flown)}: not the same work"
        )
        return out
    reference = scratch_reference(city, gap, success_threshold=success_threshold, path=path)
    if reference is None:
        out["reason"] = f"the reference has no from-scratch run in {city}"
        return out
    out |= {
        "reference": reference,
        "ratio": {k: _ratio(finetune.get(k), reference[k]) for k in FIGURES},
        "label": reference["label"],
        "note": None,
    }
    return out
