"""The SDL on Zenoh: queryables (models, radio maps, uploads) and subscribers (telemetry,
missions, mission results)."""
