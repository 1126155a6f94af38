"""Telemetry stored once per ``(uav_id, mission_id, step)``: the SDL fetches the samples it
missed from the UAVs' caches (on its start and after a gap), some of them already stored, so
the key is unique and a sample received again is skipped. Rows stored twice before this
revision are reduced to their first.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-17
"""

from collections.abc import Sequence

from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Apply the revision."""
    op.execute(
        "DELETE FROM telemetry WHERE id NOT IN "
        "(SELECT MIN(id) FROM telemetry GROUP BY uav_id, mission_id, step)"
    )
    with op.batch_alter_table("telemetry") as batch:
        batch.create_unique_constraint(
            "uq_telemetry_uav_mission_step", ["uav_id", "mission_id", "step"]
        )


def downgrade() -> None:
    """Revert the revision."""
    with op.batch_alter_table("telemetry") as batch:
        batch.drop_constraint("uq_telemetry_uav_mission_step", type_="unique")
