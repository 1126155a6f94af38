"""Initial schema: radio maps, models, training runs, missions, mission results, telemetry.

Revision ID: 0001
Revises:
Create Date: 2026-12-13
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0001"
down_revision: str | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Apply the revision."""
    op.create_table(
        "mission_results",
        sa.Column("id", sa.String(length=128), nullable=False),
        sa.Column("uav_id", sa.String(length=128), nullable=False),
        sa.Column("scenario", sa.String(length=128), nullable=False),
        sa.Column("model_id", sa.String(length=128), nullable=True),
        sa.Column("training_run_id", sa.String(length=128), nullable=True),
        sa.Column("reached", sa.Boolean(), nullable=False),
        sa.Column("steps", sa.Integer(), nullable=False),
        sa.Column("outage_events", sa.Float(), nullable=False),
        sa.Column("cost", sa.Float(), nullable=False),
        sa.Column("optimal_cost", sa.Float(), nullable=True),
        sa.Column("trajectory_xy_m", sa.JSON(), nullable=False),
        sa.Column("energy_wh", sa.Float(), nullable=False),
        sa.Column("xapp_actions", sa.Integer(), nullable=False),
        sa.Column("local_fallback_actions", sa.Integer(), nullable=False),
        sa.Column("started_unix_ms", sa.BigInteger(), nullable=False),
        sa.Column("finished_unix_ms", sa.BigInteger(), nullable=False),
        sa.Column("upload_sha256", sa.String(length=64), nullable=False),
        sa.Column("stored_unix_ms", sa.BigInteger(), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_mission_results")),
        sa.UniqueConstraint("upload_sha256", name=op.f("uq_mission_results_upload_sha256")),
    )
    with op.batch_alter_table("mission_results", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_mission_results_uav_id"), ["uav_id"], unique=False)

    op.create_table(
        "missions",
        sa.Column("id", sa.String(length=128), nullable=False),
        sa.Column("uav_id", sa.String(length=128), nullable=False),
        sa.Column("scenario", sa.String(length=128), nullable=False),
        sa.Column("users_xy_m", sa.JSON(), nullable=False),
        sa.Column("target_area", sa.JSON(), nullable=True),
        sa.Column("target_x_m", sa.Float(), nullable=True),
        sa.Column("target_y_m", sa.Float(), nullable=True),
        sa.Column("start_x_m", sa.Float(), nullable=True),
        sa.Column("start_y_m", sa.Float(), nullable=True),
        sa.Column("base_model_id", sa.String(length=128), nullable=True),
        sa.Column("finetune_episodes", sa.Integer(), nullable=False),
        sa.Column("tolerance_m", sa.Float(), nullable=False),
        sa.Column("created_unix_ms", sa.BigInteger(), nullable=False),
        sa.Column("upload_sha256", sa.String(length=64), nullable=False),
        sa.Column("stored_unix_ms", sa.BigInteger(), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_missions")),
        sa.UniqueConstraint("upload_sha256", name=op.f("uq_missions_upload_sha256")),
    )
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_missions_uav_id"), ["uav_id"], unique=False)

    op.create_table(
        "models",
        sa.Column("id", sa.String(length=128), nullable=False),
        sa.Column("scenario", sa.String(length=128), nullable=False),
        sa.Column("parent_id", sa.String(length=128), nullable=True),
        sa.Column("sha256", sa.String(length=64), nullable=False),
        sa.Column("size_bytes", sa.BigInteger(), nullable=False),
        sa.Column("config", sa.JSON(), nullable=False),
        sa.Column("metrics", sa.JSON(), nullable=False),
        sa.Column("created_unix_ms", sa.BigInteger(), nullable=False),
        sa.Column("weights", sa.LargeBinary(), nullable=False),
        sa.Column("upload_sha256", sa.String(length=64), nullable=False),
        sa.Column("stored_unix_ms", sa.BigInteger(), nullable=False),
        sa.ForeignKeyConstraint(
            ["parent_id"], ["models.id"], name=op.f("fk_models_parent_id_models")
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_models")),
        sa.UniqueConstraint("upload_sha256", name=op.f("uq_models_upload_sha256")),
    )
    with op.batch_alter_table("models", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_models_created_unix_ms"), ["created_unix_ms"], unique=False
        )
        batch_op.create_index(batch_op.f("ix_models_parent_id"), ["parent_id"], unique=False)
        batch_op.create_index(
            "ix_models_scenario_created", ["scenario", "created_unix_ms"], unique=False
        )
        batch_op.create_index(batch_op.f("ix_models_sha256"), ["sha256"], unique=False)

    if op.get_bind().dialect.name == "postgresql":
        # Float weights hardly compress: skip TOAST's compression attempt (halves the
        # time to store a 1 MB model); they are still stored out of line.
        op.execute("ALTER TABLE models ALTER COLUMN weights SET STORAGE EXTERNAL")
    op.create_table(
        "radio_maps",
        sa.Column("name", sa.String(length=128), nullable=False),
        sa.Column("ny", sa.Integer(), nullable=False),
        sa.Column("nx", sa.Integer(), nullable=False),
        sa.Column("cell_size_m", sa.Float(), nullable=False),
        sa.Column("origin_x_m", sa.Float(), nullable=False),
        sa.Column("origin_y_m", sa.Float(), nullable=False),
        sa.Column("altitude_m", sa.Float(), nullable=False),
        sa.Column("source", sa.Text(), nullable=False),
        sa.Column("message", sa.LargeBinary(), nullable=False),
        sa.Column("upload_sha256", sa.String(length=64), nullable=False),
        sa.Column("stored_unix_ms", sa.BigInteger(), nullable=False),
        sa.PrimaryKeyConstraint("name", name=op.f("pk_radio_maps")),
        sa.UniqueConstraint("upload_sha256", name=op.f("uq_radio_maps_upload_sha256")),
    )
    op.create_table(
        "telemetry",
        sa.Column(
            "id",
            sa.BigInteger().with_variant(sa.Integer(), "sqlite"),
            autoincrement=True,
            nullable=False,
        ),
        sa.Column("uav_id", sa.String(length=128), nullable=False),
        sa.Column("mission_id", sa.String(length=128), nullable=False),
        sa.Column("step", sa.Integer(), nullable=False),
        sa.Column("time_unix_ms", sa.BigInteger(), nullable=False),
        sa.Column("x_m", sa.Float(), nullable=False),
        sa.Column("y_m", sa.Float(), nullable=False),
        sa.Column("altitude_m", sa.Float(), nullable=False),
        sa.Column("target_x_m", sa.Float(), nullable=False),
        sa.Column("target_y_m", sa.Float(), nullable=False),
        sa.Column("action", sa.Integer(), nullable=False),
        sa.Column("sinr_db", sa.Float(), nullable=False),
        sa.Column("outage", sa.Float(), nullable=False),
        sa.Column("reached", sa.Boolean(), nullable=False),
        sa.Column("energy_wh", sa.Float(), nullable=False),
        sa.Column("model_id", sa.String(length=128), nullable=False),
        sa.Column("local_fallback", sa.Boolean(), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_telemetry")),
    )
    with op.batch_alter_table("telemetry", schema=None) as batch_op:
        batch_op.create_index("ix_telemetry_mission_step", ["mission_id", "step"], unique=False)
        batch_op.create_index(batch_op.f("ix_telemetry_uav_id"), ["uav_id"], unique=False)

    op.create_table(
        "training_runs",
        sa.Column("id", sa.String(length=128), nullable=False),
        sa.Column("scenario", sa.String(length=128), nullable=False),
        sa.Column("model_id", sa.String(length=128), nullable=True),
        sa.Column("parent_model_id", sa.String(length=128), nullable=True),
        sa.Column("mission_id", sa.String(length=128), nullable=True),
        sa.Column("uav_id", sa.String(length=128), nullable=True),
        sa.Column("episodes", sa.Integer(), nullable=False),
        sa.Column("seed", sa.BigInteger(), nullable=False),
        sa.Column("config", sa.JSON(), nullable=False),
        sa.Column("curve", sa.JSON(), nullable=False),
        sa.Column("energy_wh", sa.Float(), nullable=False),
        sa.Column("energy_method", sa.Text(), nullable=False),
        sa.Column("energy_measured", sa.Boolean(), nullable=False),
        sa.Column("wall_time_s", sa.Float(), nullable=False),
        sa.Column("metrics", sa.JSON(), nullable=False),
        sa.Column("started_unix_ms", sa.BigInteger(), nullable=False),
        sa.Column("finished_unix_ms", sa.BigInteger(), nullable=False),
        sa.Column("upload_sha256", sa.String(length=64), nullable=False),
        sa.Column("stored_unix_ms", sa.BigInteger(), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_training_runs")),
        sa.UniqueConstraint("upload_sha256", name=op.f("uq_training_runs_upload_sha256")),
    )
    with op.batch_alter_table("training_runs", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_training_runs_mission_id"), ["mission_id"], unique=False
        )
        batch_op.create_index(batch_op.f("ix_training_runs_model_id"), ["model_id"], unique=False)


def downgrade() -> None:
    """Revert the revision."""
    with op.batch_alter_table("training_runs", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_training_runs_model_id"))
        batch_op.drop_index(batch_op.f("ix_training_runs_mission_id"))

    op.drop_table("training_runs")
    with op.batch_alter_table("telemetry", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_telemetry_uav_id"))
        batch_op.drop_index("ix_telemetry_mission_step")

    op.drop_table("telemetry")
    op.drop_table("radio_maps")
    with op.batch_alter_table("models", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_models_sha256"))
        batch_op.drop_index("ix_models_scenario_created")
        batch_op.drop_index(batch_op.f("ix_models_parent_id"))
        batch_op.drop_index(batch_op.f("ix_models_created_unix_ms"))

    op.drop_table("models")
    with op.batch_alter_table("missions", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_missions_uav_id"))

    op.drop_table("missions")
    with op.batch_alter_table("mission_results", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_mission_results_uav_id"))

    op.drop_table("mission_results")
