"""What a fine-tune learned in a city: a residual reward of entering each node, per lattice
raster of the map the UAV is given (:mod:`uavoran.agent.finetune`).

A residual is keyed by the raster's content (its outage and no-fly nodes), so it is found
again from any view of that map: the evaluations' map observations
(:class:`uavoran.env.map_observation.MapObservation`) and the registered env's ``Dict``
observation alike. A fine-tuned planning model file carries its residuals beside the weights
(:class:`uavoran.model.checkpoint.SavedModel`'s ``residuals``).
"""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # torch loads only where a residual enters a plan
    import torch


def content_key(outage: np.ndarray, nofly: np.ndarray) -> str:
    """The key of a raster's residual: a digest of its outage (as float32) and no-fly nodes."""
    digest = hashlib.blake2b(digest_size=12)
    digest.update(np.ascontiguousarray(outage, dtype=np.float32).tobytes())
    digest.update(np.ascontiguousarray(nofly, dtype=bool).tobytes())
    digest.update(np.array(outage.shape, dtype=np.int64).tobytes())
    return digest.hexdigest()


def canvas_key(maps: np.ndarray) -> str:
    """:func:`content_key` of the raster in one map observation's channels ``(4, H, W)``
    (outage, no-fly, goal, valid: the raster in the valid corner)."""
    valid = maps[3] > 0.5
    h, w = int(valid.any(axis=1).sum()), int(valid.any(axis=0).sum())
    return content_key(maps[0, :h, :w], maps[1, :h, :w] > 0.5)


class ResidualMaps:
    """The residual reward of entering each node, per raster (by :func:`content_key`)."""

    def __init__(self, maps: dict[str, np.ndarray] | None = None) -> None:
        self.maps: dict[str, np.ndarray] = dict(maps or {})
        self.known: dict[str, np.ndarray] = {k: v != 0 for k, v in self.maps.items()}

    def __bool__(self) -> bool:
        return bool(self.maps)

    def of(self, keys: list[str], canvas: tuple[int, ...]) -> torch.Tensor:
        """The residuals ``(M, *canvas)`` of the rasters ``keys`` (zero where nothing was
        learned)."""
        import torch

        out = np.zeros((len(keys), *canvas), dtype=np.float32)
        for m, key in enumerate(keys):
            residual = self.maps.get(key)
            if residual is not None:
                h, w = residual.shape
                out[m, :h, :w] = residual
        return torch.from_numpy(out)

    def learn(
        self, key: str, shape: tuple[int, int], nodes: np.ndarray, values: np.ndarray
    ) -> None:
        """Set the residual of ``nodes`` ``(k, 2)`` of raster ``key`` to ``values``."""
        residual = self.maps.setdefault(key, np.zeros(shape, dtype=np.float32))
        known = self.known.setdefault(key, np.zeros(shape, dtype=bool))
        residual[nodes[:, 0], nodes[:, 1]] = values
        known[nodes[:, 0], nodes[:, 1]] = True

    @property
    def nodes_known(self) -> int:
        """Nodes whose residual was learned (entered at least once)."""
        return int(sum(k.sum() for k in self.known.values()))

    def tensors(self) -> dict[str, torch.Tensor]:
        """The residuals as tensors by key (what a model file keeps)."""
        import torch

        return {k: torch.from_numpy(v.copy()) for k, v in self.maps.items()}
