"""Settings of the trajectory environment and its reward: plain frozen dataclasses, light to
import (no SciPy, numba or planner), so whatever only reads or writes a config stays off the
simulator."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, get_args

from uavoran.cost import TrajectoryCost
from uavoran.errors import UserError
from uavoran.link import DemandConfig
from uavoran.radio.map_error import check_map_error

Observation = Literal["patch", "egocentric", "map", "position"]
OBSERVATIONS: tuple[str, ...] = get_args(Observation)
"""The observations the environment gives (:attr:`EnvConfig.observation`)."""


@dataclass(frozen=True)
class RewardConfig:
    """Reward constants: the paper's eq. 7 per step, with optional terms,

    ``r = -P_outbound [refused] - step_penalty - w1 d(s', target) [km] - w2 outage(s')
    + P_reach [reached] - P_reverse [reversed]``.

    The defaults are the paper's form (Euclidean distance, no step penalty). With
    ``distance_metric="manhattan"`` the distance is the fewest lattice steps left: then every
    shortest (monotone) path pays the same total distance term, so among them the reward ranks
    paths exactly as eq. 1 does (steps + weighted outage), while hovering anywhere but at the
    target stays expensive under discounting (a plain per-step cost would let a discounted
    agent prefer hovering in a clear cell to crossing outage).

    Attributes:
        outbound_penalty: P_outbound, charged when a move is refused (boundary or no-fly).
        step_penalty: a constant cost per step (eq. 1's w1 when it mirrors the trajectory cost).
        distance_weight: w1 of eq. 7, per km of distance to the target.
        distance_metric: "euclidean" (the paper) or "manhattan".
        outage_weight: w2 of eq. 7, times the outage probability of the cell entered.
        reach_bonus: P_reach, paid when the target is reached.
        reversal_penalty: P_reverse, charged for a move that undoes the last move made (back
            to the cell just left). No optimal flight ever does that (it would pass a cell
            twice), so the penalty leaves the optimum as it is, while a learner's two-cell
            loops pay for every turn. Needs ``EnvConfig.observe_last_move``: the reward must
            depend only on what the observation shows.
    """

    outbound_penalty: float = 1.0
    step_penalty: float = 0.0
    distance_weight: float = 1.0
    distance_metric: Literal["euclidean", "manhattan"] = "euclidean"
    outage_weight: float = 1.0
    reach_bonus: float = 10.0
    reversal_penalty: float = 0.0


@dataclass(frozen=True)
class EnvConfig:
    """Settings of the trajectory environment.

    Attributes:
        scenario: scenario name (see :mod:`uavoran.env.scenarios`).
        step_m: distance of one move, v_max * dt (20 m/s * 0.5 s) [m].
        reach_tolerance_m: the target counts as reached within this distance [m].
        n_users: M, users drawn uniformly in the target area per episode.
        max_steps: S_max; None takes the scenario's.
        observation: "patch" (position, target, scaled offset, local outage patches),
            "egocentric" (the same without position and target: nothing in it names a place
            on the map, so one policy can fly any city), "map" (the city's whole map on the
            flown lattice, the UAV's node, the target and the last move, with the egocentric
            patches: :class:`~uavoran.env.trajectory.UavTrajectoryEnv` gives a ``Dict``), or
            "position" (the paper's state s = p(t), plus the target).
        patch_cells: side of each egocentric outage patch [samples].
        patch_spacings_m: one patch per spacing [m]: samples every ``spacing`` metres of the
            outage map box-averaged over about ``spacing`` (the fine patch sees the next cells,
            the coarse one corridors hundreds of metres away). In metres, so maps of
            different cell sizes give the same observation layout.
        offset_scale_m: the target offset is divided by this [m]; one move changes it by
            ``step_m / offset_scale_m``.
        observe_last_move: append the last move made to the patch observation (one-hot over
            the four actions, all zeros before an episode's first move; a refused move is not a
            move and leaves it as it was).
        exploring_start_fraction: the fraction of episodes that start at a free cell drawn
            uniformly over the whole map instead of in the launch area (exploring starts, for
            training: values are then learned along routes a greedy flight from the launch
            area would rarely try). Evaluation sets always start in the launch area.
        reward: reward constants.
        cost: the trajectory cost of eq. 1 that evaluations score (never the reward).
        demand: demand-identification settings (who is served from where).
        map_error_db: standard deviation of the error between the radio map the UAV is given
            (the scenario's: observations and planners read it) and the true map, which
            produces the outage of the dynamics, the rewards and the evaluations' scores [dB]
            (:mod:`uavoran.radio.map_error`); 0: the true map is the given one. None: the
            scenario's (a scenario file's ``[map_error]`` table), else 0.
        map_error_corr_m: decorrelation distance D of that error, autocorrelation
            ``exp(-d / D)`` [m]; None: the scenario's, else 50.
        map_error_seed: which error field (the "world", the same for every run given the
            same seed); None: the scenario's, else 0.
    """

    scenario: str = "base"
    step_m: float = 10.0
    reach_tolerance_m: float = 30.0
    n_users: int = 40
    max_steps: int | None = None
    observation: Observation = "patch"
    patch_cells: int = 11
    patch_spacings_m: tuple[float, ...] = (20.0, 80.0)
    offset_scale_m: float = 250.0
    observe_last_move: bool = False
    exploring_start_fraction: float = 0.0
    reward: RewardConfig = field(default_factory=RewardConfig)
    cost: TrajectoryCost = field(default_factory=TrajectoryCost)
    demand: DemandConfig = field(default_factory=DemandConfig)
    map_error_db: float | None = None
    map_error_corr_m: float | None = None
    map_error_seed: int | None = None

    def __post_init__(self) -> None:
        if self.observation not in OBSERVATIONS:
            known = ", ".join(map(repr, OBSERVATIONS))
            raise UserError(f"observation {self.observation!r} is not one of {known}")
        check_map_error(self.map_error_db, self.map_error_corr_m, self.map_error_seed)
