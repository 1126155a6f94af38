"""Alembic environment and revisions of the SDL schema."""
