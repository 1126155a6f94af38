"""uav-oran: a UAV as a mobile O-RAN Radio Unit learning outage-aware trajectories.

Importing the package loads nothing else: ``import uavoran.env`` registers the Gymnasium
environment ``uavoran/UavTrajectory-v0`` (so a service that needs only the wire, such as the
Shared Data Layer, never loads Gymnasium or the channel models).

    import uavoran

    policy = uavoran.load_policy("generalist")  # it reads the map observation
    env = policy.make_env(scenario="munich")  # the registered env, reading it
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(policy(obs))
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from uavoran.model.planning import PlanningPolicy
    from uavoran.model.policy import GreedyPolicy

__version__ = "0.1.0"


def load_policy(ref: str | Path) -> GreedyPolicy | PlanningPolicy:
    """The greedy policy of a saved model (a ``.safetensors`` path, or ``generalist``): call
    it on one observation for one action, or on a batch for a batch
    (:func:`uavoran.model.policy.load_policy`)."""
    from uavoran.model.policy import load_policy as load

    return load(ref)
