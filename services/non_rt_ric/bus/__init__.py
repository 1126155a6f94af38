"""The rApp on Zenoh: the Shared Data Layer's model registry (queries and acked uploads) and
missions (published, then followed through the UAV's status, telemetry and result)."""
