"""SQLAlchemy 2 ORM tables of the Shared Data Layer (the schema of its migrations,
``migrations/versions``).

Every uploaded row keeps ``upload_sha256``, the SHA-256 of the exact payload bytes it came
from: an upload retried with the same bytes finds its row and gets the same id back.
Times are ``*_unix_ms`` [ms since the Unix epoch]; JSON columns hold JSON objects or arrays.
"""

from __future__ import annotations

from typing import Any, ClassVar

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    MetaData,
    String,
    Text,
    UniqueConstraint,
    false,
    true,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

ID_LENGTH = 128
"""Longest id (model, run, mission, uav, scenario) the tables hold [characters]."""

NAMING = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


class Base(DeclarativeBase):
    """Declarative base with explicit constraint names (stable across SQLite and PostgreSQL)."""

    metadata = MetaData(naming_convention=NAMING)
    type_annotation_map: ClassVar[dict[Any, Any]] = {dict[str, Any]: JSON, list[Any]: JSON}


def _id(*args: Any, **kwargs: Any) -> Any:
    """An id column (``String(ID_LENGTH)``)."""
    return mapped_column(String(ID_LENGTH), *args, **kwargs)


def _digest(**kwargs: Any) -> Any:
    """A hex SHA-256 column."""
    return mapped_column(String(64), **kwargs)


class RadioMapRow(Base):
    """A scenario's radio map; ``message`` is the serialized ``uavoran.v1.RadioMap``."""

    __tablename__ = "radio_maps"

    name: Mapped[str] = _id(primary_key=True)
    ny: Mapped[int] = mapped_column(Integer)
    nx: Mapped[int] = mapped_column(Integer)
    cell_size_m: Mapped[float] = mapped_column(Float)
    origin_x_m: Mapped[float] = mapped_column(Float)
    origin_y_m: Mapped[float] = mapped_column(Float)
    altitude_m: Mapped[float] = mapped_column(Float)
    source: Mapped[str] = mapped_column(Text)
    message: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    upload_sha256: Mapped[str] = _digest(unique=True)
    stored_unix_ms: Mapped[int] = mapped_column(BigInteger)


class FusedMapRow(Base):
    """One version of a scenario's map fused from flights (the rApp's); ``message`` is the
    serialized ``uavoran.v1.FusedMap``; ``id`` is ``{scenario}@{version}``."""

    __tablename__ = "fused_maps"
    __table_args__ = (UniqueConstraint("scenario", "version"),)

    id: Mapped[str] = _id(primary_key=True)
    scenario: Mapped[str] = _id(index=True)
    version: Mapped[int] = mapped_column(Integer)
    samples: Mapped[int] = mapped_column(BigInteger)
    cells_observed: Mapped[int] = mapped_column(Integer)
    created_unix_ms: Mapped[int] = mapped_column(BigInteger)
    message: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    upload_sha256: Mapped[str] = _digest(unique=True)
    stored_unix_ms: Mapped[int] = mapped_column(BigInteger)


class ScenarioRow(Base):
    """A registered scenario: launch and target areas [m] (``Area`` fields) and S_max; its
    radio map is the ``radio_maps`` row of the same name."""

    __tablename__ = "scenarios"

    name: Mapped[str] = _id(ForeignKey("radio_maps.name"), primary_key=True)
    description: Mapped[str] = mapped_column(Text)
    launch_area: Mapped[dict[str, Any]]
    target_area: Mapped[dict[str, Any]]
    max_steps: Mapped[int] = mapped_column(Integer)
    upload_sha256: Mapped[str] = _digest(unique=True)
    stored_unix_ms: Mapped[int] = mapped_column(BigInteger)
    radio_map: Mapped[RadioMapRow] = relationship()
    """The map (stored before the scenario when both are new)."""


class ModelRow(Base):
    """A trained model: metadata, lineage (``parent_id``) and its safetensors weights;
    ``withheld``: stored, never the latest of its scenario (a fine-tune that failed its
    promotion gate); ``announced``: its ``ModelRegistered`` event was published (false from
    the upload's own transaction until then: the registry's outbox)."""

    __tablename__ = "models"
    __table_args__ = (Index("ix_models_scenario_created", "scenario", "created_unix_ms"),)

    id: Mapped[str] = _id(primary_key=True)
    scenario: Mapped[str] = _id()
    parent_id: Mapped[str | None] = _id(ForeignKey("models.id"), index=True)
    sha256: Mapped[str] = _digest(index=True)
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    config: Mapped[dict[str, Any]]
    metrics: Mapped[dict[str, Any]]
    created_unix_ms: Mapped[int] = mapped_column(BigInteger, index=True)
    withheld: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    announced: Mapped[bool] = mapped_column(
        Boolean, default=False, server_default=true(), index=True
    )
    weights: Mapped[bytes] = mapped_column(LargeBinary, deferred=True)
    upload_sha256: Mapped[str] = _digest(unique=True)
    stored_unix_ms: Mapped[int] = mapped_column(BigInteger)


