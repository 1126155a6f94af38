"""Pre-training the planning network by distillation from the exact teacher.

Each update draws ``maps_per_update`` episodes, each in a city drawn from the pool (a start
in its launch area and the demand-identified target of its users, as the environment draws
them), and labels states on each map with the teacher's exact Q of the training reward
(:mod:`uavoran.agent.teacher`):

* half the states are free nodes drawn uniformly (each with a random last move, or none),
* half are where the network itself flies from the episode's start (DAgger: greedy, with
  ``rollout_epsilon`` random moves), so it learns the states its own mistakes lead to.

The loss is the Huber loss on all four Q-values plus ``rank_weight`` times a hinge that asks
the teacher's best move to beat every other by ``rank_margin``.

``labels="td"`` is the ablation without the teacher (reinforcement learning alone): the same
network, draws, states and loss, but each label is the one-step return of the move, the
reward the environment pays for it plus the discounted value of the node it leads to in the
network's own plan of that map (drawn with the weights of at most ``fly_every - 1`` updates
ago, as a target network's), so nothing of the exact optimum enters. Model selection uses only the
validation cities (generated cities outside the pool, and florence and san_francisco): the
test cities (env1, env2, munich, etoile) are never used for any choice.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import load, save
from torch.nn import functional as F

from uavoran.agent.evaluation import EvaluationSet
from uavoran.agent.teacher import exact_q, label, reward_map
from uavoran.agent.threads import use_cpu_threads
from uavoran.env.config import EnvConfig
from uavoran.env.core import EpisodeSampler
from uavoran.env.generated import PREFIX, PRETRAIN_POOL
from uavoran.env.presets import training_env_config
from uavoran.env.rasters import LatticeRaster
from uavoran.env.scenarios import get_scenario
from uavoran.errors import UserError
from uavoran.jsonio import strict_json
from uavoran.model.checkpoint import SavedModel, header_metadata, new_model_id, save_model
from uavoran.model.planning import MapBatch, Plan, PlanningPolicy, PlanningQNetwork, stack_plans
from uavoran.model.propagation import MOVE_SHIFTS, hover_floor, q_maps
from uavoran.model.spec import PlanningConfig, PlanningSpec
from uavoran.planner import Planner
from uavoran.speed import speed_index

VALIDATION_CITIES = tuple(f"{PREFIX}{i}" for i in range(1000, 1008)) + ("florence", "san_francisco")
"""Where pre-training chooses: generated cities outside any pool, and two real ones."""
TEST_CITIES = ("env1", "env2", "munich", "etoile")
"""Where results are reported, never chosen on."""


@dataclass(frozen=True)
class PretrainConfig:
    """Settings of a distillation run.

    Attributes:
        cities: the pool: generated cities ``gen-0`` .. ``gen-<cities - 1>``.
        updates: gradient updates.
        maps_per_update: episodes (a city, a start and a target) per update.
        states_per_map: labelled states per episode.
        dagger_fraction: the share of them from the network's own flights.
        fly_every: the episodes of this many updates are drawn and flown at once (their
            flights are at most ``fly_every - 1`` updates older than the weights).
        rollout_epsilon: random moves in those flights.
        lr: Adam learning rate.
        rank_weight: weight of the ranking hinge.
        forcing_weight: weight of the Huber loss of the Q read on the teacher's values.
        rank_margin: the margin the best move must win by [scaled reward].
        seed: seeds the draws and the initial weights.
        validate_every: updates between validations (and checkpoints).
        validation_episodes: episodes per validation city.
        validation: the validation cities.
        reward_scale: rewards are multiplied by this (the learner's).
        network: the planning network's layers and discount (which the teacher's Q shares).
        labels: ``"teacher"`` (the exact Q) or ``"td"`` (one-step returns on the network's
            own plan: reinforcement learning alone, the ablation).
    """

    cities: int = 256
    updates: int = 1500
    maps_per_update: int = 8
    states_per_map: int = 64
    dagger_fraction: float = 0.5
    fly_every: int = 4
    rollout_epsilon: float = 0.1
    lr: float = 3e-3
    rank_weight: float = 1.0
    forcing_weight: float = 1.0
    rank_margin: float = 0.02
    seed: int = 0
    validate_every: int = 500
    validation_episodes: int = 50
    validation: tuple[str, ...] = VALIDATION_CITIES
    reward_scale: float = 0.1
    network: PlanningConfig = field(default_factory=PlanningConfig)
    labels: str = "teacher"

    def __post_init__(self) -> None:
        if self.labels not in ("teacher", "td"):
            raise UserError(f"labels must be 'teacher' or 'td', not {self.labels!r}")


class City:
    """One city of the pool: its episodes, planner (lattices) and teacher tables."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.env: EnvConfig = training_env_config(name)
        scenario = get_scenario(name)
        self.radio_map = scenario.radio_map()
        self.max_steps = scenario.max_steps
        self.sampler = EpisodeSampler(scenario, self.radio_map, self.env)
        self.planner = Planner(self.radio_map, step_m=self.env.step_m)


