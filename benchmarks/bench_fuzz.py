"""Benchmark: the OpenAPI fuzz of the SDL, the xApp and the rApp with new random cases and
more of them than the tests' fixed set (``tests/integration/test_openapi_fuzz.py``, which is
derandomized). Every answer must be below 500; a failure prints Hypothesis' reproduction and
becomes a regression case in the tests.

Run: ``python benchmarks/bench_fuzz.py [--examples 200]``. Prints JSON: the machine, the
examples per operation, the pytest outcome, the cases by API and status code, and the
failing cases' names.
"""

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from uavoran.jsonio import strict_json

ROOT = Path(__file__).resolve().parent.parent


def main() -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", type=int, default=200)
    args = parser.parse_args()
    env = {**os.environ, "UAVORAN_FUZZ_RANDOM": "1", "UAVORAN_FUZZ_EXAMPLES": str(args.examples)}
    start = time.perf_counter()
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-s",
            "-p",
            "no:cacheprovider",
            "tests/integration/test_openapi_fuzz.py",
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    out = run.stdout + run.stderr
    cases = {
        api: {int(k): int(v) for k, v in re.findall(r"(\d+): (\d+)", codes)}
        for api, codes in re.findall(r"^(\w+): \d+ cases, by status: \{(.*)\}$", out, re.M)
    }
    return {
        "machine": machine(),
        "examples_per_operation": args.examples,
        "exit_code": run.returncode,
        "wall_s": round(time.perf_counter() - start, 1),
        "cases_by_api_and_status": cases,
        "failed": re.findall(r"^FAILED (\S+)", out, re.M),
        "summary": out.strip().splitlines()[-1] if out.strip() else "",
    }


if __name__ == "__main__":
    print(strict_json(main(), indent=2))
