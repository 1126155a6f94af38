"""The Gymnasium environment ``uavoran/UavTrajectory-v0``."""

from __future__ import annotations

import itertools
import os
from dataclasses import replace
from typing import Any

import gymnasium as gym
import numpy as np

from uavoran.env.config import EnvConfig
from uavoran.env.core import TrajectoryCore
from uavoran.env.map_observation import MapObserver
from uavoran.env.presets import default_env_config
from uavoran.env.rasters import CHANNELS
from uavoran.lattice import MOVES

FRAME_MIN_PX = 600
"""The long side of a rendered frame is at least this [px]."""


def has_display() -> bool:
    """Whether a window can be opened here (an X11 or Wayland display is set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class MapView:
    """The ``Dict`` observation of ``observation="map"`` for the one UAV of a core: its city's
    map on the flown lattice (on a canvas that fits every city and lattice), its node, the
    target in node units, its last move + 1 (0: none yet) and the egocentric patches."""

    def __init__(self, core: TrajectoryCore) -> None:
        self.observer = MapObserver(core)
        self.canvas = self.observer.canvas()
        self._key = ""
        self._maps = np.zeros((len(CHANNELS), *self.canvas), dtype=np.float32)

    def space(self, patches: gym.spaces.Box) -> gym.spaces.Dict:
        """The observation space, with the flat observation's ``patches``."""
        h, w = self.canvas
        return gym.spaces.Dict(
            {
                "map": gym.spaces.Box(0.0, 1.0, (len(CHANNELS), h, w), dtype=np.float32),
                "node": gym.spaces.Box(0, max(h, w) - 1, (2,), dtype=np.int64),
                "target": gym.spaces.Box(-1.0, float(max(h, w)), (2,), dtype=np.float32),
                "last_move": gym.spaces.Discrete(5),
                "patches": patches,
            }
        )

    def observe(self, flat: np.ndarray) -> dict[str, Any]:
        """The observation now (the map's channels rebuilt only when the map or target
        changed)."""
        obs = self.observer.observe()
        if obs.keys[0] != self._key:
            self._key = obs.keys[0]
            self._maps = obs.maps([0], self.canvas)[0]
        return {
            "map": self._maps.copy(),  # a new array each call, as Gymnasium asks
            "node": obs.nodes[0].copy(),
            "target": obs.targets[0].copy(),
            "last_move": int(obs.last_move[0]) + 1,
            "patches": flat,
        }


