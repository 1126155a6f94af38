"""``uavoran watch [UAV_ID]``: telemetry and mission status printed live, one line each (or,
with ``--json``, one JSON object per event, for scripts)."""

from __future__ import annotations

import threading
from collections.abc import Callable

import zenoh
from google.protobuf.message import Message

from uavoran.jsonio import strict_json
from uavoran.wire import keys
from uavoran.wire.codec import decode, to_dict
from uavoran.wire.errors import WireError
from uavoran.wire.messages import MissionStatus, Telemetry

ACTION_NAMES = {
    -1: "launch",
    0: "forward",
    1: "backward",
    2: "left",
    3: "right",
    4: "up",
    5: "down",
}


def telemetry_line(t: Telemetry) -> str:
    """One readable line of a Telemetry sample."""
    source = "local" if t.local_fallback else "xApp"
    return (
        f"{t.uav_id} {t.mission_id} step {t.step:4d} "
        f"({t.x_m:7.1f}, {t.y_m:7.1f}) m -> ({t.target_x_m:.0f}, {t.target_y_m:.0f}) "
        f"{ACTION_NAMES.get(t.action, t.action):>8} [{source}] "
        f"SINR {t.sinr_db:6.1f} dB outage {t.outage:.2f} {t.energy_wh * 1e3:8.2f} mWh"
        + (" REACHED" if t.reached else "")
    )


def status_line(s: MissionStatus) -> str:
    """One readable line of a MissionStatus."""
    phase = MissionStatus.Phase.Name(s.phase).removeprefix("PHASE_").lower()
    extra = []
    if s.episodes_budget:
        extra.append(f"episodes {s.episodes_done}/{s.episodes_budget}")
    if s.model_id:
        extra.append(f"model {s.model_id}")
    if s.detail:
        extra.append(s.detail)
    return f"{s.uav_id} {s.mission_id} {phase}" + (f" ({', '.join(extra)})" if extra else "")


def json_line(kind: str, message: Message) -> str:
    """One event as a strict JSON object: ``{"event": kind, ...the message's fields}``."""
    return strict_json({"event": kind, **to_dict(message)}, sort_keys=False)


def watch(
    session: zenoh.Session,
    uav_id: str,
    out: Callable[[str], None],
    stop: threading.Event,
    count: int = 0,
    as_json: bool = False,
) -> int:
    """Print the telemetry and mission status of ``uav_id`` (``*``: every UAV) until
    ``stop`` is set, or ``count`` telemetry samples (0: no limit); returns samples seen.
    ``as_json``: one JSON object per event (:func:`json_line`), else a readable line.
    Samples that do not decode are reported and skipped."""
    seen = [0]

    def dropped(sample: zenoh.Sample, exc: WireError) -> str:
        if as_json:
            return strict_json({"event": "dropped", "key": str(sample.key_expr), "error": str(exc)})
        return f"dropped a sample on {sample.key_expr}: {exc}"

    def on_telemetry(sample: zenoh.Sample) -> None:
        try:
            t = decode(Telemetry, sample.payload, sample.encoding)
        except WireError as exc:
            out(dropped(sample, exc))
            return
        out(json_line("telemetry", t) if as_json else telemetry_line(t))
        seen[0] += 1
        if count and seen[0] >= count:
            stop.set()

    def on_status(sample: zenoh.Sample) -> None:
        try:
            status = decode(MissionStatus, sample.payload, sample.encoding)
        except WireError as exc:
            out(dropped(sample, exc))
            return
        out(json_line("status", status) if as_json else status_line(status))

    subscribers = [
        session.declare_subscriber(keys.uav_telemetry(uav_id), on_telemetry),
        session.declare_subscriber(keys.uav_mission_status(uav_id), on_status),
    ]
    try:
        stop.wait()
    finally:
        for subscriber in subscribers:
            subscriber.undeclare()
    return seen[0]
