"""The xApp's REST API (FastAPI): actions and health."""
