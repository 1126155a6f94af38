"""Training loop: vectorised epsilon-greedy collection, n-step replay, Dueling Double DQN,
periodic greedy evaluation against the planner, energy metering, and the run's outputs."""

from __future__ import annotations

import csv
import json
import logging
import random
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numba
import numpy as np
import torch
from tqdm import tqdm

from uavoran.agent.checkpoint import (
    SavedModel,
    check_compatible,
    check_same_q_form,
    is_base_of,
    new_model_id,
    save_model,
)
from uavoran.agent.config import TrainConfig
from uavoran.agent.convergence import Evaluation, table_metrics
from uavoran.agent.dqn import DQNAgent
from uavoran.agent.evaluation import EvaluationResult, EvaluationSet
from uavoran.agent.evaluation_process import (
    EvaluationProcess,
    can_spawn_evaluator,
    snapshot_policy,
)
from uavoran.agent.exploration import Exploration
from uavoran.agent.replay import NStepCollector, ReplayBuffer
from uavoran.energy import EnergyMeter, make_meter
from uavoran.env.vector import UavTrajectoryVectorEnv
from uavoran.errors import UserError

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
    """What a run produced."""

    model: SavedModel
    episodes: list[EpisodeRecord]
    evaluations: list[Evaluation]
    summary: dict[str, Any]
    files: dict[str, str] = field(default_factory=dict)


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


def use_cpu_threads(n: int) -> None:
    """Run torch and numba's parallel kernels (episode draws) on ``n`` threads.

    Both use the OpenMP runtime, and a numba parallel launch sets OpenMP's thread count to
    numba's own (every core by default). That silently undid ``torch.set_num_threads(1)`` at the
    first episode draw: two one-thread trainings on the 2-core VM then ran 7x slower, their
    OpenMP threads spinning against each other."""
    torch.set_num_threads(n)
    numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))


def epsilon_at(config: TrainConfig, episode: int, warm: bool = False) -> float:
    """Linear decay from ``eps_start`` to ``eps_end`` over ``eps_decay_episodes`` (``warm``:
    from ``warm_eps_start`` over ``warm_eps_decay_episodes``)."""
    start = config.warm_eps_start if warm else config.eps_start
    decay = config.warm_eps_decay_episodes if warm else config.eps_decay_episodes
    frac = min(1.0, episode / max(1, decay))
    return start + frac * (config.eps_end - start)


def train(
    config: TrainConfig,
    init: SavedModel | None = None,
    *,
    progress: bool = True,
    eval_set: EvaluationSet | None = None,
    meter_kind: str = "auto",
    on_progress: ProgressCallback | None = None,
) -> TrainResult:
    """Train from scratch, or warm-started from ``init`` (transfer learning). A warm start in
    another scenario keeps every layer but the position grid, which starts afresh (the parent's
    grid is a memory of its own city, see :meth:`DQNAgent.load_weights`); a generalist parent
    becomes the frozen base of a network that learns the city's residual
    (:func:`uavoran.agent.checkpoint.is_base_of`). A parent whose network
    has the other form (with or without the prior, see :func:`check_same_q_form`) or does not
    fit the environment is refused before anything starts.

    The greedy evaluations run in a child process on another core while training goes on
    (``config.eval_in_background``, see :mod:`uavoran.agent.evaluation_process`), except with
    a hardware energy counter, in a daemonic process, or when ``eval_set`` is given: then they
    run here, between training steps. Either way their time and energy are excluded from the
    run's training figures. A background run learns of its convergence a moment after the
    converged snapshot was taken; it stops then and keeps that snapshot as its model.

    ``on_progress`` (if given) is called after every vector step that finished episodes and
    after every evaluation, on the training thread (keep it quick)."""
    if init is not None:
        check_same_q_form(init, config)
    meter = make_meter(meter_kind)
    background = (
        config.eval_in_background
        and eval_set is None
        and not meter.measured
        and can_spawn_evaluator()
    )
    # started first: the child builds its evaluation set while this process sets up
    evaluator = EvaluationProcess(config) if background else None
    try:
        seed_everything(config.seed)
        use_cpu_threads(config.torch_threads)
        # Adam's second moments of rarely-hit weights decay into subnormal floats, which the
        # CPU handles up to ~100x slower: an update took 6 ms instead of 4 with them
        torch.set_flush_denormal(True)
        venv = UavTrajectoryVectorEnv(config.num_envs, config.env)
        obs_dim, n_actions = venv.single_observation_space.shape[0], int(venv.single_action_space.n)
        agent = DQNAgent(obs_dim, n_actions, config)
        if init is not None:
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
        if evaluator is None:
            eval_set = eval_set or EvaluationSet(config.env, config.eval_episodes, config.eval_seed)
        return _train_loop(
            config, init, venv, agent, eval_set, evaluator, meter, progress, on_progress
        )
    finally:
        if evaluator is not None:
            evaluator.close()


