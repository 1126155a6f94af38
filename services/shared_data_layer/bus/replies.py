"""Building replies from rows: ModelArtifact, ModelRegistered, Scenario."""

from __future__ import annotations

from services.shared_data_layer.storage.tables import ModelRow, ScenarioRow, TelemetryRow
from uavoran.jsonio import strict_json
from uavoran.wire.messages import (
    Area,
    ModelArtifact,
    ModelRegistered,
    RadioMap,
    Scenario,
    Telemetry,
)


def model_artifact(row: ModelRow, *, weights: bool) -> ModelArtifact:
    """The ModelArtifact of a stored model; without ``weights`` its safetensors is empty."""
    return ModelArtifact(
        model_id=row.id,
        scenario=row.scenario,
        parent_model_id=row.parent_id or "",
        sha256=row.sha256,
        config_json=strict_json(row.config),
        metrics_json=strict_json(row.metrics),
        created_unix_ms=row.created_unix_ms,
        safetensors=row.weights if weights else b"",
        size_bytes=row.size_bytes,
        withheld=row.withheld,
    )


def model_registered(row: ModelRow) -> ModelRegistered:
    """The registry event announcing a stored model."""
    return ModelRegistered(
        model_id=row.id,
        scenario=row.scenario,
        parent_model_id=row.parent_id or "",
        sha256=row.sha256,
        created_unix_ms=row.created_unix_ms,
        size_bytes=row.size_bytes,
        withheld=row.withheld,
    )


def scenario_message(row: ScenarioRow, radio_map: bytes | None) -> Scenario:
    """The Scenario of a registered scenario, with its map (the stored ``RadioMap`` bytes)
    unless ``radio_map`` is None."""
    message = Scenario(
        name=row.name,
        description=row.description,
        launch_area=Area(**row.launch_area),
        target_area=Area(**row.target_area),
        max_steps=row.max_steps,
    )
    if radio_map is not None:
        message.radio_map.CopyFrom(RadioMap.FromString(radio_map))
    return message


def telemetry_message(row: TelemetryRow) -> Telemetry:
    """The Telemetry sample a stored row was made of (a measurement a row stored before
    samples carried them does not have: unset)."""
    values = {field.name: getattr(row, field.name) for field in Telemetry.DESCRIPTOR.fields}
    return Telemetry(**{name: value for name, value in values.items() if value is not None})