@dataclass
class Episode:
    """One labelled map of an update."""

    city: City
    raster: LatticeRaster
    start: np.ndarray
    target: np.ndarray
    q: np.ndarray  # the teacher's (4, H, W)
    reachable: np.ndarray  # (H, W) free non-goal nodes that reach a goal


def draw_episode(city: City, rng: np.random.Generator, config: PretrainConfig) -> Episode:
    """An episode of ``city`` as the environment draws one, with the teacher's Q (with
    ``labels="td"``: none yet, :func:`td_labels` sets it; every free node not a goal is
    drawn from)."""
    starts, targets = city.sampler.draw(rng, 1)
    raster = LatticeRaster.through(city.planner, starts[0])
    goal = raster.goal(targets[0], city.env.reach_tolerance_m)
    if config.labels == "td":
        empty = np.zeros((4, *raster.shape), dtype=np.float32)
        return Episode(city, raster, starts[0], targets[0], empty, ~raster.nofly & ~goal)
    q = exact_q(raster, targets[0], city.env, config.network.gamma, config.reward_scale)
    scale = config.reward_scale
    floor = hover_floor(
        -scale * (city.env.reward.step_penalty + city.env.reward.outage_weight * raster.outage),
        scale * city.env.reward.outbound_penalty,
        config.network.gamma,
    )
    reachable = ~raster.nofly & ~goal & (q.max(axis=0) > floor + 1e-6)
    return Episode(city, raster, starts[0], targets[0], q, reachable)


def td_labels(episode: Episode, value: torch.Tensor, config: PretrainConfig) -> None:
    """Set ``episode.q`` to the one-step returns of every move on the network's values
    ``value`` ``(H, W)`` of its map: the reward the environment pays for entering the node
    (or for a refused move) plus the discounted value there."""
    e = episode
    reward, goal = reward_map(e.raster, e.target, e.city.env, config.reward_scale)
    h, w = e.raster.shape
    cont = np.where(goal, 0.0, config.network.gamma)
    r, c, f = (torch.from_numpy(a) for a in (reward, cont, ~e.raster.nofly))
    q = q_maps(
        r,
        c,
        f,
        value[:h, :w].double(),
        refuse=config.reward_scale * e.city.env.reward.outbound_penalty,
        gamma=config.network.gamma,
    )
    e.q = q.numpy().astype(np.float32)


def map_batch(episodes: list[Episode]) -> tuple[torch.Tensor, torch.Tensor]:
    """Map channels ``(M, 4, H, W)`` on one canvas and node-unit targets ``(M, 2)``."""
    shape = tuple(np.max([e.raster.shape for e in episodes], axis=0))
    maps = np.stack(
        [e.raster.channels(e.target, e.city.env.reach_tolerance_m, shape) for e in episodes]
    )
    targets = np.array(
        [
            [
                (e.target[1] - e.raster.origin_xy_m[1]) / e.raster.step_m,
                (e.target[0] - e.raster.origin_xy_m[0]) / e.raster.step_m,
            ]
            for e in episodes
        ],
        dtype=np.float32,
    )
    return torch.from_numpy(maps), torch.from_numpy(targets)