@dataclass
class _Snapshot:
    """The policy at one evaluation point, and its score once it is in."""

    episode: int
    train_time_s: float
    energy_wh: float
    epsilon: float
    state: dict[str, torch.Tensor]
    result: EvaluationResult | None = None


def _selection_key(result: EvaluationResult, config: TrainConfig) -> tuple[int, float, float]:
    """How ``keep_best`` ranks evaluated snapshots (the largest key wins): any that flies
    at least ``keep_best_success`` of the episodes beats any that does not; among those, the
    lower gap wins; among the others, the higher success, then the lower gap."""
    if result.success_rate >= config.keep_best_success:
        return (1, -result.optimality_gap, 0.0)
    return (0, result.success_rate, -result.optimality_gap)


MAX_PENDING_EVALUATIONS = 3
"""Snapshots the evaluation process may have queued before training waits for it (it falls
behind only while it starts up, or on a loaded machine)."""


def _train_loop(
    config: TrainConfig,
    init: SavedModel | None,
    venv: UavTrajectoryVectorEnv,
    agent: DQNAgent,
    eval_set: EvaluationSet | None,
    evaluator: EvaluationProcess | None,
    meter: EnergyMeter,
    progress: bool,
    on_progress: ProgressCallback | None,
) -> TrainResult:
    """The body of :func:`train`: collection, updates and evaluations, in this process
    (``eval_set``) or in ``evaluator``'s."""
    obs_dim, n_actions = venv.single_observation_space.shape[0], int(venv.single_action_space.n)
    rng = np.random.default_rng(config.seed)
    meter.start()
    t0 = time.perf_counter()
    explore = Exploration(config.num_envs, n_actions, config.explore_hold_steps)
    collector = NStepCollector(config.num_envs, obs_dim, config.n_step, config.gamma)
    buffer = ReplayBuffer(config.buffer_size, obs_dim)
    cost = config.env.cost

    episodes: list[EpisodeRecord] = []
    evaluations: list[Evaluation] = []
    ep_return = np.zeros(config.num_envs)
    ep_outage = np.zeros(config.num_envs)
    excluded_s = excluded_wh = 0.0
    obs, _ = venv.reset(seed=config.seed)
    bar = tqdm(
        total=config.max_episodes,
        desc=f"train {config.env.scenario}",
        unit="ep",
        disable=not progress,
        leave=False,
    )

    def report(train_time_s: float) -> None:
        if on_progress is not None:
            latest = evaluations[-1] if evaluations else None
            on_progress(TrainProgress(len(episodes), config.max_episodes, train_time_s, latest))

    snapshots: list[_Snapshot] = []  # sent to the evaluation process, not yet scored
    last: _Snapshot | None = None  # the latest scored
    best: _Snapshot | None = None  # the best so far by _selection_key
    converged_at: _Snapshot | None = None

    def note(snap: _Snapshot, result: EvaluationResult) -> None:
        """Record a score; the first converged one ends a run that stops on convergence."""
        nonlocal last, best, converged_at
        snap.result, last = result, snap
        if best is None or _selection_key(result, config) > _selection_key(best.result, config):
            best = snap
        evaluations.append(
            Evaluation(
                episode=snap.episode,
                train_time_s=snap.train_time_s,
                energy_wh=snap.energy_wh,
                success_rate=result.success_rate,
                optimality_gap=result.optimality_gap,
            )
        )
        report(snap.train_time_s)
        bar.set_postfix(
            eps=f"{snap.epsilon:.2f}",
            success=f"{result.success_rate:.2f}",
            gap=f"{result.optimality_gap:.3f}",
        )
        if config.stop_on_convergence and evaluations[-1].converged(
            config.success_threshold, config.gap_threshold
        ):
            converged_at = snap

    def fall_back(exc: RuntimeError) -> None:
        """The evaluation process failed (e.g. a script without an ``if __name__ ==
        "__main__":`` guard, which a spawned child re-runs): evaluate here from now on, the
        snapshots it had not scored first."""
        nonlocal evaluator, eval_set
        log.warning("evaluating in the training process: %s", exc)
        evaluator.close()
        evaluator = None
        eval_set = EvaluationSet(config.env, config.eval_episodes, config.eval_seed)
        while snapshots and converged_at is None:
            snap = snapshots.pop(0)
            policy = snapshot_policy(agent.spec, snap.state)
            note(snap, eval_set.evaluate(policy)[0])

    def collect(wait_for: int = 0) -> None:
        """Record the background scores that are in, waiting until at most ``wait_for`` are
        pending (none after a converged one: the run stops there)."""
        try:
            while converged_at is None and (evaluator.ready() or evaluator.pending > wait_for):
                note(snapshots.pop(0), evaluator.result())
        except RuntimeError as exc:
            fall_back(exc)

    def evaluate(epsilon: float) -> None:
        """Score the greedy policy now, or send a snapshot of it to the evaluation process.
        Whatever this takes on the training thread (all of a foreground evaluation; a snapshot
        and any wait in the background) is excluded from training time and energy."""
        nonlocal excluded_s, excluded_wh
        e_start, w_start = time.perf_counter(), meter.read().energy_wh
        snap = _Snapshot(
            len(episodes),
            e_start - t0 - excluded_s,
            w_start - excluded_wh,
            epsilon,
            {k: v.clone() for k, v in agent.policy_network.state_dict().items()},
        )
        if evaluator is not None:
            collect(wait_for=MAX_PENDING_EVALUATIONS - 1)
        if evaluator is not None:  # still: collect falls back if the child has died
            snapshots.append(snap)
            try:
                evaluator.submit(snap.state, agent.spec)
            except RuntimeError as exc:
                fall_back(exc)
        else:
            note(snap, eval_set.evaluate(agent.policy)[0])
        excluded_s += time.perf_counter() - e_start
        excluded_wh += meter.read().energy_wh - w_start

    # episode 0: the policy before training (for a transfer, the parent's zero-shot score)
    next_eval = config.eval_every_episodes
    evaluate(epsilon_at(config, 0))
    if evaluator is not None and init is not None:
        collect()  # the warm start depends on the zero-shot score
    # a parent that already flies this scenario explores little; one that fails explores anew
    warm = init is not None and evaluations[0].success_rate >= config.success_threshold
    stop = converged_at is not None
    while not stop:
        epsilon = epsilon_at(config, len(episodes), warm)
        if buffer.size >= config.learning_starts:
            # learn first: the update also gives the greedy actions of obs, from the online
            # network as it was before it (one forward pass shared)
            greedy = agent.update(buffer.sample(config.batch_size, rng), obs)
        else:
            greedy = agent.greedy(obs)
        actions = explore(greedy, epsilon, rng)
        next_obs, reward, terminated, truncated, info = venv.step(actions)
        done = terminated | truncated
        real_next = np.where(done[:, None], info["final_obs"], next_obs) if done.any() else next_obs
        explored = actions != greedy if config.n_step_cut_exploration else None
        buffer.add(
            collector.push(
                obs,
                actions,
                reward * config.reward_scale,
                real_next,
                terminated,
                truncated,
                explored,
            )
        )
        ep_return += reward
        ep_outage += info["outage"]
        obs = next_obs
        if done.any():
            now_s = time.perf_counter() - t0 - excluded_s
            energy_wh = meter.read().energy_wh - excluded_wh
            for i in np.flatnonzero(done):
                steps = int(info["steps"][i])
                episodes.append(
                    EpisodeRecord(
                        episode=len(episodes) + 1,
                        ret=float(ep_return[i]),
                        steps=steps,
                        reached=bool(terminated[i]),
                        outage_events=float(ep_outage[i]),
                        cost=cost.step_weight * steps + cost.outage_weight * float(ep_outage[i]),
                        epsilon=epsilon,
                        energy_wh=energy_wh,
                        train_time_s=now_s,
                    )
                )
            explore.end_episodes(done)
            ep_return[done] = 0.0
            ep_outage[done] = 0.0
            bar.update(int(done.sum()))
            report(now_s)
        if evaluator is not None and evaluator.ready():
            c_start = time.perf_counter()
            collect(wait_for=evaluator.pending)
            excluded_s += time.perf_counter() - c_start
        if len(episodes) >= next_eval or len(episodes) >= config.max_episodes:
            next_eval += config.eval_every_episodes
            evaluate(epsilon)
            stop = len(episodes) >= config.max_episodes or (
                bool(config.max_time_s)
                and (time.perf_counter() - t0 - excluded_s) >= config.max_time_s
            )
        stop |= converged_at is not None
    train_time_s = time.perf_counter() - t0 - excluded_s
    reading = meter.stop()
    if evaluator is not None:
        collect()  # the scores still pending, up to the final policy's
    bar.close()
    # the model is the converged snapshot (a background run trained on while it was scored),
    # else with keep_best the best one, else the last
    chosen = converged_at or (best if config.keep_best and best is not None else last)
    agent.load_weights(chosen.state)
    final = chosen.result
    rm = venv.core.radio_map
    metrics = table_metrics(
        evaluations,
        np.array([e.reached for e in episodes]),
        config.success_threshold,
        config.gap_threshold,
    )
    metrics |= {
        "energy_wh_per_km2": metrics["energy_wh"] / rm.area_km2,
        "energy_method": reading.method,
        "energy_measured": reading.measured,
        "success_rate": final.success_rate,
        "optimality_gap": final.optimality_gap,
        "final_evaluation": final.to_dict(),
        "episodes": len(episodes),
        "train_time_s": train_time_s,
        "total_energy_wh": reading.energy_wh - excluded_wh,
        "gradient_updates": agent.updates,
        "model_episode": chosen.episode,
        "exploration": "warm" if warm else "full",
        "distance_weight_per_km": config.env.reward.distance_weight,
        "straight_prior": config.uses_prior,
        "area_km2": rm.area_km2,
    }
    state = {k: v.clone() for k, v in agent.policy_network.state_dict().items()}
    model = SavedModel(
        state_dict=state,
        model_id=new_model_id(config.env.scenario, state),
        scenario=config.env.scenario,
        parent=init.model_id if init else None,
        spec=agent.spec,
        config=config.to_dict(),
        metrics=metrics,
    )
    summary = {
        "model_id": model.model_id,
        "scenario": config.env.scenario,
        "parent": model.parent,
        "seed": config.seed,
        **metrics,
        "evaluations": [asdict(e) for e in evaluations],
    }
    log.info("trained %s: %s", model.model_id, {k: summary[k] for k in ("converged", "episodes")})
    return TrainResult(model, episodes, evaluations, summary)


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
        {result.summary["scenario"]: np.array([e.ret for e in result.episodes])},
        files["reward_curve"],
        title=f"{result.model.model_id}",
    )
    result.files = files
    Path(files["summary"]).write_text(json.dumps(result.summary | {"files": files}, indent=2))
    return files