class TrainingRunRow(Base):
    """One training run: per-episode curve, energy and how it was obtained, Table I metrics."""

    __tablename__ = "training_runs"

    id: Mapped[str] = _id(primary_key=True)
    scenario: Mapped[str] = _id()
    model_id: Mapped[str | None] = _id(index=True)
    parent_model_id: Mapped[str | None] = _id()
    mission_id: Mapped[str | None] = _id(index=True)
    uav_id: Mapped[str | None] = _id()
    episodes: Mapped[int] = mapped_column(Integer)
    seed: Mapped[int] = mapped_column(BigInteger)
    config: Mapped[dict[str, Any]]
    curve: Mapped[dict[str, Any]]
    energy_wh: Mapped[float] = mapped_column(Float)
    energy_method: Mapped[str] = mapped_column(Text)
    energy_measured: Mapped[bool] = mapped_column(Boolean)
    wall_time_s: Mapped[float] = mapped_column(Float)
    metrics: Mapped[dict[str, Any]]
    started_unix_ms: Mapped[int] = mapped_column(BigInteger)
    finished_unix_ms: Mapped[int] = mapped_column(BigInteger)
    upload_sha256: Mapped[str] = _digest(unique=True)
    stored_unix_ms: Mapped[int] = mapped_column(BigInteger)


class MissionRow(Base):
    """A mission as the rApp sent it: users or target area, target, base model, budget."""

    __tablename__ = "missions"

    id: Mapped[str] = _id(primary_key=True)
    uav_id: Mapped[str] = _id(index=True)
    scenario: Mapped[str] = _id()
    users_xy_m: Mapped[list[Any]]
    target_area: Mapped[dict[str, Any] | None]
    target_x_m: Mapped[float | None] = mapped_column(Float)
    target_y_m: Mapped[float | None] = mapped_column(Float)
    start_x_m: Mapped[float | None] = mapped_column(Float)
    start_y_m: Mapped[float | None] = mapped_column(Float)
    base_model_id: Mapped[str | None] = _id()
    finetune_episodes: Mapped[int] = mapped_column(Integer)
    tolerance_m: Mapped[float] = mapped_column(Float)
    map_version: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    created_unix_ms: Mapped[int] = mapped_column(BigInteger)
    upload_sha256: Mapped[str] = _digest(unique=True)
    stored_unix_ms: Mapped[int] = mapped_column(BigInteger)


class MissionResultRow(Base):
    """The outcome of a mission (one per mission: ``id`` is the mission id)."""

    __tablename__ = "mission_results"

    id: Mapped[str] = _id(primary_key=True)
    uav_id: Mapped[str] = _id(index=True)
    scenario: Mapped[str] = _id()
    model_id: Mapped[str | None] = _id()
    training_run_id: Mapped[str | None] = _id()
    reached: Mapped[bool] = mapped_column(Boolean)
    steps: Mapped[int] = mapped_column(Integer)
    outage_events: Mapped[float] = mapped_column(Float)
    cost: Mapped[float] = mapped_column(Float)
    optimal_cost: Mapped[float | None] = mapped_column(Float)
    trajectory_xy_m: Mapped[list[Any]]
    energy_wh: Mapped[float] = mapped_column(Float)
    xapp_actions: Mapped[int] = mapped_column(Integer)
    local_fallback_actions: Mapped[int] = mapped_column(Integer)
    started_unix_ms: Mapped[int] = mapped_column(BigInteger)
    finished_unix_ms: Mapped[int] = mapped_column(BigInteger)
    finetuned_model_id: Mapped[str | None] = _id(nullable=True)
    finetune_promoted: Mapped[bool] = mapped_column(Boolean, default=False, server_default=false())
    gate_detail: Mapped[str] = mapped_column(Text, default="", server_default="")
    map_version: Mapped[int] = mapped_column(Integer, default=0, server_default="0")
    upload_sha256: Mapped[str] = _digest(unique=True)
    stored_unix_ms: Mapped[int] = mapped_column(BigInteger)


class TelemetryRow(Base):
    """One telemetry sample of one UAV step."""

    __tablename__ = "telemetry"
    __table_args__ = (
        Index("ix_telemetry_mission_step", "mission_id", "step"),
        UniqueConstraint("uav_id", "mission_id", "step", name="uq_telemetry_uav_mission_step"),
    )

    id: Mapped[int] = mapped_column(
        BigInteger().with_variant(Integer, "sqlite"), primary_key=True, autoincrement=True
    )
    uav_id: Mapped[str] = _id(index=True)
    mission_id: Mapped[str] = _id()
    step: Mapped[int] = mapped_column(Integer)
    time_unix_ms: Mapped[int] = mapped_column(BigInteger)
    x_m: Mapped[float] = mapped_column(Float)
    y_m: Mapped[float] = mapped_column(Float)
    altitude_m: Mapped[float] = mapped_column(Float)
    target_x_m: Mapped[float] = mapped_column(Float)
    target_y_m: Mapped[float] = mapped_column(Float)
    action: Mapped[int] = mapped_column(Integer)
    sinr_db: Mapped[float] = mapped_column(Float)
    outage: Mapped[float] = mapped_column(Float)
    reached: Mapped[bool] = mapped_column(Boolean)
    energy_wh: Mapped[float] = mapped_column(Float)
    model_id: Mapped[str] = _id()
    local_fallback: Mapped[bool] = mapped_column(Boolean)
    given_sinr_db: Mapped[float | None] = mapped_column(Float, nullable=True)
    measured_sinr_db: Mapped[float | None] = mapped_column(Float, nullable=True)
    measured_outage: Mapped[bool | None] = mapped_column(Boolean, nullable=True)
