"""The lattice a UAV flies and where an observation keeps the target on it: the four moves,
their names, the move undoing each, and the target offset's place and clip (numpy only, so
the model package reads the same constants the environment writes)."""

from __future__ import annotations

import numpy as np

MOVES = np.array([[0.0, 1.0], [0.0, -1.0], [-1.0, 0.0], [1.0, 0.0]])
"""Unit moves of the actions forward (+y), backward (-y), left (-x), right (+x)."""
ACTION_NAMES = ("forward", "backward", "left", "right")
REVERSE = np.array([1, 0, 3, 2])
"""The action that undoes each action (forward <-> backward, left <-> right)."""


def actions_along(path_xy_m: np.ndarray, step_m: float) -> np.ndarray:
    """The actions that fly a lattice path ``(N + 1, 2)`` [m] (e.g. a planner's), ``(N,)``."""
    moves = np.rint(np.diff(np.asarray(path_xy_m), axis=0) / step_m)
    match = (moves[:, None, :] == MOVES[None]).all(axis=-1)
    if not match.any(axis=1).all():
        raise ValueError("the path has a move that is not one lattice step")
    return match.argmax(axis=1)


OFFSET_CLIP = 20.0
"""The target offset (in units of ``offset_scale_m``) is clipped to +-this."""
OFFSET_INDEX = {"patch": 4, "egocentric": 0, "map": 0}
"""Where each patch observation keeps the target offset: metres / offset_scale_m (x, y), then
the same offset in steps clipped to +-1 (x, y)."""
