"""The learner learns: on a small map where the straight-flight prior alone flies through
outage, a fixed budget of real training cuts the greedy policy's optimality gap.

The prior flies straight, so every mission test passes with it alone, even when the learner is
broken. This map is built so that the prior has a large gap: a learner whose TD loss has the
wrong sign, or whose optimizer never steps, keeps it (the prior's 1.23; or fails every
episode), while the healthy learner gets within 10 % of the planner (16 seeds: 0.00-0.10
after the budget below)."""

from pathlib import Path

import numpy as np
import pytest

from uavoran.agent.trainer import train
from uavoran.agent.transfer import default_config
from uavoran.radio.radiomap import RadioMap

CELL_M, N = 10.0, 30
CLEAR, BAND = 0.02, 1.0


def detour_map() -> RadioMap:
    """300 x 300 m at 10 m: a band of full outage across y 100-170 m from x 0 to 270 m; only
    the strip x 270-300 m crosses it clear. Launch in the lower left, target in the upper
    right: every monotone route crosses the band, the optimum goes around it past the
    target's x and comes back."""
    outage = np.full((N, N), CLEAR)
    outage[10:17, :27] = BAND
    return RadioMap(10.0 * (1.0 - outage), outage, CELL_M, altitude_m=100.0, name="detour")


def area(x0: float, x1: float, y0: float, y1: float) -> str:
    return f"x_min_m = {x0}\nx_max_m = {x1}\ny_min_m = {y0}\ny_max_m = {y1}\n"


@pytest.fixture
def detour(tmp_path: Path) -> Path:
    detour_map().save(tmp_path / "detour.npz")
    path = tmp_path / "detour.toml"
    path.write_text(
        'name = "detour"\nradio_map = "detour.npz"\nmax_steps = 120\n'
        f"[launch_area]\n{area(20.0, 50.0, 20.0, 50.0)}"
        f"[target_area]\n{area(250.0, 280.0, 250.0, 280.0)}"
    )
    return path


def test_a_fixed_budget_of_updates_cuts_the_gap_the_prior_leaves(detour):
    config = default_config(
        str(detour),
        seed=0,
        num_envs=16,
        hidden=(64, 64),
        batch_size=64,
        grid_levels=(4, 8, 16),
        learning_starts=500,
        # a fixed budget: 200 episodes, no early stop, no time limit, the last policy kept
        max_episodes=200,
        stop_on_convergence=False,
        keep_best=False,
        max_time_s=0.0,
        eval_every_episodes=200,
        eval_episodes=16,
        eval_in_background=False,
    )
    summary = train(config, progress=False, meter_kind="estimate").summary
    first, last = summary["evaluations"][0], summary["evaluations"][-1]
    scores = (
        f"episode {first['episode']}: success {first['success_rate']:.2f}, gap "
        f"{first['optimality_gap']:.3f}; episode {last['episode']}: success "
        f"{last['success_rate']:.2f}, gap {last['optimality_gap']:.3f}"
    )
    # the premise: the prior alone reaches the target, through the band
    assert first["episode"] == 0 and first["success_rate"] == 1.0, scores
    assert first["optimality_gap"] > 1.0, scores
    assert summary["gradient_updates"] > 0 and last["episode"] >= 200
    # the learner goes around it (a broken one keeps the prior's gap or fails)
    assert last["success_rate"] >= 0.9, scores
    assert last["optimality_gap"] <= 0.25 * first["optimality_gap"], scores
