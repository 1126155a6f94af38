"""The model registry as the rApp sees it: the Shared Data Layer's model queryables and its
acknowledged uploads, over one Zenoh session; and the scenarios registered there."""

from __future__ import annotations

import logging

import zenoh

from uavoran.model.wire import model_from_artifact
from uavoran.wire import keys
from uavoran.wire.errors import RemoteError, ReplyTimeout, WireError
from uavoran.wire.messages import Error, ModelArtifact, Scenario, TrainingRecord, UploadAck
from uavoran.wire.query import request, request_all, sdl_answers, upload

log = logging.getLogger(__name__)

LINEAGE_LIMIT = 1000
"""Most ancestors followed from a model (the SDL keeps lineage acyclic; this bounds a walk)."""


class NotStored(LookupError):
    """The SDL holds no model of that id (or none at all)."""


class Unusable(ValueError):
    """A stored model whose weights do not match their SHA-256 or are not a uav-oran model."""


class Registry:
    """Models in the Shared Data Layer: listing, metadata, lineage, weights, uploads.

    Args:
        session: an open Zenoh session.
        timeout_s: how long a query waits for the SDL [s].

    Queries raise :class:`ReplyTimeout` when the SDL does not answer and
    :class:`RemoteError` when it refuses (a missing model is :class:`NotStored`).
    """

    def __init__(self, session: zenoh.Session, *, timeout_s: float = 10.0) -> None:
        self.session = session
        self.timeout_s = timeout_s

    def reachable(self, timeout_s: float = 1.0) -> bool:
        """Whether the SDL answers within ``timeout_s`` [s] (an empty registry's Error reply
        counts: it answered)."""
        return sdl_answers(self.session, timeout_s)

    def latest(self, scenario: str | None = None) -> ModelArtifact:
        """Metadata of the newest model (of ``scenario``); NotStored if there is none."""
        what = "a model" + (f" of scenario {scenario!r}" if scenario else "")
        return self._fetch(keys.sdl_model_latest(scenario, weights=False), what)

    def model(self, model_id: str) -> ModelArtifact:
        """Metadata (no weights) of one model; NotStored if unknown."""
        return self._fetch(keys.sdl_model(model_id, weights=False), f"model {model_id!r}")

    def models(self, scenario: str | None = None) -> list[ModelArtifact]:
        """Metadata of every stored model (of ``scenario``), newest first (sorted here:
        replies need not arrive in the order the SDL sent them)."""
        selector = keys.sdl_model_list(scenario)
        models = request_all(self.session, selector, ModelArtifact, timeout_s=self.timeout_s)
        if not models and not self.reachable():  # no reply at all: the SDL is not there
            raise ReplyTimeout(f"no reply to {selector}")
        return sorted(models, key=lambda m: m.created_unix_ms, reverse=True)

    def lineage(self, model: ModelArtifact) -> list[ModelArtifact]:
        """``model``, its parent, ... the root (metadata only)."""
        chain = [model]
        seen = {model.model_id}
        while chain[-1].parent_model_id and len(chain) <= LINEAGE_LIMIT:
            parent_id = chain[-1].parent_model_id
            if parent_id in seen:
                log.warning("model %s: lineage loops back to %s", model.model_id, parent_id)
                break
            try:
                chain.append(self.model(parent_id))
            except NotStored:
                log.warning("model %s: ancestor %s is not stored", model.model_id, parent_id)
                break
            seen.add(parent_id)
        return chain

    def weights(self, model_id: str) -> ModelArtifact:
        """The artifact of ``model_id`` with its safetensors, checked against its SHA-256
        and parsed as a uav-oran model (:class:`Unusable` otherwise); NotStored if unknown."""
        artifact = self._fetch(keys.sdl_model(model_id), f"model {model_id!r}")
        try:
            model_from_artifact(artifact)
        except WireError as exc:
            raise Unusable(str(exc)) from None
        return artifact

    def upload_model(self, artifact: ModelArtifact) -> UploadAck:
        """Store a model (its parent must be stored) and wait for the acknowledgement."""
        return upload(self.session, keys.UploadKind.MODELS, artifact, timeout_s=self.timeout_s)

    def upload_training(self, record: TrainingRecord) -> UploadAck:
        """Store a training run's record and wait for the acknowledgement."""
        return upload(self.session, keys.UploadKind.TRAININGS, record, timeout_s=self.timeout_s)

    def scenarios(self) -> list[Scenario]:
        """The scenarios registered in the SDL (without their maps), by name."""
        selector = keys.sdl_scenario(keys.ANY)
        found = request_all(self.session, selector, Scenario, timeout_s=self.timeout_s)
        if not found and not self.reachable():  # no reply at all: the SDL is not there
            raise ReplyTimeout(f"no reply to {selector}")
        return sorted(found, key=lambda s: s.name)

    def upload_scenario(self, scenario: Scenario) -> UploadAck:
        """Register a scenario (with its map) and wait for the acknowledgement."""
        return upload(self.session, keys.UploadKind.SCENARIOS, scenario, timeout_s=self.timeout_s)

    def _fetch(self, selector: str, what: str) -> ModelArtifact:
        try:
            return request(self.session, selector, ModelArtifact, timeout_s=self.timeout_s)
        except RemoteError as exc:
            if exc.code == Error.CODE_NOT_FOUND:
                raise NotStored(f"{what} is not stored in the Shared Data Layer") from None
            raise
