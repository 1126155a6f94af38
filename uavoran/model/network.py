"""The dueling Q-network, optionally on top of the exact straight-flight prior."""

from __future__ import annotations

import torch
from torch import nn

from uavoran.errors import UserError
from uavoran.lattice import OFFSET_INDEX, REVERSE
from uavoran.model.spec import ModelSpec, PriorSpec


class StraightPrior(nn.Module):
    """The Q-values of a world without outage, computed exactly from the observation.

    The training reward (:func:`uavoran.agent.config.training_env_config`) charges a step penalty
    ``p`` and ``c`` per step of Manhattan distance left. A move changes the Manhattan distance
    by ``-delta`` steps with ``delta = |u| - |u - d|``, where ``u`` is the offset in steps
    clipped to +-1 along the move's axis and ``d = +-1`` its direction. Flying straight from
    ``n`` steps away takes ``e = n - reach_tolerance_m / step_m`` steps and earns ``V(n) = -p
    G(e) - c ((n - e) G(e) + S(e)) + gamma^(e-1) P_reach`` with ``G(e) = (1 - gamma^e) / (1 -
    gamma)`` and ``S(e) = ((e - 1) - gamma G(e - 1)) / (1 - gamma)``. So ``Q_prior(s, a) = scale
    * (-p - c n' + gamma V(n'))``: its greedy policy flies straight to the target, and the
    network only learns the correction for outage. SNARM fits its network to such a prior before
    RL; here it is built in, exact, and never forgotten. Action order: forward (+y), backward
    (-y), left (-x), right (+x). With a reversal penalty, the observation ends with the last move
    (one-hot): the action undoing it pays the penalty, and so does, one step later, a move away
    from a target that lies straight ahead on the other axis (the only straight flight back
    undoes it); every other straight flight needs no reversal.
    """

    directions: torch.Tensor
    reverse: torch.Tensor
    other_axis: torch.Tensor

    def __init__(self, spec: PriorSpec):
        super().__init__()
        self.spec = spec
        # constants, not saved with the model. The clipped offset (x, y) projected on each
        # move's direction (forward, backward, left, right):
        self.register_buffer(
            "directions",
            torch.tensor([[0.0, 0.0, -1.0, 1.0], [1.0, -1.0, 0.0, 0.0]]),
            persistent=False,
        )
        # the move undoing move L is REVERSE[L]: column a of last_move[:, REVERSE] is
        # L == REVERSE[a]
        self.register_buffer("reverse", torch.as_tensor(REVERSE), persistent=False)
        # a move along y is in line with a target at x offset 0, and the other way round
        self.register_buffer("other_axis", torch.tensor([0, 0, 1, 1]), persistent=False)

    def _geometric(self, e: torch.Tensor) -> torch.Tensor:
        """``G(e) = (1 - gamma^e) / (1 - gamma)``, the discounted count of ``e`` steps."""
        g = self.spec.gamma
        return (1.0 - g**e) / (1.0 - g)

    def _value(self, n: torch.Tensor) -> torch.Tensor:
        s, g = self.spec, self.spec.gamma
        c = s.distance_weight_per_km * s.step_m / 1000.0
        # e = n - reach_tolerance_m / step_m straight steps; the distances left after each
        # step are n - 1 - t for t < e, which sum (discounted) to (n - e) G(e) + S(e)
        e = (n - s.reach_tolerance_m / s.step_m).clamp(min=0.0)
        g_e = g**e
        geo = (1.0 - g_e) / (1.0 - g)
        # S(e) = ((e - 1) - gamma G(e - 1)) / (1 - gamma), and G(e - 1) = (1 - gamma^e / gamma)
        # / (1 - gamma) for e >= 1 (S vanishes for e <= 1)
        e_1 = (e - 1.0).clamp(min=0.0)
        tail = (n - e) * geo + (e_1 - (g - g_e.clamp(max=g)) / (1.0 - g)) / (1.0 - g)
        value = -s.step_penalty * geo - c * tail
        if s.reach_bonus:
            value = value + torch.where(e > 0, g**e_1, 0.0) * s.reach_bonus
        return value

    def _steps_left(self, obs: torch.Tensor) -> torch.Tensor:
        """Manhattan lattice steps from the UAV to the target, ``(B, 1)``."""
        s = self.spec
        i = s.offset_index
        return obs[:, i : i + 2].abs().sum(dim=1, keepdim=True) * (s.offset_scale_m / s.step_m)

    def _horizon(self, steps_left: torch.Tensor) -> torch.Tensor:
        """``G(max(e, 1))``: the discounted number of steps of a straight flight to the target
        (at least one). Whatever outage or detour costs remain accrue over these steps."""
        e = (steps_left - self.spec.reach_tolerance_m / self.spec.step_m).clamp(min=1.0)
        return self._geometric(e)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.terms(obs)[0]

    def terms(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The prior's Q-values ``(B, 4)`` and its horizon ``G(max(e, 1))`` ``(B, 1)`` (see
        :meth:`_horizon`) of ``obs`` at once."""
        s = self.spec
        i = s.offset_index
        steps_left = self._steps_left(obs)
        w = obs[:, i + 2 : i + 4] @ self.directions
        delta = w.abs() - (w - 1.0).abs()  # Manhattan steps each move gains
        after = (steps_left - delta).clamp(min=0.0)
        c = s.distance_weight_per_km * s.step_m / 1000.0
        q = s.gamma * self._value(after) - c * after - s.step_penalty
        if s.reversal_penalty:
            undoes = obs[:, -4:].index_select(1, self.reverse)
            # a move away from a target straight ahead on the other axis must be undone next
            in_line = (obs[:, i : i + 2] == 0).index_select(1, self.other_axis)
            turn_back = (delta < 0) & in_line
            q = q - s.reversal_penalty * (undoes + s.gamma * turn_back)
        return s.reward_scale * q, self._horizon(steps_left)


class PositionGrid(nn.Module):
    """Learned feature grids over the normalised UAV position (``obs[:, :2]``, in [0, 1]), one
    per resolution, read by bilinear interpolation and concatenated (a dense multi-resolution
    grid in the manner of Instant-NGP). A grid cell's features are a small local memory of the
    map, which fits a sharp map-specific value far faster than an MLP does from coordinates.

    Args:
        levels: cells per side of each grid.
        features: features per grid vertex.
    """

    def __init__(self, levels: tuple[int, ...], features: int):
        super().__init__()
        self.tables = nn.ParameterList(
            nn.Parameter(torch.empty(1, features, r + 1, r + 1)) for r in levels
        )
        self.width = features * len(levels)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """Forget the map: every vertex back to a tiny random value."""
        with torch.no_grad():
            for table in self.tables:
                table.uniform_(-1e-4, 1e-4)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        where = obs[None, :, None, :2] * 2.0 - 1.0  # (1, B, 1, 2): x, y in [-1, 1]
        return torch.cat(
            [
                nn.functional.grid_sample(t, where, align_corners=True)[0, :, :, 0].T
                for t in self.tables
            ],
            dim=1,
        )


BASE_START = 4
"""Where the patch observation's egocentric part starts (after the position and the target)."""