SHIFTS = np.array(MOVE_SHIFTS)


def fly(
    network: PlanningQNetwork,
    maps: torch.Tensor,
    targets: torch.Tensor,
    plan: Plan,
    episodes: list[Episode],
    rng: np.random.Generator,
    epsilon: float,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each episode flown from its start by the network (epsilon-greedy) on its ``plan`` of
    the maps: the visited nodes ``(k, 2)`` and the last move at each ``(k,)``, per episode.
    The Q is read at the visited nodes only (:meth:`PlanningQNetwork.q_from_plan`), one
    batch of every episode still in flight per step."""
    n = len(episodes)
    free = (maps[:, 1] < 0.5).numpy() & (maps[:, 3] > 0.5).numpy()
    goal = maps[:, 2].numpy() > 0.5
    nodes = np.stack([e.raster.nodes(e.start) for e in episodes])
    last = np.full(n, -1, dtype=np.int64)
    active = np.ones(n, dtype=bool)
    visited: list[list[tuple[np.ndarray, int]]] = [[] for _ in range(n)]
    with torch.no_grad():
        prepared = network.prepare(plan, maps)
        for _ in range(max(e.city.max_steps for e in episodes)):
            who = np.flatnonzero(active)
            for i in who:
                visited[i].append((nodes[i].copy(), int(last[i])))
            batch = MapBatch(
                maps,
                torch.from_numpy(who),
                torch.from_numpy(nodes[who]),
                targets,
                torch.from_numpy(last[who]),
            )
            actions = network.q_from_plan(plan, batch, prepared).argmax(dim=1).numpy()
            explore = rng.random(len(who)) < epsilon
            actions[explore] = rng.integers(4, size=int(explore.sum()))
            new = np.clip(nodes[who] + SHIFTS[actions], 0, np.array(free.shape[1:]) - 1)
            ok = free[who, new[:, 0], new[:, 1]] & (new != nodes[who]).any(axis=1)
            nodes[who] = np.where(ok[:, None], new, nodes[who])
            last[who] = np.where(ok, actions, last[who])
            active[who] = ~goal[who, nodes[who, 0], nodes[who, 1]]
            if not active.any():
                break
    return [
        (np.array([v[0] for v in path]).reshape(-1, 2), np.array([v[1] for v in path]))
        for path in visited
    ]


def sample_states(
    episode: Episode,
    flown: tuple[np.ndarray, np.ndarray],
    rng: np.random.Generator,
    config: PretrainConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """``states_per_map`` labelled states of an episode: nodes ``(k, 2)`` and last moves."""
    k_own = round(config.states_per_map * config.dagger_fraction)
    nodes_own, last_own = flown
    keep = episode.reachable[nodes_own[:, 0], nodes_own[:, 1]]
    nodes_own, last_own = nodes_own[keep], last_own[keep]
    if len(nodes_own):
        pick = rng.integers(len(nodes_own), size=min(k_own, len(nodes_own)))
        nodes_own, last_own = nodes_own[pick], last_own[pick]
    k_uniform = config.states_per_map - len(nodes_own)
    cells = np.argwhere(episode.reachable)
    uniform = cells[rng.integers(len(cells), size=k_uniform)]
    last_uniform = rng.integers(-1, 4, size=k_uniform)
    return np.concatenate([nodes_own, uniform]), np.concatenate([last_own, last_uniform])


def teacher_values(episodes: list[Episode], shape: torch.Size) -> torch.Tensor:
    """The teacher's values ``max_a Q*`` ``(M, H, W)`` on the batch's canvas (0 elsewhere)."""
    out = torch.zeros((shape[0], shape[2], shape[3]))
    for m, e in enumerate(episodes):
        h, w = e.q.shape[1:]
        out[m, :h, :w] = torch.from_numpy(e.q.max(axis=0))
    return out


def distillation_loss(
    q: torch.Tensor, labels: torch.Tensor, rank_weight: float, rank_margin: float
) -> tuple[torch.Tensor, dict[str, float]]:
    """Huber on Q plus the ranking hinge on the teacher's best move."""
    huber = F.smooth_l1_loss(q, labels, beta=0.1)
    best = labels.argmax(dim=1)
    q_best = q.gather(1, best[:, None])
    margin = torch.full_like(q, rank_margin).scatter(1, best[:, None], 0.0)
    hinge = F.relu(q + margin - q_best).amax(dim=1).mean()
    agree = (q.argmax(dim=1) == best).float().mean()
    loss = huber + rank_weight * hinge
    terms = {
        "huber": float(huber.detach()),
        "hinge": float(hinge.detach()),
        "agreement": float(agree),
    }
    return loss, terms


class Distiller:
    """A distillation run: the pool, the network, its optimizer and the draws."""

    def __init__(self, config: PretrainConfig) -> None:
        self.config = config
        torch.manual_seed(config.seed)
        self.rng = np.random.default_rng(config.seed)
        self.network = PlanningQNetwork(config.network)
        self.optimizer = torch.optim.Adam(self.network.parameters(), lr=config.lr)
        self._cities: dict[int, City] = {}
        self.updates_done = 0
        self.best: dict[str, torch.Tensor] | None = None  # weights of the best validation
        self._queue: list[tuple[Episode, tuple[np.ndarray, np.ndarray], Plan]] = []

    def city(self, i: int) -> City:
        """City ``gen-<i>`` of the pool (built on first use)."""
        if i not in self._cities:
            self._cities[i] = City(f"{PREFIX}{i}")
        return self._cities[i]

    def _fill_queue(self) -> None:
        """Draw ``maps_per_update * fly_every`` episodes with their labels, plan each on its
        own raster and fly them all with the current weights (one batch: a flight's steps
        cost the same for 8 maps as for 32), for the next ``fly_every`` updates (their plans
        are those updates' value targets, at most ``fly_every - 1`` updates old, as a target
        network's are)."""
        cfg = self.config
        picks = self.rng.integers(cfg.cities, size=cfg.maps_per_update * cfg.fly_every)
        episodes = [draw_episode(self.city(int(i)), self.rng, cfg) for i in picks]
        plans = [self.network.plan(*map_batch([e])) for e in episodes]
        if cfg.labels == "td":
            for e, p in zip(episodes, plans, strict=True):
                td_labels(e, p.value[0], cfg)
        maps, targets = map_batch(episodes)
        plan = stack_plans(plans, maps.shape[-2:])
        flown = fly(self.network, maps, targets, plan, episodes, self.rng, cfg.rollout_epsilon)
        self._queue = list(zip(episodes, flown, plans, strict=True))

    def update(self) -> dict[str, float]:
        """One gradient update; its loss terms and timings."""
        cfg = self.config
        t0 = time.process_time()
        if not self._queue:
            self._fill_queue()
        t_fly = time.process_time() - t0
        taken = [self._queue.pop() for _ in range(cfg.maps_per_update)]
        episodes = [e for e, _, _ in taken]
        flown = [f for _, f, _ in taken]
        maps, targets = map_batch(episodes)
        plan = stack_plans([p for _, _, p in taken], maps.shape[-2:])
        index, nodes, last, labels = [], [], [], []
        for m, (episode, own) in enumerate(zip(episodes, flown, strict=True)):
            n, lm = sample_states(episode, own, self.rng, cfg)
            index.append(np.full(len(n), m))
            nodes.append(n)
            last.append(lm)
            labels.append(label(episode.q, n, lm, episode.city.env, cfg.reward_scale))
        batch = MapBatch(
            maps,
            torch.from_numpy(np.concatenate(index)),
            torch.from_numpy(np.concatenate(nodes)),
            targets,
            torch.from_numpy(np.concatenate(last)),
        )
        labels_t = torch.from_numpy(np.concatenate(labels))
        q = self.network.q_from_plan(plan, batch)
        loss, terms = distillation_loss(q, labels_t, cfg.rank_weight, cfg.rank_margin)
        # teacher forcing: the same Q on the teacher's values, so the reward around each
        # state is fitted against exact continuations however wrong the own plan still is
        forced = Plan(plan.reward, plan.cont, plan.free, teacher_values(episodes, maps.shape))
        q_forced = self.network.q_from_plan(forced, batch)
        huber_forced = F.smooth_l1_loss(q_forced, labels_t, beta=0.1)
        loss = loss + cfg.forcing_weight * huber_forced
        terms["huber_forced"] = float(huber_forced.detach())
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.network.parameters(), 10.0)
        self.optimizer.step()
        self.updates_done += 1
        flown_steps = sum(len(f[0]) for f in flown)
        return {
            **terms,
            "draw_and_fly_cpu_s": t_fly,
            "update_cpu_s": time.process_time() - t0,
            "flown_steps": flown_steps,
        }


