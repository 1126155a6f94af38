"""Training jobs: one worker process per job (spawned, never forked: the rApp's process runs
Zenoh threads), progress and results back over a queue, results uploaded to the SDL."""
