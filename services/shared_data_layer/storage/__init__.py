"""The SDL's SQL store: tables, migrations, idempotent uploads, reads, telemetry batches."""