def validation_sets(config: PretrainConfig) -> dict[str, EvaluationSet]:
    """The fixed evaluation set of each validation city (the training env, launch-area
    starts, seed :data:`VALIDATION_SEED`)."""
    return {
        name: EvaluationSet(training_env_config(name), config.validation_episodes, VALIDATION_SEED)
        for name in config.validation
    }


def validate(network: PlanningQNetwork, sets: dict[str, EvaluationSet]) -> dict[str, Any]:
    """Greedy success and optimality gap (failures charged) in each validation city, and
    their means (the selection score: the mean gap)."""
    policy = PlanningPolicy(network)
    cities = {}
    for name, eval_set in sets.items():
        result, _ = eval_set.evaluate(policy)
        cities[name] = {
            "success_rate": result.success_rate,
            "optimality_gap": result.optimality_gap,
        }
    return {
        "success_rate": float(np.mean([c["success_rate"] for c in cities.values()])),
        "optimality_gap": float(np.mean([c["optimality_gap"] for c in cities.values()])),
        "cities": cities,
    }


VALIDATION_SEED = 2024
"""Seed of the validation episodes."""
STATE_FILE, MODEL_FILE, SUMMARY_FILE = "state.safetensors", "model.safetensors", "summary.json"


def planning_model(network: PlanningQNetwork, config: PretrainConfig, metrics: dict) -> SavedModel:
    """The network as a saved planning model of the pool."""
    state = {k: v.detach().clone() for k, v in network.state_dict().items()}
    scenario = f"{PRETRAIN_POOL}-{config.cities}"
    spec = PlanningSpec(
        network=config.network,
        n_actions=4,
        reach_tolerance_m=training_env_config(f"{PREFIX}0").reach_tolerance_m,
        reward_scale=config.reward_scale,
    )
    return SavedModel(
        state_dict=state,
        model_id=new_model_id(scenario, state),
        scenario=scenario,
        parent=None,
        spec=spec,
        config=config_to_dict(config),
        metrics=metrics,
    )


