"""The shipped models: ones pre-trained over many generated cities, in the package.

* ``generalist``: the planning generalist (:mod:`uavoran.model.planning`), distilled from the
  exact optimum of the training reward in generated cities. It reads the city's map, plans over
  it, and flies a city it has never seen from its first episode; a transfer from it is the
  reward-only fine-tune (:mod:`uavoran.agent.finetune`) of what the map it is given got wrong.
  It is the parent of the system's missions.
* ``mlp-generalist``: the earlier MLP generalist over the egocentric observation, kept as the
  transfer study's arm it was measured as.
* ``planning-rl-generalist``: the same planning network pre-trained by reward alone (no
  teacher), the transfer study's ablation arm ``planning-rl``.

Either name is accepted wherever a model path is.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from uavoran.model.checkpoint import SavedModel, header_metadata, load_model

NAME = "generalist"
"""The word that names the shipped (planning) generalist wherever a model path is accepted."""
SHIPPED = Path(__file__).with_name("data") / "generalist.safetensors"
"""Where the package keeps the shipped generalist."""
MLP_NAME = "mlp-generalist"
"""The word that names the shipped MLP generalist (the transfer study's earlier arm)."""
RL_NAME = "planning-rl-generalist"
"""The word that names the planning network pre-trained without a teacher (an ablation)."""
SHIPPED_MODELS = {
    NAME: SHIPPED,
    MLP_NAME: Path(__file__).with_name("data") / "mlp-generalist.safetensors",
    RL_NAME: Path(__file__).with_name("data") / "planning-rl-generalist.safetensors",
}
"""Every shipped model, by the word that names it."""


def model_path(ref: str | Path) -> Path:
    """The file a model reference names: a name of :data:`SHIPPED_MODELS` is that shipped
    model, anything else a path."""
    return SHIPPED_MODELS.get(str(ref), Path(ref))


def load_model_ref(ref: str | Path) -> SavedModel:
    """Load the model ``ref`` names (see :func:`model_path`)."""
    return load_model(model_path(ref))


@cache
def shipped_scenario(ref: str = NAME) -> str:
    """The scenario a shipped model is stored under (its pre-training pool, e.g.
    ``generated-256``), read from the file's header alone."""
    return header_metadata(SHIPPED_MODELS[ref].read_bytes())["scenario"]


def root_scenarios() -> tuple[str, str]:
    """Where a mission's parent comes from when it names none: the latest generalist (stored
    under the shipped generalist's scenario), else the latest ``base`` model."""
    return (shipped_scenario(), "base")
