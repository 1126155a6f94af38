"""The planning Q-network: a learned reward over the city's map, propagated into values.

1. **Reward.** The cost of entering node ``y`` is a learned step cost, modulated by a small
   convolutional encoder of the map around it (outage, no-fly, validity; see
   :data:`uavoran.env.rasters.CHANNELS`; its output layer starts at zero), plus a learned rate
   times the node's outage; the distance to the target is charged at a learned rate per km,
   and the goal nodes (the map's target channel) end a flight:
   ``R(y) = -(softplus(step + enc(y)) + w_o outage(y) + w_d d(y))``, every rate positive
   (softplus), so ``R <= 0`` as propagation needs. The training reward is of this form
   (eq. 7 with the eq. 1 cost inside), which the encoder corrects where the map says more.
2. **Propagation.** The exact values of that reward over the 4-move lattice
   (:func:`uavoran.model.propagation.propagate`: every Bellman iteration the map needs, however
   large, in milliseconds). Computed once per (map, target, weights): acting reads a table of
   every node's Q (:func:`q_tables`, :class:`PlanningPolicy`). Learning treats the values as
   targets, as temporal-difference learning does: the gradient reaches the reward of the
   node and its neighbours, which the encoder recomputes around each state.
3. **Head.** The planning ``Q(x, a) = R(y) + cont(y) V(y)`` at the UAV's node (a refused move
   stays: ``R(x) - refuse + gamma V(x)``), plus a small dueling correction that reads the
   planning advantages, the map's fine patch around the UAV and the last move (its output
   layer starts at zero: an untrained head adds nothing).

Everything is a function of the map, the UAV's node, the target and the last move
(:class:`MapBatch`): no position on any map is learned, so one network flies any city.
"""

from __future__ import annotations

import hashlib
import threading
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from uavoran.errors import UserError
from uavoran.model.acting import EnvReader
from uavoran.model.checkpoint import SavedModel
from uavoran.model.propagation import MOVE_SHIFTS, propagate, q_maps
from uavoran.model.residual import ResidualMaps, canvas_key
from uavoran.model.spec import PlanningConfig, PlanningSpec


@dataclass
class MapBatch:
    """States over a few maps: what the planning network reads.

    Attributes:
        maps: ``(M, 4, H, W)`` float32, the map channels (one per distinct map and target).
        index: ``(B,)`` int64, the map of each state.
        nodes: ``(B, 2)`` int64, the UAV's node ``(b, a)`` on its map.
        targets: ``(M, 2)`` float32, each map's target in node units ``(b, a)`` (fractional).
        last_move: ``(B,)`` int64, the last move made (-1: none yet).
    """

    maps: torch.Tensor
    index: torch.Tensor
    nodes: torch.Tensor
    targets: torch.Tensor
    last_move: torch.Tensor


@dataclass
class Plan:
    """The planning network's view of each map ``(M, H, W)`` (no gradients): reward of entering
    each node, continuation, free nodes and the propagated values. ``residual``: a correction
    of the reward learned in the city flown (:meth:`PlanningQNetwork.replan`), included in
    ``reward`` and ``value``; None without one."""

    reward: torch.Tensor
    cont: torch.Tensor
    free: torch.Tensor
    value: torch.Tensor
    residual: torch.Tensor | None = None


def stack_plans(plans: list[Plan], canvas: tuple[int, ...]) -> Plan:
    """Single-map plans (each on its own raster) as one plan on ``canvas`` ``(H, W)``: each
    in the lower-left corner, the rest neither free nor worth anything."""

    def stacked(field: str, dtype: torch.dtype) -> torch.Tensor:
        out = torch.zeros((len(plans), *canvas), dtype=dtype)
        for m, p in enumerate(plans):
            t = getattr(p, field)[0]
            out[m, : t.shape[0], : t.shape[1]] = t
        return out

    if any(p.residual is not None for p in plans):
        raise ValueError("stack plans before a residual is added")
    return Plan(
        stacked("reward", plans[0].reward.dtype),
        stacked("cont", plans[0].cont.dtype),
        stacked("free", torch.bool),
        stacked("value", plans[0].value.dtype),
    )


@dataclass
class Prepared:
    """A plan's canvases padded for :meth:`PlanningQNetwork.q_from_plan`: the encoder's
    inputs, the values, continuations and free nodes, and the head's outage/no-fly patches."""

    inputs: torch.Tensor
    value: torch.Tensor
    cont: torch.Tensor
    free: torch.Tensor
    patches: torch.Tensor
    residual: torch.Tensor | None = None


