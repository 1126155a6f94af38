"""Batched UAV trajectory dynamics shared by the single and the vector environment.

All state lives in arrays with one row per UAV, and every step is a handful of numpy calls
over all UAVs at once (no Python loop per UAV).

Two radio maps per city (:mod:`uavoran.radio.map_error`): the map the UAV is **given**, the
scenario's (:attr:`TrajectoryCore.given_maps`, also :attr:`~TrajectoryCore.radio_maps`),
which the observations' outage patches read; and the **true** map
(:attr:`TrajectoryCore.true_maps`), the scenario's with the env's map error applied, whose
outage the steps charge (rewards, ``outage``) and evaluations score. Without a map error
they are the same map objects. A core may be given other maps than the scenario's (a twin's
map fused from flights, :mod:`uavoran.radio.fusion`): the UAV sees those, while the truth
still derives from the scenario's map, the prediction.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from uavoran.demand import best_candidates
from uavoran.env.config import EnvConfig
from uavoran.env.generated import pool_names
from uavoran.env.scenarios import Scenario, get_scenario
from uavoran.errors import UserError
from uavoran.lattice import MOVES, OFFSET_CLIP, OFFSET_INDEX, REVERSE
from uavoran.radio.map_error import MapError, true_map
from uavoran.radio.radiomap import RadioMap


def map_error_of(config: EnvConfig, scenario: Scenario) -> MapError:
    """The map error ``config`` flies ``scenario`` with: each of its ``map_error_*`` settings,
    where None the scenario's (:attr:`Scenario.map_error`), else no error (0 dB, 50 m,
    seed 0)."""
    own = scenario.map_error or MapError()
    return MapError(
        db=own.db if config.map_error_db is None else float(config.map_error_db),
        corr_m=own.corr_m if config.map_error_corr_m is None else float(config.map_error_corr_m),
        seed=own.seed if config.map_error_seed is None else int(config.map_error_seed),
    )


class EpisodeSampler:
    """Draws episode starts and demand-identified targets, in vectorised blocks.

    Starts are free cell centres in the launch area; each episode draws M users uniformly in
    the target area and its target is the free cell centre of the target area that serves the
    most of them (:func:`uavoran.demand.best_candidates`).
    """

    def __init__(self, scenario: Scenario, radio_map: RadioMap, config: EnvConfig, block: int = 64):
        xs, ys = radio_map.cell_centers_m()
        gx, gy = np.meshgrid(xs, ys)
        centers = np.stack([gx, gy], axis=-1)
        free = ~radio_map.nofly
        self.starts_m = centers[free & scenario.launch_area.contains(centers)]
        self.free_m = centers[free]
        self.candidates_m = centers[free & scenario.target_area.contains(centers)]
        if len(self.starts_m) == 0 or len(self.candidates_m) == 0:
            raise UserError(f"scenario {scenario.name!r}: launch or target area has no free cell")
        self.scenario = scenario
        self.config = config
        self.block = block
        self.radius_m = config.demand.link.service_radius_m(
            radio_map.altitude_m, config.demand.sinr_threshold_db
        )
        self._queue: list[tuple[np.ndarray, np.ndarray]] = []

    def draw(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``n`` episodes: starts ``(n, 2)`` and targets ``(n, 2)`` [m]."""
        while sum(len(s) for s, _ in self._queue) < n:
            m = max(self.block, n)
            starts = self.starts_m[rng.integers(len(self.starts_m), size=m)]
            if self.config.exploring_start_fraction:
                anywhere = rng.random(m) < self.config.exploring_start_fraction
                starts[anywhere] = self.free_m[rng.integers(len(self.free_m), size=anywhere.sum())]
            users = self.scenario.target_area.sample(rng, (m, self.config.n_users))
            best, _ = best_candidates(users, self.candidates_m, self.radius_m)
            self._queue.append((starts, self.candidates_m[best]))
        starts = np.concatenate([s for s, _ in self._queue])
        targets = np.concatenate([t for _, t in self._queue])
        self._queue = [(starts[n:], targets[n:])] if len(starts) > n else []
        return starts[:n], targets[:n]

    def reset_queue(self) -> None:
        """Forget pre-drawn episodes (after re-seeding)."""
        self._queue = []


