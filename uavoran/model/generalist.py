"""The generalist: one model pre-trained over many generated cities, shipped in the package.

It sees the egocentric observation (nothing in it names a place on the map) and flies a
city it has never seen from its first episode; a transfer from it fine-tunes that in the new
city. ``generalist`` names the shipped model wherever a model path is accepted.
"""

from __future__ import annotations

from pathlib import Path

from uavoran.model.checkpoint import SavedModel, load_model

NAME = "generalist"
"""The word that names the shipped generalist wherever a model path is accepted."""
SHIPPED = Path(__file__).with_name("data") / "generalist.safetensors"
"""Where the package keeps the shipped generalist."""
PLANNING_NAME = "planning-generalist"
"""The word that names the shipped planning generalist (distilled from the exact teacher)."""
SHIPPED_MODELS = {
    NAME: SHIPPED,
    PLANNING_NAME: Path(__file__).with_name("data") / "planning-generalist.safetensors",
}
"""Every shipped model, by the word that names it."""


def model_path(ref: str | Path) -> Path:
    """The file a model reference names: a name of :data:`SHIPPED_MODELS` is that shipped
    model, anything else a path."""
    return SHIPPED_MODELS.get(str(ref), Path(ref))


def load_model_ref(ref: str | Path) -> SavedModel:
    """Load the model ``ref`` names (see :func:`model_path`)."""
    return load_model(model_path(ref))