class MirrorFrame(nn.Module):
    """The 4-move lattice's mirror symmetry, for egocentric observations: the frame is
    mirrored so the target lies ahead and to the right (offset x, y >= 0), the network
    computes Q there, and the Q-values are mapped back to the world's actions.

    A mirrored city is just another city, so the network learns one quadrant's worth of
    route choices from every flight, whichever way it flew. The observation layout is the
    egocentric one: offset (x, y), offset in steps (x, y), ``scales`` patches of
    ``cells x cells`` (rows y, columns x), and optionally the last move one-hot (forward
    +y, backward -y, left -x, right +x).
    """

    perms: torch.Tensor
    signs: torch.Tensor
    actions: torch.Tensor

    def __init__(self, obs_dim: int, scales: int, cells: int, last_move: bool):
        super().__init__()
        n_patch = scales * cells * cells
        patches = torch.arange(4, 4 + n_patch).view(scales, cells, cells)
        swap_y, swap_x = torch.tensor([1, 0, 2, 3]), torch.tensor([0, 1, 3, 2])
        perms, signs, actions = [], [], []
        for flip_x in (False, True):
            for flip_y in (False, True):
                perm, sign, act = torch.arange(obs_dim), torch.ones(obs_dim), torch.arange(4)
                p = patches.flip(2) if flip_x else patches
                p = p.flip(1) if flip_y else p
                perm[4 : 4 + n_patch] = p.reshape(-1)
                if flip_x:
                    sign[[0, 2]] = -1.0
                    act = act[swap_x]
                if flip_y:
                    sign[[1, 3]] = -1.0
                    act = act[swap_y]
                if last_move:
                    perm[obs_dim - 4 :] = obs_dim - 4 + act
                perms.append(perm)
                signs.append(sign)
                actions.append(act)
        self.register_buffer("perms", torch.stack(perms), persistent=False)
        self.register_buffer("signs", torch.stack(signs), persistent=False)
        self.register_buffer("actions", torch.stack(actions), persistent=False)

    def canonical(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The observations in the mirrored frame, and which mirror each took ``(B,)``."""
        code = 2 * (obs[:, 0] < 0).long() + (obs[:, 1] < 0).long()
        return obs.gather(1, self.perms[code]) * self.signs[code], code

    def to_world(self, q: torch.Tensor, code: torch.Tensor) -> torch.Tensor:
        """Q-values of the mirrored frame's actions, as the world's actions ``(B, 4)``."""
        return q.gather(1, self.actions[code])


class DuelingQNetwork(nn.Module):
    """``Q(s, a) = prior(s, a) + V(s) + A(s, a) - mean_a A(s, a)``, the mean taken per sample.

    The V and A heads start at zero, so an untrained network is exactly its prior (or zero
    without one).

    Args:
        obs_dim: observation size.
        n_actions: number of discrete actions.
        hidden: widths of the shared MLP trunk.
        prior: the straight-flight prior, or None.
        grid_levels: cells per side of each learned position grid (empty = none).
        grid_features: features per grid vertex.
        mirror: the lattice's mirror symmetry, read from the observation's egocentric part
            (from ``ego_start`` on), or None.
        ego_start: where the egocentric part of the observation starts (0: all of it; 4 in
            the patch observation, after the position and the target).
        base: a frozen generalist (a network without prior over the egocentric observation,
            which the patch observation holds from :data:`BASE_START` on), whose correction
            this network's is added to: a transfer from it starts as the generalist flies, and
            learns the new city's residual (:meth:`load_base`).
        per_step_correction: with a prior, the dueling heads give the correction per
            discounted step still to fly, ``Q = prior + horizon(s) (V + A - mean A)``, see
            :meth:`StraightPrior.terms`: the correction of a state next to its target is then
            as small as its true one, whatever the network learned for far targets there.
    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        hidden: tuple[int, ...] = (256, 256),
        prior: StraightPrior | None = None,
        grid_levels: tuple[int, ...] = (),
        grid_features: int = 4,
        per_step_correction: bool = True,
        mirror: MirrorFrame | None = None,
        ego_start: int = 0,
        base: DuelingQNetwork | None = None,
    ):
        super().__init__()
        self.mirror, self.ego_start = mirror, ego_start
        self.base = base.requires_grad_(False) if base is not None else None
        self.grid = PositionGrid(grid_levels, grid_features) if grid_levels else None
        layers: list[nn.Module] = []
        width = obs_dim - ego_start + (self.grid.width if self.grid else 0)
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        self.trunk = nn.Sequential(*layers)
        self.value = nn.Linear(width, 1)
        self.advantage = nn.Linear(width, n_actions)
        for head in (self.value, self.advantage):
            nn.init.zeros_(head.weight)
            nn.init.zeros_(head.bias)
        self.prior = prior
        self.per_step_correction = per_step_correction and prior is not None
        self.obs_dim, self.n_actions, self.hidden = obs_dim, n_actions, tuple(hidden)

    def forward(
        self, obs: torch.Tensor, prior_terms: tuple[torch.Tensor, torch.Tensor] | None = None
    ) -> torch.Tensor:
        """Q-values ``(B, n_actions)`` of observations ``(B, obs_dim)``; ``prior_terms``, when
        given, is ``self.prior_terms(obs)`` computed once by the caller (the prior has no
        parameters, so the online and target networks share it)."""
        if self.mirror is None:
            x, code = obs, None
        else:
            x, code = self.mirror.canonical(obs[:, self.ego_start :])
        z = self.trunk(x if self.grid is None else torch.cat([x, self.grid(obs)], dim=1))
        adv = self.advantage(z)
        q = self.value(z) + adv - adv.mean(dim=1, keepdim=True)
        if self.mirror is not None:
            assert code is not None  # canonical() gave it above
            q = self.mirror.to_world(q, code)
        if self.base is not None:
            q = q + self.base(obs[:, BASE_START:])
        if self.prior is None:
            return q
        prior_q, horizon = self.prior.terms(obs) if prior_terms is None else prior_terms
        return (q * horizon if self.per_step_correction else q) + prior_q

    def load_base(self, state: dict[str, torch.Tensor]) -> None:
        """Load a generalist's weights into the frozen base (raises ``RuntimeError`` if they
        do not fit it)."""
        if self.base is None:
            raise RuntimeError("this network has no generalist base")
        self.base.load_state_dict(state)

    def prior_terms(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
        """The prior's Q-values and horizon of ``obs`` (see :meth:`StraightPrior.terms`; None
        without a prior)."""
        return None if self.prior is None else self.prior.terms(obs)


def build_network(spec: ModelSpec) -> DuelingQNetwork:
    """The Q-network ``spec`` describes (the same call rebuilds a saved model: nothing but
    the spec decides its form)."""
    obs, obs_dim, net = spec.observation, spec.obs_dim, spec.network
    prior = StraightPrior(spec.prior) if spec.prior is not None else None
    if obs.kind == "egocentric" and net.grid_levels:
        raise UserError(
            "the egocentric observation has no position for a position grid to read: set "
            "grid_levels=()"
        )
    mirror, ego_start = None, 0
    if net.mirror_frame:
        if obs.kind == "position":
            raise UserError("mirror_frame needs a patch observation")
        ego_start = OFFSET_INDEX[obs.kind]
        mirror = MirrorFrame(
            obs_dim - ego_start, len(obs.patch_spacings_m), obs.patch_cells, obs.observe_last_move
        )
    base = None
    if net.generalist_base:
        if obs.kind != "patch" or net.mirror_frame:
            raise UserError("a generalist base goes with the patch observation, unmirrored")
        base = DuelingQNetwork(
            obs_dim - BASE_START,
            spec.n_actions,
            net.hidden,
            mirror=MirrorFrame(
                obs_dim - BASE_START,
                len(obs.patch_spacings_m),
                obs.patch_cells,
                obs.observe_last_move,
            ),
        )
    return DuelingQNetwork(
        obs_dim,
        spec.n_actions,
        net.hidden,
        prior,
        net.grid_levels,
        net.grid_features,
        net.per_step_correction,
        mirror,
        ego_start,
        base,
    )
