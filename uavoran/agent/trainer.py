"""Training loop: vectorised epsilon-greedy collection, n-step replay, Dueling Double DQN,
periodic greedy evaluation against the planner (:mod:`uavoran.agent.evaluator`), energy
metering, and the run's outputs."""

from __future__ import annotations

import csv
import logging
import random
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from uavoran.agent.config import TrainConfig
from uavoran.agent.convergence import table_metrics
from uavoran.agent.dqn import DQNAgent
from uavoran.agent.evaluation import EvaluationSet
from uavoran.agent.evaluation_process import EvaluationProcess, can_spawn_evaluator
from uavoran.agent.evaluator import (
    BackgroundEvaluator,
    Evaluator,
    InProcessEvaluator,
)
from uavoran.agent.exploration import Exploration
from uavoran.agent.metrics import RunMetrics
from uavoran.agent.parent import check_compatible, check_same_q_form, is_base_of
from uavoran.agent.record import Evaluation
from uavoran.agent.replay import NStepCollector, ReplayBuffer
from uavoran.agent.threads import use_cpu_threads
from uavoran.energy import EnergyMeter, EnergyReading, MeterKind, make_meter
from uavoran.env.vector import UavTrajectoryVectorEnv
from uavoran.errors import UserError
from uavoran.jsonio import strict_json
from uavoran.model.checkpoint import SavedModel, new_model_id, save_model

log = logging.getLogger(__name__)


@dataclass
class EpisodeRecord:
    """One finished training episode (energy and time are cumulative at its end)."""

    episode: int
    ret: float
    steps: int
    reached: bool
    outage_events: float
    cost: float
    epsilon: float
    energy_wh: float
    train_time_s: float


@dataclass
class TrainResult:
    """What a run produced.

    Attributes:
        model: the kept model (its ``metrics`` are :attr:`metrics` as a dict).
        episodes: every training episode.
        evaluations: every evaluation, the one at episode 0 first.
        metrics: the run's figures.
        seed: the run's seed.
        files: the files :func:`write_outputs` wrote, by name.
    """

    model: SavedModel
    episodes: list[EpisodeRecord]
    evaluations: list[Evaluation]
    metrics: RunMetrics
    seed: int
    files: dict[str, str] = field(default_factory=dict)

    @property
    def summary(self) -> dict[str, Any]:
        """The run as ``summary.json`` records it: the model, scenario, parent and seed, the
        metrics, and every evaluation."""
        return {
            "model_id": self.model.model_id,
            "scenario": self.model.scenario,
            "parent": self.model.parent,
            "seed": self.seed,
            **self.metrics.to_dict(),
            "evaluations": [e.to_dict() for e in self.evaluations],
        }


@dataclass(frozen=True)
class TrainProgress:
    """Where a run stands, as :func:`train` reports it to its ``on_progress`` callback."""

    episodes: int
    max_episodes: int
    train_time_s: float
    latest: Evaluation | None


ProgressCallback = Callable[[TrainProgress], None]


def seed_everything(seed: int) -> None:
    """Seed python, numpy and torch (the env is seeded through its reset)."""
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def epsilon_at(config: TrainConfig, episode: int, warm: bool = False) -> float:
    """Linear decay from ``eps_start`` to ``eps_end`` over ``eps_decay_episodes`` (``warm``:
    from ``warm_eps_start`` over ``warm_eps_decay_episodes``)."""
    start = config.dqn.warm_eps_start if warm else config.dqn.eps_start
    decay = config.dqn.warm_eps_decay_episodes if warm else config.dqn.eps_decay_episodes
    frac = min(1.0, episode / max(1, decay))
    return start + frac * (config.dqn.eps_end - start)


