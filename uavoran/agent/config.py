"""Hyper-parameters of one training run (from scratch or transfer), saved with its results."""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import asdict, dataclass, field
from typing import Any

from uavoran.env.core import EnvConfig
from uavoran.env.presets import training_env_config


@dataclass(frozen=True)
class TrainConfig:
    """One training run.

    Attributes:
        env: environment settings (scenario, observation, reward).
        seed: seeds python, numpy, torch and the env.
        num_envs: UAVs collected in parallel. 64: one update per vector step serves twice
            the transitions of 32 at about the same cost, so per second of training 64 learn
            faster (on ``base``, 3 of 4 seeds converge in 51-52 s, against 2 of 4 with 32),
            though slower per episode; 128 is slower again (0.100-0.101 after 58 s).
        max_episodes: stop after this many finished training episodes.
        max_time_s: stop after this much training time [s], evaluations excluded as in the
            summary's ``train_time_s`` and ``convergence_time_s`` (0 = no limit).
        stop_on_convergence: stop at the first converged evaluation.
        keep_best: a run that does not stop on convergence saves its best evaluated snapshot
            instead of the last one: the lowest gap among those with success >=
            ``keep_best_success``, else the highest success (model selection on the evaluation
            set: score the result on held-out episodes, e.g. ``uavoran evaluate --seed``, since
            its own evaluation figures are then the best of many).
        keep_best_success: the success rate a snapshot needs to compete on its gap (the
            issue's final-policy target).
        hidden: widths of the shared MLP layers.
        gamma: discount factor.
        n_step: length of the multi-step return.
        n_step_cut_exploration: end a multi-step return before an exploratory action
            (Watkins's cut, see :class:`uavoran.agent.replay.NStepCollector`).
        lr: Adam learning rate.
        lr_end: the learning rate decays linearly from ``lr`` to this over
            ``lr_decay_episodes`` (None: constant), see :meth:`lr_at`.
        lr_decay_episodes: episodes of that decay.
        batch_size: replay minibatch size.
        buffer_size: replay capacity [transitions].
        priority_alpha: prioritised replay's exponent (0 = uniform replay), see
            :class:`uavoran.agent.replay.PrioritizedReplayBuffer`.
        priority_beta: its importance-weight exponent.
        learning_starts: transitions collected before the first update.
        updates_per_step: gradient updates per vector-env step.
        target_tau: soft target-network update rate per gradient update.
        grad_clip: gradient-norm clip.
        deploy_target_network: evaluate and save the target network (the soft-updated
            average of the online one) instead of the online network: it moves less between
            updates, so its greedy routes do not flip with every minibatch.
        eps_start, eps_end: epsilon-greedy exploration from, to.
        eps_decay_episodes: episodes over which epsilon decays linearly.
        warm_eps_start, warm_eps_decay_episodes: the schedule of a warm start whose parent
            already flies the scenario (zero-shot success >= ``success_threshold``): it
            explores little. A parent that fails there explores like a run from scratch.
        reward_scale: rewards are multiplied by this before learning.
        eval_every_episodes: evaluate the greedy policy every this many training episodes.
        eval_episodes: size of the fixed evaluation set (>= 200 for reported metrics).
        eval_seed: seed of the evaluation set (fixed across runs, so runs are comparable).
        eval_in_background: evaluate in a child process on another core while training goes
            on (:class:`uavoran.agent.evaluation_process.EvaluationProcess`). Used only where
            it keeps every figure exact: not with a hardware energy counter (it would count
            the child), not in a daemonic process (which may not have children), and not
            when the caller passes its own evaluation set.
        success_threshold: converged needs greedy success >= this...
        gap_threshold: ...and optimality gap <= this.
        torch_threads: CPU threads for torch (and numba's episode draws). One: the network is
            small, one run trains as fast on one thread as on two of the 2-core development VM
            (200 episodes: 14.5 s vs 13.5 s), and the second core is left to a second run.
        straight_prior: add the exact straight-flight prior to the Q-network (patch
            observations and Manhattan distance reward only), see
            :class:`uavoran.agent.network.StraightPrior`.
        per_step_correction: the network learns the prior's correction per discounted step
            left, see :class:`uavoran.agent.network.DuelingQNetwork`. Without it, states next
            to a target inherited the large corrections of far targets at the same place, and
            the greedy policy looped there.
        fourier_octaves: Fourier features of the positions fed to the network (0 = none),
            see :class:`uavoran.agent.network.FourierPosition`.
        grid_levels: cells per side of each learned position grid (empty = none), see
            :class:`uavoran.agent.network.PositionGrid`.
        grid_features: features per grid vertex.
        explore_hold_steps: an exploratory action is held for this many steps (1 = plain
            epsilon-greedy); a new one starts with probability epsilon / hold, so the fraction
            of exploratory steps stays about epsilon.
        final_distance_weight: the reward's distance weight [per km] anneals linearly from
            ``env.reward.distance_weight`` (a transfer: from its parent's last weight) to this
            over ``distance_anneal_episodes`` (None: constant), see :meth:`distance_weight_at`.
            A strong distance term keeps early learning from looping; a weak one barely
            biases the optimum (the exact-Q floor on ``base``: 6.2 % at 25 per km, 1.3 % at
            2 per km). Replayed transitions always take the weight in force.
        distance_anneal_episodes: episodes of that anneal.
        advantage_alpha: advantage learning's gap-increasing term (0 = plain double-Q
            targets), see :func:`uavoran.agent.dqn.double_q_targets`.
        mirror_frame: the network computes Q in the frame mirrored so the target lies ahead
            and to the right (:class:`uavoran.agent.network.MirrorFrame`): the generalist's.
        generalist_base: the network adds its correction to a frozen generalist's (a
            transfer from the generalist learns the new city's residual; the generalist's
            weights are part of the model), see :class:`uavoran.agent.network.DuelingQNetwork`.
    """

    env: EnvConfig = field(default_factory=training_env_config)
    seed: int = 0
    num_envs: int = 64
    max_episodes: int = 6000
    max_time_s: float = 0.0
    stop_on_convergence: bool = True
    keep_best: bool = False
    keep_best_success: float = 0.99
    hidden: tuple[int, ...] = (128, 128)
    gamma: float = 0.99
    n_step: int = 3
    n_step_cut_exploration: bool = True
    lr: float = 1e-3
    lr_end: float | None = None
    lr_decay_episodes: int = 1500
    batch_size: int = 128
    buffer_size: int = 200_000
    priority_alpha: float = 0.0
    priority_beta: float = 0.4
    learning_starts: int = 2_000
    updates_per_step: int = 1
    target_tau: float = 0.01
    grad_clip: float = 10.0
    deploy_target_network: bool = True
    eps_start: float = 0.2
    eps_end: float = 0.02
    eps_decay_episodes: int = 400
    warm_eps_start: float = 0.05
    warm_eps_decay_episodes: int = 50
    reward_scale: float = 0.1
    eval_every_episodes: int = 100
    eval_episodes: int = 200
    eval_seed: int = 12345
    eval_in_background: bool = True
    success_threshold: float = 0.95
    gap_threshold: float = 0.10
    torch_threads: int = 1
    straight_prior: bool = True
    per_step_correction: bool = True
    fourier_octaves: int = 0
    grid_levels: tuple[int, ...] = (8, 16, 32, 64, 128)
    grid_features: int = 4
    explore_hold_steps: int = 20
    final_distance_weight: float | None = None
    distance_anneal_episodes: int = 1000
    advantage_alpha: float = 0.0
    mirror_frame: bool = False
    generalist_base: bool = False

    @property
    def uses_prior(self) -> bool:
        """Whether the Q-network has the straight-flight prior: ``straight_prior``, where the
        prior exists (patch observations and the Manhattan distance reward)."""
        env = self.env
        return (
            self.straight_prior
            and env.observation in ("patch", "egocentric")
            and env.reward.distance_metric == "manhattan"
        )

    def distance_weight_at(self, episode: int, start: float | None = None) -> float:
        """The reward's distance weight [per km] after ``episode`` training episodes of a run
        whose anneal starts at ``start`` (default ``env.reward.distance_weight``; a transfer
        starts where its parent ended)."""
        start = self.env.reward.distance_weight if start is None else start
        if self.final_distance_weight is None:
            return start
        frac = min(1.0, episode / max(1, self.distance_anneal_episodes))
        return start + frac * (self.final_distance_weight - start)

    def lr_at(self, episode: int) -> float:
        """Adam's learning rate after ``episode`` training episodes."""
        if self.lr_end is None:
            return self.lr
        frac = min(1.0, episode / max(1, self.lr_decay_episodes))
        return self.lr + frac * (self.lr_end - self.lr)

    def with_distance_weight(self, per_km: float) -> TrainConfig:
        """This config with the reward's distance weight set to ``per_km`` (what a saved model
        records: the weight in force when it was saved, which its prior is rebuilt with)."""
        reward = dataclasses.replace(self.env.reward, distance_weight=per_km)
        return dataclasses.replace(self, env=dataclasses.replace(self.env, reward=reward))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (saved in the model's metadata and the run summary)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        """The config :meth:`to_dict` wrote (nested env, reward, cost and demand settings);
        keys it does not know are ignored, missing ones take their defaults."""
        return _from_dict(cls, data)


def _from_dict(cls: type, data: dict[str, Any]) -> Any:
    """Rebuild dataclass ``cls`` from its :func:`asdict` form, recursing into nested ones."""
    hints = typing.get_type_hints(cls)
    values = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            continue
        value, hint = data[f.name], hints[f.name]
        if dataclasses.is_dataclass(hint) and isinstance(value, dict):
            value = _from_dict(hint, value)
        elif typing.get_origin(hint) is tuple and isinstance(value, list):
            value = tuple(value)
        values[f.name] = value
    return cls(**values)


def generalist_config(scenario: str = "generated", **overrides: Any) -> TrainConfig:
    """The generalist: the egocentric observation (no position, so no position grid), trained
    over the pre-training pool (:data:`uavoran.env.generated.PRETRAIN_POOL`) or
    fine-tuned in ``scenario``."""
    config = TrainConfig(
        env=training_env_config(scenario, "egocentric"),
        grid_levels=(),
        mirror_frame=True,
    )
    return dataclasses.replace(config, **overrides)
