"""The simulated UAV O-RU agent: receives missions, fine-tunes the base model in the
mission's scenario (transfer learning), uploads it, flies with the xApp's actions (its own
model as fallback) and publishes telemetry and the mission result."""
