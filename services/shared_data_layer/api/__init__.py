"""The SDL's read-only REST API (FastAPI): routes per resource, schemas, dependencies."""
