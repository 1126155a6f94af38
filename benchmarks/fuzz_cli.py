"""The CLI fuzz, longer and unseeded: ``python benchmarks/fuzz_cli.py [--cases 40] [--seed S]``
runs each cheap command whole (``tests/unit/test_cli_fuzz.py``'s set) with that many hostile
(option, value) pairs drawn at random, and prints JSON: commands x cases, and every find (an
exit status other than 0 and 2, a traceback, or a refusal that is not one ``error:`` line).
A find becomes a regression case in ``tests/unit/test_cli_findings.py``; exit status 1 when
there is one."""

from __future__ import annotations

import argparse
import contextlib
import io
import random
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from services.cli import build_system_parser, main
from tests.unit.test_cli_fuzz import (
    HOSTILE,
    RUN_WHOLE,
    _commands,
    _replaced,
    _valued_options,
    valid_arguments,
)
from uavoran.jsonio import strict_json


def run_case(argv: list[str]) -> tuple[int, str]:
    """Exit status and standard error of ``uavoran ARGV`` in this process."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            status = main(argv)
        except SystemExit as exc:
            status = exc.code if isinstance(exc.code, int) else 2
        except BaseException as exc:  # a traceback the command let out
            return -1, f"Traceback: {exc!r}"
    return int(status), err.getvalue()


def main_() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=40, help="hostile pairs per command")
    parser.add_argument("--seed", type=int, default=None, help="default: a random one")
    args = parser.parse_args()
    seed = args.seed if args.seed is not None else random.SystemRandom().randrange(2**32)
    rng = random.Random(seed)
    finds, ran, t0 = [], 0, time.process_time()
    commands = dict(_commands(build_system_parser()))
    with (
        tempfile.TemporaryDirectory(prefix="uavoran-fuzz-") as tmp,
        contextlib.chdir(tmp),  # a hostile value may be a relative path an output goes to
    ):
        for words in sorted(RUN_WHOLE):
            base = valid_arguments(words, Path(tmp))
            options = [
                a.option_strings[0] for a in _valued_options(commands[words]) if a.dest != "out"
            ]
            for _ in range(args.cases):
                argv = [*words, *_replaced(base, rng.choice(options), rng.choice(HOSTILE))]
                status, err = run_case(argv)
                ran += 1
                lines = [line for line in err.splitlines() if line.strip()]
                refusal_ok = status != 2 or (
                    lines and (lines[-1].startswith("error:") or ": error: " in lines[-1])
                )
                if status not in (0, 2) or "Traceback" in err or not refusal_ok:
                    finds.append({"argv": argv, "status": status, "stderr": err[-500:]})
    print(
        strict_json(
            {
                "benchmark": "cli_fuzz",
                "machine": machine(),
                "seed": seed,
                "commands": len(RUN_WHOLE),
                "cases": ran,
                "finds": finds,
                "cpu_s": round(time.process_time() - t0, 1),
            },
            indent=2,
        )
    )
    return 1 if finds else 0


if __name__ == "__main__":
    sys.exit(main_())
