"""Benchmark: the wall time of a small study, every run a Ray task, against the same study on
the spawn-process pool it replaced (the overhead of Ray: its start, the runs' files sent out
and brought home).

The study: ``uavoran experiment transfer --quick --seeds 2 --cities env1 --arms
scratch,mlp-generalist --jobs 2`` (4 runs, 2 at a time), run as its own process from the command
line, so the wall time holds everything a user waits for: imports, the local Ray's start and
stop (or the pool's), the runs, the report. ``--address HOST:PORT`` runs it on an existing
cluster instead. The machine speed index (:func:`uavoran.speed.speed_index`) is measured just
before and just after, on this shared machine, where the load of others moves times by 2-3x.

``--repo DIR`` runs the study from another checkout of the project (its code on the path, this
project's virtual environment), e.g. the pool before Ray came:
``git worktree add /tmp/before e2872f8 && python benchmarks/bench_study.py --repo /tmp/before``.

Run: ``python benchmarks/bench_study.py [--repo DIR] [--address HOST:PORT] [--out DIR]``.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from uavoran.jsonio import strict_json
from uavoran.speed import speed_index

STUDY = ["--quick", "--seeds", "2", "--cities", "env1", "--arms", "scratch,mlp-generalist"]


def main() -> dict:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repo", default=str(Path(__file__).resolve().parents[1]))
    parser.add_argument("--address", help="an existing Ray cluster (default: a local Ray)")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", help="the study's folder (default: a fresh temporary one)")
    args = parser.parse_args()
    repo = Path(args.repo).resolve()
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="bench-study-"))
    shutil.rmtree(out, ignore_errors=True)
    cli = "import sys; from services.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", cli, "experiment", "transfer", *STUDY]
    argv += ["--jobs", str(args.jobs), "--out", str(out), "--json"]
    if args.address:
        argv += ["--address", args.address]
    env = dict(os.environ, PYTHONPATH=str(repo))
    before = speed_index()
    start = time.perf_counter()
    done = subprocess.run(argv, cwd=repo, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = speed_index()
    if done.returncode != 0:
        raise SystemExit(f"the study failed ({done.returncode}):\n{done.stderr[-4000:]}")
    runs = sorted(out.glob("runs/*/summary.json"))
    report = {
        "benchmark": "study_wall_time",
        "study": "experiment transfer " + " ".join(STUDY) + f" --jobs {args.jobs}",
        "repo": str(repo),
        "commit": subprocess.run(
            ["git", "-C", str(repo), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
        ).stdout.strip(),
        "address": args.address,
        "runs": len(runs),
        "wall_s": wall,
        "train_time_s_per_run": [json.loads(p.read_text())["train_time_s"] for p in runs],
        "speed_index_before": before,
        "speed_index_after": after,
        "out": str(out),
        "machine": machine(),
    }
    print(strict_json(report, indent=2))
    return report


if __name__ == "__main__":
    main()
