"""``/v1/models``: the model registry, read from the SDL over Zenoh."""

from __future__ import annotations

import json

from fastapi import APIRouter, HTTPException, Response

from services.non_rt_ric.api.deps import RegistryDep
from services.non_rt_ric.api.schemas.common import Id, ScenarioName
from services.non_rt_ric.api.schemas.models import ModelDetail, ModelList, ModelSummary
from services.non_rt_ric.bus.registry import NotStored, Registry, Unusable
from services.runtime import attachment
from uavoran.wire.messages import ModelArtifact

router = APIRouter(prefix="/v1/models", tags=["models"])


def _model(registry: Registry, model_id: str) -> ModelArtifact:
    try:
        return registry.model(model_id)
    except NotStored as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None


@router.get("")
def list_models(registry: RegistryDep, scenario: ScenarioName | None = None) -> ModelList:
    """Registered models newest first (of ``scenario`` if given)."""
    return ModelList(models=[ModelSummary.of(a) for a in registry.models(scenario)])


@router.get("/{model_id}")
def get_model(model_id: Id, registry: RegistryDep) -> ModelDetail:
    """One model: configuration, metrics, and its lineage back to the root."""
    artifact = _model(registry, model_id)
    return ModelDetail(
        **ModelSummary.of(artifact).model_dump(),
        config=json.loads(artifact.config_json or "{}"),
        metrics=json.loads(artifact.metrics_json or "{}"),
        lineage=[ModelSummary.of(a) for a in registry.lineage(artifact)],
    )


@router.get(
    "/{model_id}/weights",
    response_class=Response,
    responses={200: {"content": {"application/octet-stream": {}}}},
)
def get_weights(model_id: Id, registry: RegistryDep) -> Response:
    """The model's safetensors file, checked against its SHA-256 (``ETag``)."""
    try:
        artifact = registry.weights(model_id)
    except NotStored as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None
    except Unusable as exc:
        raise HTTPException(status_code=502, detail=str(exc)) from None
    return Response(
        content=artifact.safetensors,
        media_type="application/octet-stream",
        headers={
            "Content-Disposition": attachment(f"{model_id}.safetensors"),
            "ETag": f'"{artifact.sha256}"',
        },
    )
