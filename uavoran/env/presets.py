"""The environment the agent trains in (and the registered env's default)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from uavoran.env.config import EnvConfig, RewardConfig


def default_env_config(**overrides: Any) -> EnvConfig:
    """The registered env's config without one given: the planning generalist's (the map
    observation and the training reward, :func:`training_env_config`), or with
    ``observation="position"`` the paper's state and eq. 7 reward (:class:`EnvConfig`'s
    defaults); ``overrides`` are :class:`EnvConfig` fields."""
    observation = overrides.get("observation", "map")
    if observation == "position":
        return replace(EnvConfig(), **overrides)
    return replace(training_env_config(observation=observation), **overrides)


def training_env_config(scenario: str = "base", observation: str = "patch") -> EnvConfig:
    """The environment the agent trains in: eq. 7 with the trajectory cost of eq. 1 inside it.

    Per step: the eq. 1 cost (1 per step + 10 x outage probability of the cell entered), plus
    0.02 per lattice step of Manhattan distance still to go (2 per km), plus 1 for a refused
    move and 5 for a move that undoes the last one; no reach bonus.

    * Every shortest path pays the same distance term, so among them the reward ranks paths
      as eq. 1 does, and the distance term makes hovering costly, which a discounted agent
      would otherwise prefer to crossing outage. It also charges detours for every step they
      stay away, which biases the optimum: the exact optimal Q of this reward flies 1.3 % above
      the planner on ``base`` at 2 per km, 6.2 % at 25 per km.
    * The reversal penalty leaves the optimum as it is (no optimal flight passes a cell twice)
      and makes a learner's two-cell loops, the way a weak distance term used to fail, pay for
      every turn. The observation shows the last move, so the reward stays Markov.
    * Half the training episodes start anywhere on the free map (exploring starts), so values
      are learned along routes that greedy flights from the launch area would rarely try.
      Evaluation sets always start in the launch area.

    Evaluation never sees this reward: it measures the eq. 1 cost of the flown path.

    ``observation="patch"`` (the learner from scratch) sees the UAV's and the target's
    position and outage patches every 10, 20 and 80 m; ``"egocentric"`` (the MLP generalist)
    sees no position, and a fourth patch every 320 m (11 x 320 m: 3.5 km, a whole city's route
    choices); ``"map"`` (the planning generalist, and the registered env's default) sees the
    whole map, and the patches every 10, 20 and 80 m.
    """
    spacings = (10.0, 20.0, 80.0) + ((320.0,) if observation == "egocentric" else ())
    return EnvConfig(
        scenario=scenario,
        observation=observation,  # type: ignore[arg-type]
        patch_spacings_m=spacings,
        observe_last_move=True,
        exploring_start_fraction=0.5,
        reward=RewardConfig(
            outbound_penalty=1.0,
            step_penalty=1.0,
            distance_weight=2.0,
            distance_metric="manhattan",
            outage_weight=10.0,
            reach_bonus=0.0,
            reversal_penalty=5.0,
        ),
    )
