"""Benchmark: cost of ``read()`` for the energy meters a trainer calls once per episode.

For the CPU-time estimate and for the ``make_meter("auto")`` choice on this machine (RAPL
and/or NVML where present): median and p95 of ``read()`` in microseconds, and the energy
the meter reports for a fixed 0.5 CPU-second busy loop, with its method. Target: ``read()``
p95 under 1 ms, so per-episode metering costs well under 1 % of an episode.
Run: ``python benchmarks/bench_energy.py [--reads 2000]``; prints JSON.
"""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from uavoran.energy import CpuTimeEstimateMeter, EnergyMeter, make_meter
from uavoran.jsonio import strict_json


def profile(meter: EnergyMeter, n_reads: int) -> dict:
    """Read latency over ``n_reads`` reads, then the energy of a 0.5 CPU-second busy loop."""
    meter.start()
    times_s = np.empty(n_reads)
    for i in range(n_reads):
        t0 = time.perf_counter()
        meter.read()
        times_s[i] = time.perf_counter() - t0
    before = meter.read()
    end = time.process_time() + 0.5
    while time.process_time() < end:
        pass
    busy = meter.stop() - before
    return {
        "method": meter.method,
        "measured": meter.measured,
        "read_us_p50": float(np.median(times_s) * 1e6),
        "read_us_p95": float(np.quantile(times_s, 0.95) * 1e6),
        "busy_loop_0p5_cpu_s": busy.to_dict(),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reads", type=int, default=2000)
    args = parser.parse_args()
    result = {
        "estimate": profile(CpuTimeEstimateMeter(), args.reads),
        "auto": profile(make_meter("auto"), args.reads),
        "machine": machine(),
    }
    print(strict_json(result, indent=2))


if __name__ == "__main__":
    main()
