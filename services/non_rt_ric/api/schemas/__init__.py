"""Request and response schemas of the REST API, one module per resource (kept apart from
the jobs, the missions and the wire messages they are built from)."""