_PAD_VALUES = (0.0, 1.0, 0.0)
"""Outside the canvas: no outage, no-fly, not valid (the encoder's inputs)."""


def _padded(maps: torch.Tensor, pad: int) -> torch.Tensor:
    """The encoder's inputs (outage, no-fly, valid) ``(M, 3, H + 2 pad, W + 2 pad)``."""
    channels = [
        F.pad(maps[:, c : c + 1], (pad,) * 4, value=v)
        for c, v in zip((0, 1, 3), _PAD_VALUES, strict=True)
    ]
    return torch.cat(channels, dim=1)


class PlanningQNetwork(nn.Module):
    """``Q(state, a)`` from the map by value propagation (module docstring)."""

    def __init__(self, config: PlanningConfig, n_actions: int = 4) -> None:
        super().__init__()
        if n_actions != len(MOVE_SHIFTS):
            raise ValueError("the planning network flies the 4-move lattice")
        self.config = config
        layers: list[nn.Module] = []
        width = 3
        for c in config.encoder_channels:
            layers += [nn.Conv2d(width, c, 3), nn.ReLU()]
            width = c
        out = nn.Conv2d(width, 1, 1)
        nn.init.zeros_(out.weight)
        assert out.bias is not None
        nn.init.zeros_(out.bias)
        layers.append(out)
        self.encoder = nn.Sequential(*layers)
        # the cost of entering a node: softplus(step + encoder) + outage rate * outage, in
        # reward units (the encoder's output layer starts at zero)
        self.step_raw = nn.Parameter(torch.tensor(-2.2))
        self.outage_raw = nn.Parameter(torch.tensor(0.0))
        self.reach = len(config.encoder_channels)  # the encoder reads this many nodes around
        # softplus(raw) per km of distance and per refused move, in reward units
        self.distance_rate = nn.Parameter(torch.tensor(-1.5))
        self.refuse_raw = nn.Parameter(torch.tensor(-2.2))
        side = 2 * config.patch_radius + 1
        # the head's first layer: weights over the outage and no-fly patch around the node
        # (a convolution over the whole map for a Q table), the planning advantages and the
        # last move
        self.head_patch = nn.Conv2d(2, config.head_hidden, side)
        self.head_state = nn.Linear(4 + 4, config.head_hidden, bias=False)
        self.head_out = nn.Linear(config.head_hidden, 1 + n_actions)
        nn.init.zeros_(self.head_out.weight)
        nn.init.zeros_(self.head_out.bias)

    # ------------------------------------------------------------------ the reward
    @property
    def refuse(self) -> torch.Tensor:
        """The learned extra cost of a refused move."""
        return F.softplus(self.refuse_raw)

    def _distance_km(self, b: torch.Tensor, a: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Distance [km] of nodes ``(b, a)`` to targets (broadcast, node units)."""
        db, da = b - target[..., 0], a - target[..., 1]
        if self.config.distance_metric == "manhattan":
            return (db.abs() + da.abs()) * self.config.step_m / 1000.0
        return torch.hypot(db, da) * self.config.step_m / 1000.0

    def _cost(self, inputs: torch.Tensor, pad: int) -> torch.Tensor:
        """The cost of entering each node of padded encoder inputs ``(M, 3, h, w)``:
        ``(M, h - 2 pad, w - 2 pad)`` (``pad`` >= the encoder's reach)."""
        residual = self.encoder(inputs)[:, 0]
        trim = pad - self.reach
        if trim:
            residual = residual[:, trim:-trim, trim:-trim]
        outage = inputs[:, 0, pad:-pad, pad:-pad]
        return F.softplus(self.step_raw + residual) + F.softplus(self.outage_raw) * outage

    def _reward(self, cost: torch.Tensor, distance_km: torch.Tensor) -> torch.Tensor:
        return -(cost + F.softplus(self.distance_rate) * distance_km)

    def plan(self, maps: torch.Tensor, targets: torch.Tensor) -> Plan:
        """The exact values of the learned reward on maps ``(M, 4, H, W)`` (no gradients)."""
        with torch.no_grad():
            cost = self._cost(_padded(maps, self.reach), self.reach)
            h, w = maps.shape[-2:]
            b = torch.arange(h, dtype=maps.dtype).view(1, h, 1)
            a = torch.arange(w, dtype=maps.dtype).view(1, 1, w)
            reward = self._reward(cost, self._distance_km(b, a, targets.view(-1, 1, 1, 2)))
            goal = maps[:, 2] > 0.5
            free = (maps[:, 1] < 0.5) & (maps[:, 3] > 0.5)
            cont = torch.where(goal, 0.0, self.config.gamma).to(reward.dtype)
        return Plan(reward, cont, free, self._values(reward, cont, free))

    def _values(self, reward: torch.Tensor, cont: torch.Tensor, free: torch.Tensor) -> torch.Tensor:
        """The propagated values ``(M, H, W)`` of a reward on maps (numba, per map)."""
        refuse, gamma = float(self.refuse.detach()), self.config.gamma
        value = np.stack(
            [
                propagate(r, c, f, refuse, gamma)
                for r, c, f in zip(
                    reward.double().numpy(), cont.double().numpy(), free.numpy(), strict=True
                )
            ]
        )
        return torch.from_numpy(value).to(reward.dtype)

    # ------------------------------------------------------------------ acting
    def prepare(self, plan: Plan, maps: torch.Tensor) -> Prepared:
        """The padded canvases :meth:`q_from_plan` reads, built once per plan."""
        r = self.config.patch_radius
        outage = F.pad(maps[:, :1], (r,) * 4, value=0.0)
        nofly = F.pad(maps[:, 1:2], (r,) * 4, value=1.0)  # off the map: blocked
        return Prepared(
            inputs=_padded(maps, self.reach + 1),
            value=F.pad(plan.value, (1,) * 4),
            cont=F.pad(plan.cont, (1,) * 4),
            free=F.pad(plan.free, (1,) * 4),
            patches=torch.cat([outage, nofly], dim=1),
            residual=None if plan.residual is None else F.pad(plan.residual, (1,) * 4),
        )

    def replan(self, plan: Plan, residual: torch.Tensor) -> Plan:
        """``plan`` with ``residual`` ``(M, H, W)`` added to the reward of entering each node
        (must keep it <= 0) and the values propagated again."""
        with torch.no_grad():
            base = plan.reward if plan.residual is None else plan.reward - plan.residual
            reward = base + residual.to(base.dtype)
            value = self._values(reward, plan.cont, plan.free)
        return Plan(reward, plan.cont, plan.free, value, residual)

    def q_from_plan(
        self, plan: Plan, batch: MapBatch, prepared: Prepared | None = None
    ) -> torch.Tensor:
        """``Q`` ``(B, 4)`` of the batch's states on their maps' plans, differentiable in
        every weight: the reward of the node and its neighbours is recomputed around each state
        (the values are the plan's, as targets are in temporal-difference learning).
        ``prepared``: :meth:`prepare` of this plan and the batch's maps, where reused."""
        cfg = self.config
        pre = self.prepare(plan, batch.maps) if prepared is None else prepared
        m, b, a = batch.index, batch.nodes[:, 0], batch.nodes[:, 1]
        # the encoder on the (2 reach + 3)-wide crop around each node gives the cost of the
        # node and its 8 neighbours
        side = 2 * (self.reach + 1) + 1
        rows = (b[:, None] + torch.arange(side)[None, :])[:, :, None]
        cols = (a[:, None] + torch.arange(side)[None, :])[:, None, :]
        crops = pre.inputs[m[:, None, None], :, rows, cols].permute(0, 3, 1, 2)  # (B, 3, s, s)
        cost = self._cost(crops, self.reach)  # (B, 3, 3): nodes b-1..b+1, a-1..a+1
        targets = batch.targets[m]
        value, cont, free = pre.value, pre.cont, pre.free

        def reward_at(db: int, da: int) -> torch.Tensor:
            d = self._distance_km((b + db).to(targets.dtype), (a + da).to(targets.dtype), targets)
            r = self._reward(cost[:, 1 + db, 1 + da], d)
            if pre.residual is not None:
                r = r + pre.residual[m, b + 1 + db, a + 1 + da]
            return r

        here_r = reward_at(0, 0)
        stay = here_r - self.refuse + cfg.gamma * value[m, b + 1, a + 1]
        q = []
        for db, da in MOVE_SHIFTS:
            yb, ya = b + 1 + db, a + 1 + da
            entry = reward_at(db, da) + cont[m, yb, ya] * value[m, yb, ya]
            q.append(torch.where(free[m, yb, ya], entry, stay))
        q_plan = torch.stack(q, dim=1)
        # the head: the patch around the node, the planning advantages, the last move
        patch_side = 2 * cfg.patch_radius + 1
        both = pre.patches
        prow = (b[:, None] + torch.arange(patch_side)[None, :])[:, :, None]
        pcol = (a[:, None] + torch.arange(patch_side)[None, :])[:, None, :]
        patch = both[m[:, None, None], :, prow, pcol].permute(0, 3, 1, 2)  # (B, 2, s, s)
        from_patch = F.linear(
            patch.flatten(1), self.head_patch.weight.flatten(1), self.head_patch.bias
        )
        last = F.one_hot(batch.last_move.clamp(min=0), 4).to(q_plan.dtype)
        last = last * (batch.last_move >= 0).to(q_plan.dtype)[:, None]
        advantage = q_plan - q_plan.amax(dim=1, keepdim=True)
        hidden = F.relu(from_patch + self.head_state(torch.cat([advantage, last], dim=1)))
        out = self.head_out(hidden)
        correction = out[:, :1] + out[:, 1:] - out[:, 1:].mean(dim=1, keepdim=True)
        return q_plan + correction

    def forward(self, batch: MapBatch) -> torch.Tensor:
        """``Q`` ``(B, 4)``: plan every map of the batch, then read each state's Q."""
        return self.q_from_plan(self.plan(batch.maps, batch.targets), batch)


LAST_MOVES = 5
"""The last-move cases a Q table holds: none yet (-1), then each of the four moves."""


def q_tables(
    network: PlanningQNetwork, maps: torch.Tensor, targets: torch.Tensor, plan: Plan | None = None
) -> np.ndarray:
    """Greedy-time Q of every node of maps ``(M, 4, H, W)``: ``(M, LAST_MOVES, 4, H, W)``
    float32, indexed by ``last_move + 1`` (no gradients). The same numbers as
    :meth:`PlanningQNetwork.q_from_plan`, computed densely over the rasters (from ``plan``
    where the maps' plan is at hand)."""
    cfg = network.config
    with torch.no_grad():
        plan = network.plan(maps, targets) if plan is None else plan
        q_plan = q_maps(plan.reward, plan.cont, plan.free, plan.value, network.refuse, cfg.gamma)
        advantage = q_plan - q_plan.amax(dim=1, keepdim=True)  # (M, 4, H, W)
        w_state = network.head_state.weight  # (hidden, 8)
        r = cfg.patch_radius
        outage = F.pad(maps[:, :1], (r,) * 4, value=0.0)
        nofly = F.pad(maps[:, 1:2], (r,) * 4, value=1.0)
        base = network.head_patch(torch.cat([outage, nofly], dim=1))
        base = base + torch.einsum("ks,mshw->mkhw", w_state[:, :4], advantage)
        tables = []
        for last in range(-1, 4):
            hidden = base if last < 0 else base + w_state[:, 4 + last].view(1, -1, 1, 1)
            out = torch.einsum("ok,mkhw->mohw", network.head_out.weight, F.relu(hidden))
            out = out + network.head_out.bias.view(1, -1, 1, 1)
            tables.append(q_plan + out[:, :1] + out[:, 1:] - out[:, 1:].mean(dim=1, keepdim=True))
    return torch.stack(tables, dim=1).numpy()


class PlanningPolicy(EnvReader):
    """Greedy actions of a planning network over map observations.

    The Q of every node is computed once per (map, target) (:func:`q_tables`) and kept in a
    cache of ``capacity`` maps, so acting is a lookup. The cache may be filled from another
    thread (:meth:`prepare`) while this one acts. Observations are the registered env's
    ``Dict`` (one UAV), or duck-typed map observations of many: ``keys``, ``maps(which)``,
    ``targets``, ``index``, ``nodes`` and ``last_move`` as
    :class:`uavoran.env.map_observation.MapObservation` has them.
    """

    reads_map = True
    """Evaluations give it map observations (:class:`~uavoran.env.map_observation.MapObserver`)."""

    def __init__(
        self,
        network: PlanningQNetwork,
        capacity: int = 256,
        model_id: str = "",
        residuals: ResidualMaps | None = None,
    ) -> None:
        self.network = network  # read under no_grad (no layer acts differently in training)
        self.capacity = capacity
        self.model_id = model_id
        self.residuals = residuals or ResidualMaps()
        self._tables: dict[str, np.ndarray] = {}
        self._lock = threading.Lock()

    @classmethod
    def of(cls, model: SavedModel) -> PlanningPolicy:
        """The greedy policy of a saved planning model (rebuilt from its own spec)."""
        if not isinstance(model.spec, PlanningSpec):
            raise UserError(f"model {model.model_id} is not a planning network")
        network = PlanningQNetwork(model.spec.network, model.spec.n_actions)
        try:
            network.load_state_dict(model.state_dict)
        except RuntimeError as exc:
            raise UserError(f"model {model.model_id} does not fit its own spec: {exc}") from None
        residuals = ResidualMaps({k: v.numpy() for k, v in model.residuals.items()})
        return cls(network, model_id=model.model_id, residuals=residuals)

    @property
    def step_m(self) -> float:
        """The lattice step the network plans on [m]."""
        config: PlanningConfig = self.network.config
        return float(config.step_m)

    @property
    def env_kwargs(self) -> dict[str, object]:
        """The map observation, on the lattice this network plans on."""
        return {"observation": "map", "step_m": self.step_m}

    def clear(self) -> None:
        """Forget every cached table (after the weights changed)."""
        with self._lock:
            self._tables.clear()

    def has_table(self, key: str) -> bool:
        """Whether the Q table of the map observation key ``key`` is cached."""
        with self._lock:
            return key in self._tables

    def prepare(self, obs) -> None:
        """Compute and cache the Q table of every map of a map observation not cached yet."""
        for m in range(len(obs.keys)):
            self._cached(obs.keys[m], lambda m=m: self.table(obs, m))

    def _cached(self, key: str, build) -> np.ndarray:
        """The cached table of ``key``, built by ``build()`` (outside the lock) if missing."""
        with self._lock:
            table = self._tables.get(key)
        if table is None:
            table = build()
            with self._lock:
                if key not in self._tables and len(self._tables) >= self.capacity:
                    self._tables.pop(next(iter(self._tables)))
                self._tables[key] = table
        return table

    def table(self, obs, m: int) -> np.ndarray:
        """The Q table ``(LAST_MOVES, 4, H, W)`` of map ``m`` of a map observation (planned
        with the residual of its raster, if any)."""
        maps = torch.from_numpy(obs.maps([m]))
        target = torch.from_numpy(obs.targets[m]).view(1, 2)
        return self._tables_of(maps, target, obs.raster_keys[m])

    def _tables_of(self, maps: torch.Tensor, target: torch.Tensor, key: str) -> np.ndarray:
        plan = None
        if key in self.residuals.maps:
            plan = self.network.plan(maps, target)
            plan = self.network.replan(plan, self.residuals.of([key], maps.shape[-2:]))
        return q_tables(self.network, maps, target, plan)[0]

    def q_values(self, obs) -> np.ndarray:
        """``Q`` ``(n, 4)`` of every UAV of a map observation."""
        out = np.empty((len(obs.index), 4), dtype=np.float32)
        for m, key in enumerate(obs.keys):
            table = self._cached(key, lambda m=m: self.table(obs, m))
            rows = np.flatnonzero(obs.index == m)
            if rows.size:
                b, a = obs.nodes[rows, 0], obs.nodes[rows, 1]
                out[rows] = table[obs.last_move[rows] + 1, :, b, a]
        return out

    def dict_q_values(self, obs: dict) -> np.ndarray:
        """``Q`` ``(4,)`` of one ``Dict`` observation of the registered env
        (:class:`uavoran.env.trajectory.MapView`)."""
        maps = np.ascontiguousarray(obs["map"], dtype=np.float32)
        target = np.asarray(obs["target"], dtype=np.float32)
        digest = hashlib.blake2b(maps.tobytes(), digest_size=12)
        digest.update(target.tobytes())
        key = digest.hexdigest()
        table = self._cached(
            key,
            lambda: self._tables_of(
                torch.from_numpy(maps[None]), torch.from_numpy(target).view(1, 2), canvas_key(maps)
            ),
        )
        b, a = np.asarray(obs["node"], dtype=np.int64)
        return table[int(obs["last_move"]), :, b, a]

    def __call__(self, obs) -> np.ndarray | int:
        """Greedy actions: ``(n,)`` for a map observation of many UAVs; one ``int`` for one
        ``Dict`` observation of the registered env (``env.step`` takes it)."""
        if isinstance(obs, dict):
            return int(self.dict_q_values(obs).argmax())
        return self.q_values(obs).argmax(axis=1)