def train(
    config: TrainConfig,
    init: SavedModel | None = None,
    *,
    progress: bool = True,
    eval_set: EvaluationSet | None = None,
    meter_kind: MeterKind = "auto",
    on_progress: ProgressCallback | None = None,
) -> TrainResult:
    """Train from scratch, or warm-started from ``init`` (transfer learning). A warm start in
    another scenario keeps every layer but the position grid, which starts afresh (the parent's
    grid is a memory of its own city, see :meth:`DQNAgent.load_weights`); a generalist parent
    becomes the frozen base of a network that learns the city's residual
    (:func:`uavoran.agent.parent.is_base_of`). A parent whose network
    has the other form (with or without the prior, see :func:`check_same_q_form`) or does not
    fit the environment is refused before anything starts.

    The greedy evaluations run in a child process on another core while training goes on
    (``config.run.eval_in_background``, see :class:`uavoran.agent.evaluator.BackgroundEvaluator`),
    except with a hardware energy counter, in a daemonic process, or when ``eval_set`` is
    given: then they run here, between training steps. Either way their time and energy are
    excluded from the run's training figures. A background run learns of its convergence a
    moment after the converged snapshot was taken; it stops then and keeps that snapshot as
    its model.

    ``on_progress`` (if given) is called after every vector step that finished episodes and
    after every evaluation, on the training thread (keep it quick)."""
    if init is not None:
        check_same_q_form(init, config)
    meter = make_meter(meter_kind)
    background = (
        config.run.eval_in_background
        and eval_set is None
        and not meter.measured
        and can_spawn_evaluator()
    )
    # started first: the child builds its evaluation set while this process sets up
    process = EvaluationProcess(config) if background else None
    try:
        seed_everything(config.run.seed)
        use_cpu_threads(config.run.torch_threads)
        # Adam's second moments of rarely-hit weights decay into subnormal floats, which the
        # CPU handles up to ~100x slower: an update took 6 ms instead of 4 with them
        torch.set_flush_denormal(True)
        venv = UavTrajectoryVectorEnv(config.dqn.num_envs, config.env)
        obs_dim, n_actions = venv.single_observation_space.shape[0], int(venv.single_action_space.n)
        agent = DQNAgent(obs_dim, n_actions, config)
        if init is not None:
            _warm_start(agent, init, config, obs_dim, n_actions)
        evaluator: Evaluator
        if process is not None:
            evaluator = BackgroundEvaluator(config, agent.spec, agent.policy, process)
        else:
            eval_set = eval_set or EvaluationSet(
                config.env, config.run.eval_episodes, config.run.eval_seed
            )
            evaluator = InProcessEvaluator(config, agent.spec, agent.policy, eval_set)
        return _train_loop(config, init, venv, agent, evaluator, meter, progress, on_progress)
    finally:
        if process is not None:
            process.close()


def _warm_start(
    agent: DQNAgent, init: SavedModel, config: TrainConfig, obs_dim: int, n_actions: int
) -> None:
    """Load ``init`` into ``agent``: as its frozen base (a generalist) or as its weights."""
    as_base = is_base_of(init, config)
    if not as_base:
        check_compatible(init, obs_dim, n_actions, config.env.observation, config.env)
    try:
        if as_base:
            agent.load_base(init.state_dict)
        else:
            agent.load_weights(
                init.state_dict, keep_map_memory=init.scenario == config.env.scenario
            )
    except RuntimeError as exc:  # same spaces, other architecture (hidden sizes)
        raise UserError(f"model {init.model_id} does not fit this network: {exc}") from None


