"""``/v1/models``: the model registry, read from the SDL over Zenoh, and a fine-tuned model
beside the from-scratch reference in its own city at the quality it reached."""

from __future__ import annotations

import json

from fastapi import APIRouter, HTTPException, Response

from services.model_schemas import ModelDetail, ModelSummary
from services.non_rt_ric.api.deps import RegistryDep
from services.non_rt_ric.api.schemas.common import Id, ScenarioName
from services.non_rt_ric.api.schemas.models import ModelList, ScratchComparison
from services.non_rt_ric.bus.registry import NotStored, Registry, Unusable
from services.non_rt_ric.core import scenarios
from services.runtime import attachment
from uavoran.env.generated import pool_names
from uavoran.studies.reference import compare_with_scratch, finetune_figures
from uavoran.wire.messages import ModelArtifact

router = APIRouter(prefix="/v1/models", tags=["models"])


def _model(registry: Registry, model_id: str) -> ModelArtifact:
    try:
        return registry.model(model_id)
    except NotStored as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None


@router.get("")
def list_models(registry: RegistryDep, scenario: ScenarioName | None = None) -> ModelList:
    """Registered models newest first (of ``scenario`` if given: a scenario, or a pool of
    generated cities such as the generalist's ``generated-256``; 422 if it is unknown)."""
    if scenario is not None and pool_names(scenario) == (scenario,):
        scenarios.resolve(scenario)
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


@router.get("/{model_id}/scratch-reference")
def get_scratch_reference(model_id: Id, registry: RegistryDep) -> ScratchComparison:
    """A fine-tuned model's episodes, training CPU seconds and energy, and the gap it reached,
    beside what training from scratch *in the same city and world* (map error) needed to
    first reach that gap (success >= 95 %): the reference shipped with the package
    (Kaplan-Meier medians over its seeds), or a note that there is none. Never its parent's
    training in another city. 409 for a model trained from scratch: nothing to compare."""
    artifact = _model(registry, model_id)
    if not artifact.parent_model_id:
        raise HTTPException(
            status_code=409, detail=f"model {model_id} was trained from scratch: no fine-tune"
        )
    figures = finetune_figures(
        artifact.model_id,
        artifact.scenario,
        json.loads(artifact.metrics_json or "{}"),
        json.loads(artifact.config_json or "{}"),
    )
    return ScratchComparison(**compare_with_scratch(figures))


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
