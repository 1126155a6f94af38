"""The registry's announcements as a transactional outbox: ``models.announced``, written
false in the upload's own transaction and set once the ``ModelRegistered`` event is
published, so a model committed by an SDL that died before announcing it is announced by the
next one. Models stored before this revision count as announced.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-24
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    """Apply the revision."""
    op.add_column(
        "models", sa.Column("announced", sa.Boolean(), server_default=sa.true(), nullable=False)
    )
    op.create_index("ix_models_announced", "models", ["announced"])


def downgrade() -> None:
    """Revert the revision."""
    op.drop_index("ix_models_announced", table_name="models")
    with op.batch_alter_table("models") as batch:
        batch.drop_column("announced")
