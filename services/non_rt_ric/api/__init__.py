"""The rApp's REST API (FastAPI): routes per resource, schemas, dependencies."""