class _Clock:
    """A run's training time [s], CPU seconds and energy [Wh], with what :meth:`excluded`
    covers taken out (the evaluations)."""

    def __init__(self, meter: EnergyMeter):
        self.meter = meter
        meter.start()
        self.t0 = time.perf_counter()
        self.cpu0_s = time.process_time()
        self.excluded_s = self.excluded_cpu_s = self.excluded_wh = 0.0

    def train_time_s(self) -> float:
        """Training time so far [s]."""
        return time.perf_counter() - self.t0 - self.excluded_s

    def train_cpu_s(self) -> float:
        """Training CPU seconds so far: user + system of every thread of this process (an
        evaluation in a background process is not in them)."""
        return time.process_time() - self.cpu0_s - self.excluded_cpu_s

    def energy_wh(self) -> float:
        """Training energy so far [Wh]."""
        return self.meter.read().energy_wh - self.excluded_wh

    @contextmanager
    def excluded(self, energy: bool = True) -> Iterator[None]:
        """What runs inside is not training time, nor (``energy``) training energy."""
        start_s, start_cpu_s = time.perf_counter(), time.process_time()
        start_wh = self.meter.read().energy_wh if energy else 0.0
        try:
            yield
        finally:
            self.excluded_s += time.perf_counter() - start_s
            self.excluded_cpu_s += time.process_time() - start_cpu_s
            if energy:
                self.excluded_wh += self.meter.read().energy_wh - start_wh


class _Collection:
    """Experience from the vector env: each step explores around the greedy actions, feeds
    the n-step transitions to replay, and records the episodes that end.

    Attributes:
        buffer: the replay buffer.
        episodes: the finished training episodes, in order.
        obs: the current observations.
    """

    def __init__(self, config: TrainConfig, venv: UavTrajectoryVectorEnv):
        obs_dim, n_actions = venv.single_observation_space.shape[0], int(venv.single_action_space.n)
        self.config, self.venv = config, venv
        self.explore = Exploration(config.dqn.num_envs, n_actions, config.dqn.explore_hold_steps)
        self.collector = NStepCollector(
            config.dqn.num_envs, obs_dim, config.dqn.n_step, config.dqn.gamma
        )
        self.buffer = ReplayBuffer(config.dqn.buffer_size, obs_dim)
        self.episodes: list[EpisodeRecord] = []
        self._return = np.zeros(config.dqn.num_envs)
        self._outage = np.zeros(config.dqn.num_envs)
        self.obs, _ = venv.reset(seed=config.run.seed)

    def step(
        self, greedy: np.ndarray, epsilon: float, rng: np.random.Generator, clock: _Clock
    ) -> int:
        """One vector step from the ``greedy`` actions explored at ``epsilon``; returns the
        number of episodes it ended."""
        config, cost = self.config, self.config.env.cost
        actions = self.explore(greedy, epsilon, rng)
        next_obs, reward, terminated, truncated, info = self.venv.step(actions)
        done = terminated | truncated
        real_next = np.where(done[:, None], info["final_obs"], next_obs) if done.any() else next_obs
        explored = actions != greedy if config.dqn.n_step_cut_exploration else None
        scaled = reward * config.dqn.reward_scale
        self.buffer.add(
            self.collector.push(
                self.obs, actions, scaled, real_next, terminated, truncated, explored
            )
        )
        self._return += reward
        self._outage += info["outage"]
        self.obs = next_obs
        if not done.any():
            return 0
        now_s, energy_wh = clock.train_time_s(), clock.energy_wh()
        for i in np.flatnonzero(done):
            steps, outage = int(info["steps"][i]), float(self._outage[i])
            self.episodes.append(
                EpisodeRecord(
                    episode=len(self.episodes) + 1,
                    ret=float(self._return[i]),
                    steps=steps,
                    reached=bool(terminated[i]),
                    outage_events=outage,
                    cost=cost.step_weight * steps + cost.outage_weight * outage,
                    epsilon=epsilon,
                    energy_wh=energy_wh,
                    train_time_s=now_s,
                )
            )
        self.explore.end_episodes(done)
        self._return[done] = 0.0
        self._outage[done] = 0.0
        return int(done.sum())


