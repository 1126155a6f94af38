"""Withheld models and the promotion gate of a mission's fine-tune: ``models.withheld`` (a
stored model that is never the latest of its scenario) and, per mission result, the
fine-tune, whether it was promoted and the gate's verdict.

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-17
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Apply the revision."""
    op.add_column(
        "models", sa.Column("withheld", sa.Boolean(), server_default=sa.false(), nullable=False)
    )
    op.add_column(
        "mission_results", sa.Column("finetuned_model_id", sa.String(length=128), nullable=True)
    )
    op.add_column(
        "mission_results",
        sa.Column("finetune_promoted", sa.Boolean(), server_default=sa.false(), nullable=False),
    )
    op.add_column(
        "mission_results", sa.Column("gate_detail", sa.Text(), server_default="", nullable=False)
    )


def downgrade() -> None:
    """Revert the revision."""
    with op.batch_alter_table("mission_results") as batch:
        batch.drop_column("gate_detail")
        batch.drop_column("finetune_promoted")
        batch.drop_column("finetuned_model_id")
    with op.batch_alter_table("models") as batch:
        batch.drop_column("withheld")
