"""What a UAV measured where it flew: ``telemetry.given_sinr_db`` (the map it was given),
``measured_sinr_db`` (one fading draw on the true SINR) and ``measured_outage``; null on the
samples stored before this revision, which did not carry them.

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-24
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

COLUMNS = (
    ("given_sinr_db", sa.Float()),
    ("measured_sinr_db", sa.Float()),
    ("measured_outage", sa.Boolean()),
)


def upgrade() -> None:
    """Apply the revision."""
    for name, kind in COLUMNS:
        op.add_column("telemetry", sa.Column(name, kind, nullable=True))


def downgrade() -> None:
    """Revert the revision."""
    with op.batch_alter_table("telemetry") as batch:
        for name, _kind in COLUMNS:
            batch.drop_column(name)