class _Progress:
    """What a run shows while it trains: the progress bar and the ``on_progress`` calls."""

    def __init__(
        self,
        config: TrainConfig,
        run: _Collection,
        evaluator: Evaluator,
        progress: bool,
        on_progress: ProgressCallback | None,
    ):
        self.config, self.run, self.evaluator = config, run, evaluator
        self.on_progress = on_progress
        self.bar = tqdm(
            total=config.run.max_episodes,
            desc=f"train {config.env.scenario}",
            unit="ep",
            disable=not progress,
            leave=False,
        )

    def report(self, train_time_s: float) -> None:
        """Call ``on_progress`` with where the run stands."""
        if self.on_progress is not None:
            evaluations = self.evaluator.evaluations
            latest = evaluations[-1] if evaluations else None
            episodes = len(self.run.episodes)
            self.on_progress(
                TrainProgress(episodes, self.config.run.max_episodes, train_time_s, latest)
            )

    def ended(self, n: int) -> None:
        """``n`` episodes just ended (the bar stops at the budget: a batch of UAVs may end
        a few past it)."""
        self.bar.update(max(0, min(n, self.config.run.max_episodes - self.bar.n)))
        self.report(self.run.episodes[-1].train_time_s)

    def scored(self, snap: Evaluation) -> None:
        """``snap``'s score was just recorded."""
        self.report(snap.train_time_s)
        result = snap.score
        self.bar.set_postfix(
            eps=f"{snap.epsilon:.2f}",
            success=f"{result.success_rate:.2f}",
            gap=f"{result.optimality_gap:.3f}",
        )

    def close(self) -> None:
        """Remove the bar."""
        self.bar.close()


def _train_loop(
    config: TrainConfig,
    init: SavedModel | None,
    venv: UavTrajectoryVectorEnv,
    agent: DQNAgent,
    evaluator: Evaluator,
    meter: EnergyMeter,
    progress: bool,
    on_progress: ProgressCallback | None,
) -> TrainResult:
    """The body of :func:`train`: collect, learn, maybe evaluate, until the episode or time
    budget is spent or an evaluation converges."""
    rng = np.random.default_rng(config.run.seed)
    clock = _Clock(meter)
    run = _Collection(config, venv)
    shown = _Progress(config, run, evaluator, progress, on_progress)
    evaluator.on_score = shown.scored

    def evaluate(epsilon: float) -> None:
        """Submit a snapshot of the policy network; what that takes here is not training."""
        with clock.excluded():
            state = {k: v.clone() for k, v in agent.policy_network.state_dict().items()}
            evaluator.submit(
                Evaluation(
                    len(run.episodes),
                    clock.train_time_s(),
                    clock.energy_wh(),
                    train_cpu_s=clock.train_cpu_s(),
                    epsilon=epsilon,
                    state=state,
                )
            )

    evaluate(epsilon_at(config, 0))  # the policy before training (a parent's zero-shot score)
    if init is not None:
        evaluator.drain()  # the warm start depends on the zero-shot score
    # a parent that already flies this scenario explores little; one that fails explores anew
    warm = (
        init is not None and evaluator.evaluations[0].success_rate >= config.run.success_threshold
    )
    next_eval = config.run.eval_every_episodes
    while evaluator.converged is None:
        epsilon = epsilon_at(config, len(run.episodes), warm)
        if run.buffer.size >= config.dqn.learning_starts:
            # learn first: the update also gives the greedy actions of obs, from the online
            # network as it was before it (one forward pass shared)
            greedy = agent.update(run.buffer.sample(config.dqn.batch_size, rng), run.obs)
        else:
            greedy = agent.greedy(run.obs)
        if ended := run.step(greedy, epsilon, rng, clock):
            shown.ended(ended)
        if evaluator.ready():
            with clock.excluded(energy=False):
                evaluator.poll()
        if len(run.episodes) >= min(next_eval, config.run.max_episodes):
            next_eval += config.run.eval_every_episodes
            evaluate(epsilon)
            out_of_time = config.run.max_time_s and clock.train_time_s() >= config.run.max_time_s
            if len(run.episodes) >= config.run.max_episodes or out_of_time:
                break
    train_time_s, train_cpu_s = clock.train_time_s(), clock.train_cpu_s()
    reading = meter.stop()
    evaluator.drain()  # the scores still pending, up to the final policy's
    shown.close()
    return _result(
        config,
        init,
        venv,
        agent,
        evaluator,
        run.episodes,
        (train_time_s, train_cpu_s),
        reading,
        clock.excluded_wh,
        warm,
    )


