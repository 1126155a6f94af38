"""Models as wire messages: :class:`~uavoran.model.checkpoint.SavedModel` <->
``uavoran.v1.ModelArtifact``.

The artifact carries the safetensors bytes and their SHA-256; :func:`model_from_artifact`
verifies the digest before it parses a byte, so a model that was altered on the way (or in
the store) is refused, never used.
"""

from __future__ import annotations

import hashlib
import time

from uavoran.errors import UserError
from uavoran.jsonio import strict_json
from uavoran.model.checkpoint import SavedModel, model_from_bytes, model_to_bytes
from uavoran.wire.errors import WireError
from uavoran.wire.messages import ModelArtifact


def model_artifact(model: SavedModel, created_unix_ms: int | None = None) -> ModelArtifact:
    """The artifact uploading ``model`` (weights, metadata and their SHA-256)."""
    data = model_to_bytes(model)
    return ModelArtifact(
        model_id=model.model_id,
        scenario=model.scenario,
        parent_model_id=model.parent or "",
        sha256=hashlib.sha256(data).hexdigest(),
        config_json=strict_json(model.config),
        metrics_json=strict_json(model.metrics),
        created_unix_ms=created_unix_ms if created_unix_ms is not None else int(time.time() * 1e3),
        safetensors=data,
        size_bytes=len(data),
    )


def model_from_artifact(artifact: ModelArtifact) -> SavedModel:
    """The model of an artifact with weights; WireError if the weights are missing, do not
    match their SHA-256, or are not a uav-oran safetensors model."""
    if not artifact.safetensors:
        raise WireError(f"model {artifact.model_id!r}: the artifact carries no weights")
    digest = hashlib.sha256(artifact.safetensors).hexdigest()
    if digest != artifact.sha256.lower():
        raise WireError(
            f"model {artifact.model_id!r}: sha256 of the weights is {digest}, the artifact "
            f"says {artifact.sha256!r}; refusing to use it"
        )
    try:
        model = model_from_bytes(artifact.safetensors, f"model {artifact.model_id!r}")
    except UserError as exc:
        raise WireError(str(exc)) from None
    if model.model_id != artifact.model_id:
        raise WireError(
            f"artifact {artifact.model_id!r} carries the weights of model {model.model_id!r}"
        )
    return model
