"""Benchmark: the batched vector env at 256 UAVs, random actions, autoreset included.
Target: at least 200,000 UAV-steps/s.

Baseline in the same process: gymnasium's SyncVectorEnv over 256 single envs.
Run: ``python benchmarks/bench_env.py``; prints JSON.
"""

import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine

from uavoran.env.trajectory import UavTrajectoryEnv
from uavoran.env.vector import UavTrajectoryVectorEnv
from uavoran.jsonio import strict_json


def rate(venv, n_envs: int, n_steps: int) -> float:
    """UAV-steps per second over ``n_steps`` batched steps."""
    venv.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 4, (n_steps, n_envs))
    venv.step(actions[0])
    t0 = time.perf_counter()
    for a in actions:
        venv.step(a)
    return n_envs * n_steps / (time.perf_counter() - t0)


def main(n_envs: int = 256, n_steps: int = 4000) -> dict:
    native = max(rate(UavTrajectoryVectorEnv(n_envs), n_envs, n_steps) for _ in range(3))
    sync = gym.vector.SyncVectorEnv(
        [UavTrajectoryEnv for _ in range(n_envs)],
        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
    )
    baseline = rate(sync, n_envs, 100)
    return {
        "benchmark": "vector_env",
        "uavs": n_envs,
        "scenario": "base",
        "observation": "patch (250 floats)",
        "uav_steps_per_s": round(native),
        "target_uav_steps_per_s": 200_000,
        "meets_target": native >= 200_000,
        "baseline_sync_vector_env_uav_steps_per_s": round(baseline),
        "speedup_vs_sync_vector_env": round(native / baseline, 1),
        "machine": machine(),
    }


if __name__ == "__main__":
    print(strict_json(main(), indent=2))
