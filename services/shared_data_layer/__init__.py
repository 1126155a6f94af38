"""Shared Data Layer: the system's SQL store (SQLAlchemy 2 + Alembic; SQLite or PostgreSQL)
served over Zenoh (model / radio map queryables, acknowledged idempotent uploads, batched
telemetry ingest) and a read-only REST API (FastAPI). See ``docs/services.md`` and ``docs/wire.md``.

Entry points: :class:`~services.shared_data_layer.app.SharedDataLayer`,
:func:`~services.shared_data_layer.app.main` (until SIGINT/SIGTERM).
"""
