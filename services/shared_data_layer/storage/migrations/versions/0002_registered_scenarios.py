"""Registered scenarios: launch and target areas and S_max of a city whose radio map is the
``radio_maps`` row of the same name.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-17
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Apply the revision."""
    op.create_table(
        "scenarios",
        sa.Column("name", sa.String(length=128), nullable=False),
        sa.Column("description", sa.Text(), nullable=False),
        sa.Column("launch_area", sa.JSON(), nullable=False),
        sa.Column("target_area", sa.JSON(), nullable=False),
        sa.Column("max_steps", sa.Integer(), nullable=False),
        sa.Column("upload_sha256", sa.String(length=64), nullable=False),
        sa.Column("stored_unix_ms", sa.BigInteger(), nullable=False),
        sa.ForeignKeyConstraint(
            ["name"], ["radio_maps.name"], name=op.f("fk_scenarios_name_radio_maps")
        ),
        sa.PrimaryKeyConstraint("name", name=op.f("pk_scenarios")),
        sa.UniqueConstraint("upload_sha256", name=op.f("uq_scenarios_upload_sha256")),
    )


def downgrade() -> None:
    """Revert the revision."""
    op.drop_table("scenarios")