def save_state(path: Path, distiller: Distiller, record: dict[str, Any]) -> None:
    """Everything a resumed run needs: weights, the optimizer's moments, the draws' state and
    the record so far (one safetensors file, written atomically)."""
    tensors = {
        f"network.{k}": v.detach().clone() for k, v in distiller.network.state_dict().items()
    }
    optim = distiller.optimizer.state_dict()
    for i, moments in optim["state"].items():
        for name, value in moments.items():
            tensors[f"optim.{i}.{name}"] = torch.as_tensor(value).clone()
    if distiller.best is not None:
        tensors |= {f"best.{k}": v for k, v in distiller.best.items()}
    meta = {
        "updates_done": str(distiller.updates_done),
        "rng": json.dumps(distiller.rng.bit_generator.state),
        "record": strict_json(record),
        "config": strict_json(config_to_dict(distiller.config)),
    }
    tmp = path.with_suffix(".tmp")
    tmp.write_bytes(save(tensors, metadata=meta))
    tmp.replace(path)


def load_state(path: Path, distiller: Distiller) -> dict[str, Any]:
    """Restore :func:`save_state`'s file into ``distiller``; the record so far. A state of
    other settings is refused (but for ``updates``: a run may be extended)."""
    data = path.read_bytes()
    meta = header_metadata(data)
    saved = json.loads(meta["config"])
    wanted = json.loads(strict_json(config_to_dict(distiller.config)))
    differ = sorted(k for k in wanted if k != "updates" and saved.get(k) != wanted[k])
    if differ:
        raise UserError(
            f"{path} is the state of a run with other settings ({', '.join(differ)}): resume "
            "it with its own, or start over with --overwrite"
        )
    tensors = load(data)
    distiller.network.load_state_dict(
        {k[len("network.") :]: v for k, v in tensors.items() if k.startswith("network.")}
    )
    optim = distiller.optimizer.state_dict()
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in tensors.items():
        if key.startswith("optim."):
            _, i, name = key.split(".", 2)
            state.setdefault(int(i), {})[name] = value
    distiller.optimizer.load_state_dict({"state": state, "param_groups": optim["param_groups"]})
    best = {k[len("best.") :]: v for k, v in tensors.items() if k.startswith("best.")}
    distiller.best = best or None
    distiller.updates_done = int(meta["updates_done"])
    distiller.rng.bit_generator.state = json.loads(meta["rng"])
    return json.loads(meta["record"])