class UavTrajectoryEnv(gym.Env[Any, np.int64]):
    """A UAV O-RU flies from a launch area to the position that serves its users best,
    avoiding radio outage on the way.

    ## Action Space
    ``Discrete(4)``: 0 forward (+y), 1 backward (-y), 2 left (-x), 3 right (+x), each a move of
    ``step_m`` (default 10 m = 20 m/s * 0.5 s). A move that would leave the map or enter a
    no-fly cell (a roof at or above the UAV) is refused: the UAV stays and pays P_outbound.

    ## Observation Space
    ``observation="map"`` (the default), a ``Dict``: ``map`` ``Box(0, 1, (4, H, W))`` float32,
    the city's map on the lattice the UAV flies (one cell per node, 10 m by default; channels
    outage, no-fly, the goal nodes within reach of the target, valid; the map in the lower-left
    corner of a canvas ``(H, W)`` fixed per env that fits every city and lattice, the rest
    no-fly and not valid), ``node`` the UAV's node ``(row, column)``, ``target`` the target in
    node units, ``last_move`` ``Discrete(5)`` (0: none yet, else the move + 1) and ``patches``,
    the egocentric observation below with patches every 10, 20 and 80 m (371 floats).
    ``observation="egocentric"``, ``Box(492)`` float32, nothing in it names a place: the
    target offset ``(target - position) / offset_scale_m`` clipped to
    +-``OFFSET_CLIP``, the same offset in steps clipped to +-1 (so the sign of the next useful
    move is explicit), then one egocentric ``patch_cells x patch_cells`` patch per entry of
    ``patch_spacings_m`` (11 x 11 every 10, 20, 80 and 320 m): outage probability box-averaged
    over about the spacing and sampled every spacing around the UAV (row-major, y then x;
    outside the map and no-fly cells read 1), and the last move made, one-hot.
    ``observation="patch"``: the same with the UAV position and target normalised to [0, 1] by
    the map size in front. ``observation="position"``, ``Box(4)``: the paper's state,
    position and target normalised to [0, 1].

    ## Rewards
    Paper eq. 7 per step (``RewardConfig``): ``-P_outbound [refused] - step_penalty
    - w1 d(s', target) [km] - w2 outage(s') + P_reach [reached]``, defaults P_outbound = 1,
    no step penalty, w1 = 1 per km of Euclidean distance, w2 = 1, P_reach = 10. The distance
    may be Manhattan instead (the agent trains that way, see
    :func:`uavoran.agent.config.training_env_config`). ``reversal_penalty`` (default 0) is
    charged for a move that undoes the last one; it needs ``observe_last_move``.

    ## Starting State
    A free cell centre drawn uniformly in the launch area; M = 40 users drawn uniformly in the
    target area; the target p* is the free cell of the target area serving the most users
    (:mod:`uavoran.demand`). ``reset(options=...)`` accepts ``start_xy_m`` and ``target_xy_m``.

    ## Episode End
    Terminated when the UAV is within ``reach_tolerance_m`` (30 m) of the target; truncated
    after S_max steps (the scenario's ``max_steps``, or ``EnvConfig.max_steps``).

    ## Info
    ``outage`` (of the cell entered), ``refused``, ``reached``, ``distance_m``,
    ``distance_term_km`` (the distance the reward's distance weight applies to), ``target_xy_m``,
    ``position_xy_m``, ``steps``.

    ## Rendering
    ``render_mode="rgb_array"``: :meth:`render` returns the outage map as ``(H, W, 3)`` uint8
    (north up, each cell a square of pixels so the long side is at least
    :data:`FRAME_MIN_PX`, no-fly cells darkened) with the episode's trail as a white line, the
    target a blue disc and the UAV a black one, each ringed in white. ``render_mode="human"``
    shows the same picture in a matplotlib window, updated every step; it is offered where a
    display exists.

    ## Arguments
    ``gym.make("uavoran/UavTrajectory-v0", config=None, render_mode=None, **overrides)``: an
    :class:`~uavoran.env.config.EnvConfig`, or its fields as keyword arguments (``scenario``,
    ``observation``, ...).

    ## Version History
    * v0: initial version.
    """

    metadata = {  # noqa: RUF012  (gymnasium's class attribute)
        "render_modes": ["rgb_array", "human"] if has_display() else ["rgb_array"],
        "render_fps": 4,
    }

    def __init__(
        self, config: EnvConfig | None = None, render_mode: str | None = None, **overrides: Any
    ):
        if render_mode == "human" and not has_display():
            raise ValueError(
                "render_mode 'human' needs a display (none here: DISPLAY and WAYLAND_DISPLAY "
                "are unset); use render_mode='rgb_array'"
            )
        if render_mode is not None and render_mode not in ("rgb_array", "human"):
            raise ValueError(f"render_mode {render_mode!r} is not one of ['rgb_array', 'human']")
        self.render_mode = render_mode
        self._trail: list[np.ndarray] = []
        self._window: Any = None
        self.config = replace(config, **overrides) if config else default_env_config(**overrides)
        self.core = TrajectoryCore(self.config, 1)
        low, high = self.core.observation_bounds()
        patches = gym.spaces.Box(low, high, dtype=np.float32)
        self._map: MapView | None = None
        if self.config.observation == "map":
            self._map = MapView(self.core)
            self.observation_space = self._map.space(patches)
        else:
            self.observation_space = patches
        self.action_space = gym.spaces.Discrete(len(MOVES))

    @property
    def radio_map(self):
        """The scenario's :class:`~uavoran.radio.radiomap.RadioMap`."""
        return self.core.radio_map

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray | dict[str, Any], dict[str, Any]]:
        super().reset(seed=seed)
        if seed is not None:
            self.core.reset_queues()
        options = options or {}
        self.core.reset(
            self.np_random, np.array([0]), options.get("start_xy_m"), options.get("target_xy_m")
        )
        self._trail = [self.core.pos[0].copy()]
        if self.render_mode == "human":
            self.render()
        return self._observe(), self._info()

    def step(
        self, action: int | np.integer
    ) -> tuple[np.ndarray | dict[str, Any], float, bool, bool, dict[str, Any]]:
        if isinstance(action, bool) or not self.action_space.contains(action):
            raise ValueError(
                f"action {action!r} is not an action of this env: an integer in "
                f"0..{len(MOVES) - 1} (uavoran.env.ACTION_NAMES names them)"
            )
        out = self.core.step(np.array([int(action)]))
        info = self._info()
        info.update(
            outage=float(out["outage"][0]),
            refused=bool(out["refused"][0]),
            reached=bool(out["reached"][0]),
            distance_m=float(out["distance_m"][0]),
            distance_term_km=float(out["distance_term_km"][0]),
        )
        self._trail.append(self.core.pos[0].copy())
        if self.render_mode == "human":
            self.render()
        return (
            self._observe(),
            float(out["reward"][0]),
            bool(out["terminated"][0]),
            bool(out["truncated"][0]),
            info,
        )

    def _observe(self) -> np.ndarray | dict[str, Any]:
        flat = self.core.observe()[0]
        return flat if self._map is None else self._map.observe(flat)

    def _info(self) -> dict[str, Any]:
        return {
            "target_xy_m": self.core.target[0].copy(),
            "position_xy_m": self.core.pos[0].copy(),
            "steps": int(self.core.steps[0]),
        }

    def render(self) -> np.ndarray | None:
        """The picture of :attr:`render_mode` (see the class's Rendering section): an RGB
        array for ``"rgb_array"``, drawn in a window for ``"human"``; None without a mode."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; give one to gym.make")
            return None
        frame = self._frame()
        if self.render_mode == "rgb_array":
            return frame
        import matplotlib.pyplot as plt

        if self._window is None:
            plt.ion()
            _, ax = plt.subplots()
            ax.set_axis_off()
            self._window = ax.imshow(frame)
        else:
            self._window.set_data(frame)
        plt.pause(1.0 / self.metadata["render_fps"])
        return None

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window.figure)
            self._window = None

    def _frame(self) -> np.ndarray:
        from uavoran.plots import outage_image

        radio_map = self.core.radio_maps[int(self.core.city[0])]
        ny, nx = radio_map.shape
        scale = max(1, -(-FRAME_MIN_PX // max(ny, nx)))  # (ceil)
        cells = outage_image(radio_map)[..., :3]
        image = np.ascontiguousarray(np.repeat(np.repeat(cells, scale, axis=0), scale, axis=1))
        ox, oy = radio_map.origin_m

        def pixels(xy_m: np.ndarray) -> np.ndarray:
            """(row, col) of map points, north up, clipped to the frame."""
            xy = np.atleast_2d(np.asarray(xy_m, dtype=float))
            col = (xy[:, 0] - ox) / radio_map.cell_size_m * scale
            row = (ny - (xy[:, 1] - oy) / radio_map.cell_size_m) * scale
            rc = np.stack([row, col], axis=1).round().astype(int)
            return np.clip(rc, 0, [ny * scale - 1, nx * scale - 1])

        def dot(xy_m: np.ndarray, radius: int, colour: tuple[int, int, int]) -> None:
            ((r, c),) = pixels(xy_m)
            rr, cc = np.ogrid[: image.shape[0], : image.shape[1]]
            image[(rr - r) ** 2 + (cc - c) ** 2 <= radius**2] = colour

        if len(self._trail) > 1:  # the flown path as a line: every pixel along each move
            moves = itertools.pairwise(pixels(np.array(self._trail)))
            line = np.concatenate([np.linspace(p, q, abs(q - p).max() + 1) for p, q in moves])
            line = line.round().astype(int)
            half = max(1, scale // 2)
            for dr in range(-half, half + 1):
                for dc in range(-half, half + 1):
                    rows = np.clip(line[:, 0] + dr, 0, image.shape[0] - 1)
                    image[rows, np.clip(line[:, 1] + dc, 0, image.shape[1] - 1)] = 255
        radius = max(2, 2 * scale)
        dot(self.core.target[0], radius + 2, (255, 255, 255))
        dot(self.core.target[0], radius, (0, 0, 255))
        dot(self.core.pos[0], radius + 2, (255, 255, 255))
        dot(self.core.pos[0], radius, (0, 0, 0))
        return image
