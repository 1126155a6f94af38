"""How fast the Near-RT RIC xApp comes back: its start (and restart) time and what it loads;
prints JSON.

A Zenoh router runs in this process on a loopback port. The xApp (``python -m
services.near_rt_ric``) is started, timed until ``GET /health`` answers 200, killed with
SIGKILL and started again, ``--starts`` times: what a restart costs after a crash, on an idle
machine (under the fault soak, on two busy cores, the same start takes longer). Each start's
CPU time (user + system of the child, from ``wait4``) stands beside its wall time, with the
machine's speed index (:func:`uavoran.speed.speed_index`) measured before and after.

``modules``: how many modules importing ``services.near_rt_ric.app`` loads, and which of
Gymnasium, numba, SciPy and torch among them.

``--baseline-tree PATH`` runs the same measurements, alternating start by start, on another
checkout of this repository (its own ``.venv``): ``ratio`` is this tree's median over the
baseline's.

Run from the repository root: ``python benchmarks/bench_xapp_start.py [--starts 5]
[--baseline-tree ../before]``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _machine import machine

from uavoran.speed import speed_index
from uavoran.wire.session import open_session
from uavoran.wire.settings import ZenohSettings

HEAVY = ("gymnasium", "numba", "scipy", "torch")
"""The learning stack's big imports."""
REPORT = (
    "import json, sys, time\n"
    "t = time.perf_counter()\n"
    "import services.near_rt_ric.app\n"
    "print(json.dumps({'import_s': time.perf_counter() - t, 'modules': len(sys.modules), "
    "'uavoran': len([m for m in sys.modules if m.startswith('uavoran.')]), "
    f"'heavy': [m for m in {HEAVY!r} if m in sys.modules]}}))"
)


def free_port() -> int:
    """A free TCP port on the loopback address."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def modules(tree: Path) -> dict:
    """What importing the xApp loads in ``tree`` (a fresh interpreter of its own venv)."""
    out = subprocess.run(
        [str(tree / ".venv/bin/python"), "-c", REPORT],
        cwd=tree,
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    return json.loads(out.stdout.splitlines()[-1])


def one_start(tree: Path, router: str, timeout_s: float = 120.0) -> dict:
    """Start the xApp of ``tree``, time it to a healthy ``/health``, kill it (SIGKILL)."""
    port = free_port()
    env = {
        **os.environ,
        "UAVORAN_ZENOH_CONNECT": json.dumps([router]),
        "UAVORAN_XAPP_PORT": str(port),
    }
    start = time.perf_counter()
    proc = subprocess.Popen(
        [str(tree / ".venv/bin/python"), "-m", "services.near_rt_ric"],
        cwd=tree,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    healthy_s = None
    try:
        while time.perf_counter() - start < timeout_s and proc.poll() is None:
            try:
                if httpx.get(f"http://127.0.0.1:{port}/health", timeout=1.0).status_code == 200:
                    healthy_s = time.perf_counter() - start
                    break
            except httpx.HTTPError:
                pass
            time.sleep(0.02)
    finally:
        proc.send_signal(signal.SIGKILL)
        _, _, usage = os.wait4(proc.pid, 0)
    return {"wall_s": healthy_s, "cpu_s": usage.ru_utime + usage.ru_stime}


def summary(starts: list[dict]) -> dict:
    """Median and range of the starts' wall and CPU times; failed starts counted."""
    ok = [s for s in starts if s["wall_s"] is not None]
    out: dict = {"starts": len(starts), "failed": len(starts) - len(ok)}
    for key in ("wall_s", "cpu_s"):
        values = [s[key] for s in ok]
        if values:
            out[key] = {
                "median": statistics.median(values),
                "min": min(values),
                "max": max(values),
            }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--starts", type=int, default=5, help="starts of each tree")
    parser.add_argument("--baseline-tree", type=Path, help="another checkout, its own .venv")
    args = parser.parse_args()
    trees = {"this": Path.cwd()}
    if args.baseline_tree:
        trees["baseline"] = args.baseline_tree.resolve()
    router = f"tcp/127.0.0.1:{free_port()}"
    speed_before = speed_index()
    with open_session(ZenohSettings(zenoh_mode="router", zenoh_listen=[router])):
        loaded = {name: modules(tree) for name, tree in trees.items()}
        starts: dict[str, list[dict]] = {name: [] for name in trees}
        for _ in range(args.starts):
            for name, tree in trees.items():
                starts[name].append(one_start(tree, router))
    report = {
        "machine": machine(),
        "speed_index_updates_per_s": {"before": speed_before, "after": speed_index()},
        "trees": {str(name): str(tree) for name, tree in trees.items()},
        "modules": loaded,
        "start": {name: summary(s) for name, s in starts.items()},
    }
    if "baseline" in trees:
        ratio = {}
        for key in ("wall_s", "cpu_s"):
            this, base = report["start"]["this"], report["start"]["baseline"]
            if key in this and key in base:
                ratio[key] = this[key]["median"] / base[key]["median"]
        report["ratio"] = ratio
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
