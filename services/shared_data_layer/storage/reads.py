"""Reads of the store: models (by id, latest, lineage, list), radio maps, registered
scenarios, runs, missions, telemetry."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from sqlalchemy import Integer, cast, exists, func, select
from sqlalchemy.orm import Session, undefer

from services.shared_data_layer.storage.tables import (
    FusedMapRow,
    MissionResultRow,
    MissionRow,
    ModelRow,
    RadioMapRow,
    ScenarioRow,
    TelemetryRow,
    TrainingRunRow,
)

_NEWEST_FIRST = (ModelRow.created_unix_ms.desc(), ModelRow.stored_unix_ms.desc(), ModelRow.id)


def model(session: Session, model_id: str, *, weights: bool = False) -> ModelRow | None:
    """The model ``model_id`` (its weights loaded too if ``weights``), or None."""
    options = [undefer(ModelRow.weights)] if weights else []
    return session.get(ModelRow, model_id, options=options)


def latest_model(
    session: Session, scenario: str | None = None, *, weights: bool = False
) -> ModelRow | None:
    """The newest model (largest ``created_unix_ms``) that is not withheld, of ``scenario``
    if given, or None."""
    query = select(ModelRow).where(ModelRow.withheld.is_(False)).order_by(*_NEWEST_FIRST).limit(1)
    if scenario is not None:
        query = query.where(ModelRow.scenario == scenario)
    if weights:
        query = query.options(undefer(ModelRow.weights))
    return session.scalar(query)


def lineage(session: Session, row: ModelRow) -> list[ModelRow]:
    """``row``, its parent, the parent's parent... back to the root (a from-scratch model)."""
    chain = [row]
    seen = {row.id}
    while chain[-1].parent_id is not None and chain[-1].parent_id not in seen:
        parent = session.get(ModelRow, chain[-1].parent_id)
        if parent is None:
            break
        chain.append(parent)
        seen.add(parent.id)
    return chain


def models(
    session: Session, scenario: str | None = None, *, limit: int = 100, offset: int = 0
) -> Sequence[ModelRow]:
    """Models newest first, of ``scenario`` if given, without their weights."""
    query = select(ModelRow).order_by(*_NEWEST_FIRST).limit(limit).offset(offset)
    if scenario is not None:
        query = query.where(ModelRow.scenario == scenario)
    return session.scalars(query).all()


def radio_map(session: Session, name: str) -> RadioMapRow | None:
    """The stored radio map ``name`` with its message bytes, or None."""
    return session.get(RadioMapRow, name, options=[undefer(RadioMapRow.message)])


def fused_map(session: Session, scenario: str, version: int | None = None) -> FusedMapRow | None:
    """Version ``version`` of ``scenario``'s fused map (None: the newest) with its message
    bytes, or None."""
    query = select(FusedMapRow).where(FusedMapRow.scenario == scenario)
    if version is not None:
        query = query.where(FusedMapRow.version == version)
    query = query.order_by(FusedMapRow.version.desc()).limit(1)
    return session.scalar(query.options(undefer(FusedMapRow.message)))


def scenario(session: Session, name: str) -> ScenarioRow | None:
    """The registered scenario ``name``, or None."""
    return session.get(ScenarioRow, name)


def scenarios(session: Session, *, limit: int = 1000) -> Sequence[ScenarioRow]:
    """Registered scenarios by name."""
    return session.scalars(select(ScenarioRow).order_by(ScenarioRow.name).limit(limit)).all()


def training_run(session: Session, run_id: str) -> TrainingRunRow | None:
    """The training run ``run_id``, or None."""
    return session.get(TrainingRunRow, run_id)


def mission(session: Session, mission_id: str) -> MissionRow | None:
    """The mission ``mission_id``, or None."""
    return session.get(MissionRow, mission_id)


def mission_result(session: Session, mission_id: str) -> MissionResultRow | None:
    """The result of mission ``mission_id``, or None."""
    return session.get(MissionResultRow, mission_id)


def has_telemetry(session: Session, mission_id: str) -> bool:
    """Whether any telemetry sample names ``mission_id``."""
    return bool(session.scalar(select(exists().where(TelemetryRow.mission_id == mission_id))))


def telemetry(
    session: Session,
    mission_id: str,
    *,
    uav_id: str | None = None,
    after_step: int = -1,
    limit: int = 10_000,
) -> Sequence[TelemetryRow]:
    """Telemetry of a mission in step order (then arrival order), steps > ``after_step``."""
    query = (
        select(TelemetryRow)
        .where(TelemetryRow.mission_id == mission_id, TelemetryRow.step > after_step)
        .order_by(TelemetryRow.step, TelemetryRow.id)
        .limit(limit)
    )
    if uav_id is not None:
        query = query.where(TelemetryRow.uav_id == uav_id)
    return session.scalars(query).all()


def measured_cells(
    session: Session,
    scenario: str,
    origin_m: tuple[float, float],
    cell_size_m: float,
    shape: tuple[int, int],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What flights measured in ``scenario``, per cell of its map's grid: ``(cells``
    (row-major indices, ascending), ``count, sum_db, sum_sq_db2)`` of the stored samples'
    ``measured_sinr_db``. Aggregated from the telemetry table when asked, so a sample stored
    once counts once, whatever was sent twice, and nothing is kept that could disagree with
    the samples (one grouped scan of the scenario's missions' samples). Every mission of a
    scenario is taken to fly the same world: the layer does not tell apart missions flown with
    different map-error settings (a simulation's device; a real city has one truth)."""
    ny, nx = shape
    x0, y0 = origin_m
    # the cell of a position at or past the origin: SQLite's cast truncates, PostgreSQL's
    # rounds (so it takes the floor first)
    floor = func.floor if session.get_bind().dialect.name != "sqlite" else (lambda v: v)
    ix = cast(floor((TelemetryRow.x_m - x0) / cell_size_m), Integer)
    iy = cast(floor((TelemetryRow.y_m - y0) / cell_size_m), Integer)
    measured = TelemetryRow.measured_sinr_db
    query = (
        select(iy, ix, func.count(), func.sum(measured), func.sum(measured * measured))
        .join(MissionRow, MissionRow.id == TelemetryRow.mission_id)
        .where(
            MissionRow.scenario == scenario,
            measured.is_not(None),
            TelemetryRow.x_m >= x0,
            TelemetryRow.y_m >= y0,
            TelemetryRow.x_m < x0 + nx * cell_size_m,
            TelemetryRow.y_m < y0 + ny * cell_size_m,
        )
        .group_by(iy, ix)
    )
    # (a position a rounding short of the far edge can land one cell past it: left out)
    rows = [r for r in session.execute(query).all() if 0 <= r[0] < ny and 0 <= r[1] < nx]
    cells = np.array([r[0] * nx + r[1] for r in rows], dtype=np.int64)
    order = np.argsort(cells)
    columns = (
        np.array([r[i] for r in rows], dtype=dtype)[order]
        for i, dtype in ((2, np.int64), (3, np.float64), (4, np.float64))
    )
    return (cells[order], *columns)  # type: ignore[return-value]