def run(config: PretrainConfig, out: Path, progress: bool = True) -> dict[str, Any]:
    """Distil for ``config.updates`` updates into ``out`` (resuming from its state file where
    one is there), validating every ``validate_every`` updates; writes the model of the best
    validation (:data:`MODEL_FILE`) and the run's summary (:data:`SUMMARY_FILE`)."""
    from tqdm import tqdm

    # its kernels are small: on one thread they ran 2x faster than on two on 2 cores
    use_cpu_threads(1)
    out.mkdir(parents=True, exist_ok=True)
    distiller = Distiller(config)
    state_path = out / STATE_FILE
    record: dict[str, Any] = {"validations": [], "train_cpu_s": 0.0, "validation_cpu_s": 0.0}
    if state_path.exists():
        record = load_state(state_path, distiller)
    sets = validation_sets(config)
    speed = speed_index()
    bar = tqdm(
        total=config.updates,
        initial=distiller.updates_done,
        disable=not progress,
        desc="pretrain",
        unit="update",
    )
    terms: dict[str, float] = {}
    while distiller.updates_done < config.updates:
        t0 = time.process_time()
        terms = distiller.update()
        record["train_cpu_s"] += time.process_time() - t0
        bar.update(1)
        bar.set_postfix(huber=f"{terms['huber']:.3f}", agree=f"{terms['agreement']:.2f}")
        done = distiller.updates_done
        if done % config.validate_every == 0 or done == config.updates:
            t0 = time.process_time()
            scores = validate(distiller.network, sets)
            record["validation_cpu_s"] += time.process_time() - t0
            best = min((v["optimality_gap"] for v in record["validations"]), default=np.inf)
            record["validations"].append({"updates": done, **scores, **terms})
            if scores["optimality_gap"] < best:
                distiller.best = {
                    k: v.detach().clone() for k, v in distiller.network.state_dict().items()
                }
                record["best_updates"] = done
            save_state(state_path, distiller, record)
    bar.close()
    network = PlanningQNetwork(config.network)
    network.load_state_dict(distiller.best or distiller.network.state_dict())
    best_row = next(v for v in record["validations"] if v["updates"] == record.get("best_updates"))
    metrics = {
        "best_updates": record["best_updates"],
        "validation": best_row,
        "train_cpu_s": record["train_cpu_s"],
        "validation_cpu_s": record["validation_cpu_s"],
        "speed_index": speed,
    }
    model = planning_model(network, config, metrics)
    save_model(out / MODEL_FILE, model)
    summary = {
        "model_id": model.model_id,
        "updates": distiller.updates_done,
        "labelled_states": distiller.updates_done * config.maps_per_update * config.states_per_map,
        "cpu_s": record["train_cpu_s"] + record["validation_cpu_s"],
        **metrics,
        "validations": record["validations"],
        "config": config_to_dict(config),
    }
    write_json(out / SUMMARY_FILE, summary)
    return summary


def config_to_dict(config: PretrainConfig) -> dict[str, Any]:
    """JSON-able form."""
    return asdict(config)


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Strict JSON to ``path``."""
    path.write_text(strict_json(data, indent=2))