def _result(
    config: TrainConfig,
    init: SavedModel | None,
    venv: UavTrajectoryVectorEnv,
    agent: DQNAgent,
    evaluator: Evaluator,
    episodes: list[EpisodeRecord],
    train_s: tuple[float, float],
    reading: EnergyReading,
    excluded_wh: float,
    warm: bool,
) -> TrainResult:
    """What a run produced (``train_s``: its training wall and CPU seconds): the model is the
    converged snapshot (a background run trained on
    while it was scored), else with keep_best the best one, else the last."""
    chosen = evaluator.chosen()
    assert chosen.state is not None  # the evaluator keeps the weights it may choose
    agent.load_weights(chosen.state)
    final, evaluations = chosen.score, evaluator.evaluations
    rm = venv.core.radio_map
    table = table_metrics(
        evaluations,
        np.array([e.reached for e in episodes]),
        config.run.success_threshold,
        config.run.gap_threshold,
    )
    metrics = RunMetrics(
        **table,
        energy_wh_per_km2=table["energy_wh"] / rm.area_km2,
        energy_method=reading.method,
        energy_measured=reading.measured,
        success_rate=final.success_rate,
        optimality_gap=final.optimality_gap,
        final_evaluation=final.to_dict(),
        episodes=len(episodes),
        train_time_s=train_s[0],
        train_cpu_s=train_s[1],
        total_energy_wh=reading.energy_wh - excluded_wh,
        gradient_updates=agent.updates,
        model_episode=chosen.episode,
        exploration="warm" if warm else "full",
        distance_weight_per_km=config.env.reward.distance_weight,
        straight_prior=config.uses_prior,
        area_km2=rm.area_km2,
    )
    state = {k: v.clone() for k, v in agent.policy_network.state_dict().items()}
    model = SavedModel(
        state_dict=state,
        model_id=new_model_id(config.env.scenario, state),
        scenario=config.env.scenario,
        parent=init.model_id if init else None,
        spec=agent.spec,
        config=config.to_dict(),
        metrics=metrics.to_dict(),
    )
    log.info(
        "trained %s: converged %s, %d episodes", model.model_id, metrics.converged, len(episodes)
    )
    return TrainResult(model, episodes, evaluations, metrics, config.run.seed)


def write_outputs(result: TrainResult, out_dir: str | Path) -> dict[str, str]:
    """model.safetensors, episodes.csv, reward_curve.png and summary.json in ``out_dir``."""
    from uavoran.plots import plot_reward_curve

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "model": str(save_model(out / "model.safetensors", result.model)),
        "episodes_csv": str(out / "episodes.csv"),
        "reward_curve": str(out / "reward_curve.png"),
        "summary": str(out / "summary.json"),
    }
    with open(files["episodes_csv"], "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(
            [
                "episode",
                "return",
                "steps",
                "reached",
                "outage_events",
                "cost",
                "epsilon",
                "energy_wh",
                "train_time_s",
            ]
        )
        for e in result.episodes:
            writer.writerow(
                [
                    e.episode,
                    f"{e.ret:.4f}",
                    e.steps,
                    int(e.reached),
                    f"{e.outage_events:.4f}",
                    f"{e.cost:.4f}",
                    f"{e.epsilon:.4f}",
                    f"{e.energy_wh:.6f}",
                    f"{e.train_time_s:.3f}",
                ]
            )
    plot_reward_curve(
        {result.model.scenario: np.array([e.ret for e in result.episodes])},
        files["reward_curve"],
        title=f"{result.model.model_id}",
    )
    result.files = files
    Path(files["summary"]).write_text(strict_json(result.summary | {"files": files}, indent=2))
    return files
