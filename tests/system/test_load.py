"""Telemetry under load: 50 UAVs (a second process, one Zenoh session each) publishing at 10 Hz
into a real SDL over a real router, on SQLite and on PostgreSQL: every sample becomes exactly
one row. The short version of ``benchmarks/bench_load.py`` (the same code, 3 s instead of 60)."""

from __future__ import annotations

from benchmarks.bench_load import run_load
from tests.support.loopback import zenoh_router

UAVS = 50
RATE_HZ = 10.0
DURATION_S = 3.0


def test_fifty_uavs_at_ten_hz_lose_no_telemetry(database_url: str) -> None:
    with zenoh_router() as (_router, endpoint):
        result = run_load(database_url, UAVS, RATE_HZ, DURATION_S, endpoint)
    assert result["sent"] == UAVS * RATE_HZ * DURATION_S
    assert result["missing"] == [] and result["duplicated"] == []
    assert result["stored"] == result["sent"] and result["lost"] == 0
    assert result["sdl_stats"]["written"] == result["sent"]
    assert result["sdl_stats"]["rejected"] == result["sdl_stats"]["failed"] == 0