class TrajectoryCore:
    """State and dynamics of ``n`` UAVs flying one scenario, or a pool of cities.

    ``config.scenario`` names one scenario or a pool (:func:`uavoran.env.generated.pool_names`):
    in a pool every episode flies a city drawn uniformly at random, and the per-city arrays
    (outage, no-fly, the patch layers) are stacked on a common canvas, cells outside a city
    being blocked, so a step is still a handful of numpy calls over every UAV.

    Attributes:
        given_maps: per city, the radio map the UAV is given (the scenario's); the outage
            patches of :meth:`observe` read it. :attr:`radio_maps` is the same list, and
            :attr:`radio_map` its first map.
        true_maps: per city, the true map (the given one with :attr:`map_errors` applied; the
            given map itself without an error), whose outage :meth:`step` and
            :meth:`outage_at` return.
        map_errors: per city, the map error flown (:func:`map_error_of`).

    Args:
        config: the environment.
        n: UAVs flown at once.
        given_maps: per city, the map the UAV is given in place of the scenario's (on its
            grid, no-fly cells kept); the true maps still derive from the scenario's.
    """

    def __init__(self, config: EnvConfig, n: int, given_maps: list[RadioMap] | None = None):
        self.config = config
        names = pool_names(config.scenario)
        self.scenarios = [get_scenario(name) for name in names]
        predictions = [s.radio_map() for s in self.scenarios]
        self.map_errors = [map_error_of(config, s) for s in self.scenarios]
        self.true_maps = [
            true_map(rm, error) for rm, error in zip(predictions, self.map_errors, strict=True)
        ]
        self.given_maps = predictions if given_maps is None else list(given_maps)
        self._maps_given_apart = given_maps is not None
        if len(self.given_maps) != len(predictions) or any(
            g.shape != p.shape or not np.array_equal(g.nofly, p.nofly)
            for g, p in zip(self.given_maps, predictions, strict=False)
        ):
            raise UserError(
                f"the maps given must be one per city of {config.scenario!r}, each on its "
                "city's grid with its no-fly cells"
            )
        self.radio_maps = self.given_maps
        self.scenario, self.radio_map = self.scenarios[0], self.radio_maps[0]
        self.n = n
        self.samplers = [
            EpisodeSampler(s, rm, config)
            for s, rm in zip(self.scenarios, self.radio_maps, strict=True)
        ]
        self.sampler = self.samplers[0]
        self._max_steps = np.array([config.max_steps or s.max_steps for s in self.scenarios])
        self.max_steps = int(self._max_steps.max())
        cells = {rm.cell_size_m for rm in self.radio_maps}
        if len(cells) > 1:
            raise UserError(f"a pool of cities needs one cell size, not {sorted(cells)} m")
        self._cell = cells.pop()
        self._origin = np.array([rm.origin_m for rm in self.radio_maps])
        self._shape = np.array([rm.shape for rm in self.radio_maps])  # (ny, nx) per city
        ny, nx = self._shape.max(axis=0)
        self._nofly = np.ones((len(names), ny, nx), dtype=bool)
        self._outage = np.zeros((len(names), ny, nx))
        for c, rm in enumerate(self.true_maps):
            self._nofly[c, : rm.shape[0], : rm.shape[1]] = rm.nofly
            self._outage[c, : rm.shape[0], : rm.shape[1]] = rm.outage
        self.area_km2 = float(np.mean([rm.area_km2 for rm in self.radio_maps]))
        # patch sampling: one box-filtered copy of the given outage map per patch scale, padded
        # with "blocked" = 1, read through integer cell offsets in a single gather
        half = config.patch_cells // 2
        dy, dx = [], []
        for spacing_m in config.patch_spacings_m:
            offsets = np.rint(np.arange(-half, half + 1) * spacing_m / self._cell).astype(np.int64)
            oy, ox = np.meshgrid(offsets, offsets, indexing="ij")
            dy.append(oy.ravel())
            dx.append(ox.ravel())
        patched = config.observation != "position"
        self._pad = int(max(np.abs(d).max() for d in dy)) if patched else 0
        scales = len(config.patch_spacings_m) if patched else 0
        self._padded = np.ones(
            (len(names), scales, ny + 2 * self._pad, nx + 2 * self._pad), dtype=np.float32
        )
        for c, rm in enumerate(self.radio_maps):
            blocked = np.where(rm.nofly, 1.0, rm.outage.astype(np.float64))
            for k, spacing_m in enumerate(config.patch_spacings_m[:scales]):
                box = 2 * round(spacing_m / (2 * self._cell)) + 1
                smooth = ndimage.uniform_filter(blocked, box, mode="constant", cval=1.0)
                p = self._pad
                self._padded[c, k, p : p + rm.shape[0], p : p + rm.shape[1]] = np.clip(
                    smooth, 0.0, 1.0
                )
        self._patch_scale = np.repeat(np.arange(len(dy)), config.patch_cells**2)
        self._patch_dy, self._patch_dx = np.concatenate(dy), np.concatenate(dx)
        self.city = np.zeros(n, dtype=np.int64)
        self.pos = np.zeros((n, 2))
        self.target = np.zeros((n, 2))
        self.steps = np.zeros(n, dtype=np.int64)
        self.last_move = np.full(n, -1, dtype=np.int64)
        if config.reward.reversal_penalty and not (config.observe_last_move and patched):
            raise UserError(
                "reward.reversal_penalty needs observe_last_move with a patch observation "
                "(the reward must depend only on what the agent observes)"
            )
        n_patch = len(config.patch_spacings_m) * config.patch_cells**2
        n_last = 4 if config.observe_last_move else 0
        head = {"position": 4, "patch": 8, "egocentric": 4, "map": 4}[config.observation]
        self.obs_dim = head if config.observation == "position" else head + n_patch + n_last

    @property
    def has_map_error(self) -> bool:
        """Whether any city's true map differs from its given map (a map error, or maps given
        in place of the scenario's)."""
        return self._maps_given_apart or any(error.active for error in self.map_errors)

    # ------------------------------------------------------------------ spaces
    def observation_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Low and high bounds of one observation."""
        low = np.zeros(self.obs_dim, dtype=np.float32)
        high = np.ones(self.obs_dim, dtype=np.float32)
        offset = self.offset_index
        if offset is not None:
            low[offset : offset + 4], high[offset : offset + 4] = -OFFSET_CLIP, OFFSET_CLIP
            low[offset + 2 : offset + 4], high[offset + 2 : offset + 4] = -1.0, 1.0
        return low, high

    @property
    def offset_index(self) -> int | None:
        """Where the observation keeps the target offset (see :data:`OFFSET_INDEX`)."""
        return OFFSET_INDEX.get(self.config.observation)

    # ------------------------------------------------------------------ geometry
    def cells(self, xy_m: np.ndarray, city: np.ndarray | int = 0) -> tuple[np.ndarray, np.ndarray]:
        """``(iy, ix)`` of points (not clipped) in the grid of ``city`` (an index per point)."""
        origin = self._origin[city]
        ix = np.floor((xy_m[..., 0] - origin[..., 0]) / self._cell).astype(np.int64)
        iy = np.floor((xy_m[..., 1] - origin[..., 1]) / self._cell).astype(np.int64)
        return iy, ix

    def free(self, xy_m: np.ndarray, city: np.ndarray | int = 0) -> np.ndarray:
        """Whether points are inside the map of ``city`` and outside its no-fly cells."""
        iy, ix = self.cells(xy_m, city)
        ny, nx = self._shape[city].T
        inside = (ix >= 0) & (iy >= 0) & (ix < nx) & (iy < ny)
        city = np.broadcast_to(city, inside.shape)
        ok = inside.copy()
        ok[inside] = ~self._nofly[city[inside], iy[inside], ix[inside]]
        return ok

    def outage_at(self, xy_m: np.ndarray, city: np.ndarray | int = 0) -> np.ndarray:
        """True outage probability (what the dynamics charge) of the cells of in-map points
        of ``city``."""
        iy, ix = self.cells(xy_m, city)
        return self._outage[city, iy, ix]

    def given_outage_at(self, xy_m: np.ndarray, city: np.ndarray | int = 0) -> np.ndarray:
        """Outage probability on the map the UAV is given, of the cells of in-map points of
        ``city`` (the true one, :meth:`outage_at`, without a map error)."""
        if not self.has_map_error:
            return self.outage_at(xy_m, city)
        iy, ix = self.cells(xy_m, city)
        city = np.broadcast_to(city, iy.shape)
        out = np.empty(iy.shape)
        for c in np.unique(city):
            where = city == c
            out[where] = self.given_maps[c].outage[iy[where], ix[where]]
        return out

    # ------------------------------------------------------------------ episodes
    def draw_episodes(
        self, rng: np.random.Generator, n: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``n`` episodes: cities ``(n,)``, starts ``(n, 2)`` and targets ``(n, 2)`` [m] (one
        scenario: city 0, and no draw spent on it)."""
        if len(self.samplers) == 1:
            return (np.zeros(n, dtype=np.int64), *self.sampler.draw(rng, n))
        cities = rng.integers(len(self.samplers), size=n)
        starts, targets = np.zeros((n, 2)), np.zeros((n, 2))
        for c in np.unique(cities):
            where = cities == c
            starts[where], targets[where] = self.samplers[c].draw(rng, int(where.sum()))
        return cities, starts, targets

    def reset_queues(self) -> None:
        """Forget pre-drawn episodes (after re-seeding)."""
        for sampler in self.samplers:
            sampler.reset_queue()

    def reset(
        self,
        rng: np.random.Generator,
        idx: np.ndarray,
        start_xy_m: np.ndarray | None = None,
        target_xy_m: np.ndarray | None = None,
        cities: np.ndarray | None = None,
    ) -> None:
        """Start new episodes for the UAVs ``idx``: drawn, or the given start/target [m] in
        the given cities (an episode is drawn only for what is not given)."""
        shape = (len(idx), 2)
        if start_xy_m is None or target_xy_m is None:
            drawn, starts, targets = self.draw_episodes(rng, len(idx))
            cities = drawn if cities is None else cities
        cities = np.zeros(len(idx), dtype=np.int64) if cities is None else np.asarray(cities)
        if start_xy_m is not None:
            starts = np.broadcast_to(np.asarray(start_xy_m, dtype=np.float64), shape)
            if not self.free(starts, cities).all():
                raise UserError(
                    f"start {np.asarray(start_xy_m).tolist()} m is outside the map "
                    f"or in a no-fly cell of {self.scenario.name!r}"
                )
        if target_xy_m is not None:
            targets = np.broadcast_to(np.asarray(target_xy_m, dtype=np.float64), shape)
        self.city[idx] = cities
        self.pos[idx] = starts
        self.target[idx] = targets
        self.steps[idx] = 0
        self.last_move[idx] = -1

    def observe(self, idx: np.ndarray | slice = slice(None)) -> np.ndarray:
        """Observations ``(len(idx), obs_dim)`` float32."""
        pos, target, city = self.pos[idx], self.target[idx], self.city[idx]
        kind = self.config.observation
        if kind not in ("egocentric", "map"):
            origin, size = self._origin[city], self._shape[city][:, ::-1] * self._cell
            rel_pos, rel_target = (pos - origin) / size, (target - origin) / size
            if kind == "position":
                return np.concatenate([rel_pos, rel_target], axis=1).astype(np.float32)
        delta = target - pos
        offset = np.clip(delta / self.config.offset_scale_m, -OFFSET_CLIP, OFFSET_CLIP)
        one_step = np.clip(delta / self.config.step_m, -1.0, 1.0)
        iy, ix = self.cells(pos, city)
        patch = self._padded[
            city[:, None],
            self._patch_scale,
            iy[:, None] + self._pad + self._patch_dy,
            ix[:, None] + self._pad + self._patch_dx,
        ]
        parts = [offset, one_step, patch]
        if kind == "patch":
            parts = [rel_pos, rel_target, *parts]
        if self.config.observe_last_move:
            last = self.last_move[idx]
            parts.append(last[:, None] == np.arange(len(MOVES)))  # none yet (-1): all zeros
        return np.concatenate(parts, axis=1).astype(np.float32)

    def step(self, actions: np.ndarray) -> dict[str, np.ndarray]:
        """Move every UAV; returns per-UAV arrays: reward, terminated, truncated, outage (of
        the cell entered, on the true map, which the reward charges), refused, reached,
        distance_m, and distance_term_km (the distance the reward charges ``distance_weight``
        per km for, so a learner can re-weight it)."""
        cfg, rw = self.config, self.config.reward
        proposal = self.pos + MOVES[actions] * cfg.step_m
        ok = self.free(proposal, self.city)
        reversed_ = (self.last_move >= 0) & (actions == REVERSE[self.last_move])
        self.last_move = np.where(ok, actions, self.last_move)
        self.pos = np.where(ok[:, None], proposal, self.pos)
        self.steps += 1
        outage = self.outage_at(self.pos, self.city)
        delta = self.target - self.pos
        dist = np.linalg.norm(delta, axis=1)
        reached = dist <= cfg.reach_tolerance_m
        refused = ~ok
        d_reward_km = (
            np.abs(delta).sum(axis=1) if rw.distance_metric == "manhattan" else dist
        ) / 1000.0
        reward = (
            -rw.outbound_penalty * refused
            - rw.step_penalty
            - rw.distance_weight * d_reward_km
            - rw.outage_weight * outage
            + rw.reach_bonus * reached
            - rw.reversal_penalty * reversed_
        )
        return {
            "reward": reward,
            "terminated": reached,
            "truncated": (self.steps >= self._max_steps[self.city]) & ~reached,
            "outage": outage,
            "refused": refused,
            "reached": reached,
            "distance_m": dist,
            "distance_term_km": d_reward_km,
        }
