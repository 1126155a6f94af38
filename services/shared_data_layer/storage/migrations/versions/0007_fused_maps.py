"""The twin's fused maps: ``fused_maps``, one row per version of a scenario's map fused from
flights; and the map version every mission and its result flew on (``map_version``, 0: the
prediction, as every mission stored before this revision flew).

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-24
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Apply the revision."""
    op.create_table(
        "fused_maps",
        sa.Column("id", sa.String(128), nullable=False),
        sa.Column("scenario", sa.String(128), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False),
        sa.Column("samples", sa.BigInteger(), nullable=False),
        sa.Column("cells_observed", sa.Integer(), nullable=False),
        sa.Column("created_unix_ms", sa.BigInteger(), nullable=False),
        sa.Column("message", sa.LargeBinary(), nullable=False),
        sa.Column("upload_sha256", sa.String(64), nullable=False),
        sa.Column("stored_unix_ms", sa.BigInteger(), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_fused_maps")),
        sa.UniqueConstraint("scenario", "version", name=op.f("uq_fused_maps_scenario")),
        sa.UniqueConstraint("upload_sha256", name=op.f("uq_fused_maps_upload_sha256")),
    )
    op.create_index(op.f("ix_fused_maps_scenario"), "fused_maps", ["scenario"])
    for table in ("missions", "mission_results"):
        op.add_column(
            table, sa.Column("map_version", sa.Integer(), server_default="0", nullable=False)
        )


def downgrade() -> None:
    """Revert the revision."""
    for table in ("missions", "mission_results"):
        with op.batch_alter_table(table) as batch:
            batch.drop_column("map_version")
    op.drop_index("ix_fused_maps_scenario", table_name="fused_maps")
    op.drop_table("fused_maps")
