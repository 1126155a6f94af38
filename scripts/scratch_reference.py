"""(Re)build ``uavoran/studies/data/scratch_reference.json``, the from-scratch reference a
fine-tune is compared with (:mod:`uavoran.studies.reference`), from a study's runs:

    .venv/bin/python scripts/scratch_reference.py docs/results/transfer/map-error-6db \\
        --command "uavoran experiment transfer --seeds 10 --arms scratch --out DIR"

It reads ``<folder>/runs/<city>-scratch-seed<k>/`` (the ``scratch`` arm of ``uavoran
experiment transfer``), only those with both ``summary.json`` and ``heldout.json`` (a run
still being written has neither yet), and keeps per run its seed, budget, totals, held-out
score, energy method, the command given, and its evaluation curve; and the map error the
study flew (its ``summary.json``'s, else the exact map). A city without such a run is left
out. The file is strict JSON: a gap of infinity (no episode reached the target) is ``null``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "uavoran" / "studies" / "data" / "scratch_reference.json"
RUN_NAME = re.compile(r"^(?P<city>.+)-scratch-seed(?P<seed>\d+)$")
EVALUATION_KEYS = (
    "episode",
    "train_time_s",
    "train_cpu_s",
    "energy_wh",
    "success_rate",
    "optimality_gap",
)


def _num(value: Any) -> float | int | None:
    """A number as stored: 6 significant digits, None where not finite or absent."""
    if value is None or isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    value = float(value)
    return float(f"{value:.6g}") if math.isfinite(value) else None


def run_entry(path: Path, command: str) -> tuple[str, dict[str, Any]] | None:
    """The city and reference entry of one run folder, or None if it is not a finished
    from-scratch run of the default learner."""
    match = RUN_NAME.match(path.name)
    if not match or match["city"].endswith("-paper"):  # paper-scratch: another learner
        return None
    if not ((path / "summary.json").is_file() and (path / "heldout.json").is_file()):
        return None
    summary = json.loads((path / "summary.json").read_text())
    held_out = json.loads((path / "heldout.json").read_text())
    city = match["city"]
    if summary.get("scenario") != city or summary.get("parent") is not None:
        return None
    return city, {
        "seed": int(summary["seed"]),
        "command": command,
        "run": path.name,
        "model_id": summary.get("model_id"),
        "episodes": int(summary["episodes"]),
        "train_time_s": _num(summary["train_time_s"]),
        "train_cpu_s": _num(summary["train_cpu_s"]),
        "energy_wh": _num(summary["energy_wh"]),
        "energy_method": summary.get("energy_method"),
        "energy_measured": summary.get("energy_measured"),
        "success_threshold": _num(summary.get("success_threshold")),
        "held_out": {
            "episodes": held_out.get("episodes"),
            "success_rate": _num(held_out.get("success_rate")),
            "optimality_gap": _num(held_out.get("optimality_gap")),
        },
        "evaluations": [{k: _num(e[k]) for k in EVALUATION_KEYS} for e in summary["evaluations"]],
    }


def build(folder: Path, command: str) -> dict[str, Any]:
    """The reference of every finished from-scratch run under ``folder/runs``."""
    cities: dict[str, list[dict[str, Any]]] = {}
    for path in sorted((folder / "runs").iterdir()) if (folder / "runs").is_dir() else []:
        entry = run_entry(path, command) if path.is_dir() else None
        if entry is not None:
            cities.setdefault(entry[0], []).append(entry[1])
    study = folder / "summary.json"
    settings = json.loads(study.read_text()).get("map_error", {}) if study.is_file() else {}
    map_error = {
        "db": float(settings.get("map_error_db") or 0.0),
        "corr_m": float(settings.get("map_error_corr_m") or 50.0),
        "seed": int(settings.get("map_error_seed") or 0),
    }
    return {
        "map_error": map_error,
        "about": (
            "From-scratch runs (the default learner) per city, each scored on the city's fixed "
            "evaluation set during training, on the map error given (map_error); built by "
            "scripts/scratch_reference.py. A fine-tune is compared only with these runs of its "
            "own city and map error, at the gap it reached (uavoran.studies.reference). "
            "Training CPU time and energy were measured on the machine that ran the command; "
            "episodes do not depend on it."
        ),
        "cities": {c: sorted(runs, key=lambda r: r["seed"]) for c, runs in sorted(cities.items())},
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", type=Path, help="a study's output folder (with runs/)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="the JSON to write")
    parser.add_argument(
        "--command",
        help="the command that ran the study (default: the folder, arguments not recorded)",
    )
    args = parser.parse_args(argv)
    command = args.command or (
        f"uavoran experiment transfer --out {args.folder} (other arguments not recorded)"
    )
    reference = build(args.folder, command)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(reference, indent=1, allow_nan=False) + "\n")
    for city, runs in reference["cities"].items():
        print(f"{city}: seeds {[r['seed'] for r in runs]}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
