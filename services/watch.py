"""``uavoran watch [UAV_ID]``: telemetry and mission status printed live, one line each (or,
with ``--json``, one JSON object per event, for scripts). Steps missed while the link to the
router was down are asked from the Shared Data Layer when it comes back and printed then,
marked "from the SDL" (``"from_sdl": true``); steps the SDL does not have either are said so
(:mod:`services.catch_up`)."""

from __future__ import annotations

import threading
from collections.abc import Callable

import zenoh
from google.protobuf.message import Message

from services.catch_up import CatchUp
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


def json_line(kind: str, message: Message, **extra: object) -> str:
    """One event as a strict JSON object: ``{"event": kind, ...the message's fields}``, then
    ``extra``."""
    return strict_json({"event": kind, **to_dict(message), **extra}, sort_keys=False)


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

    def shown(t: Telemetry, from_sdl: bool = False) -> None:
        if as_json:
            out(json_line("telemetry", t, **({"from_sdl": True} if from_sdl else {})))
        else:
            out(telemetry_line(t) + (" (from the SDL)" if from_sdl else ""))
        seen[0] += 1
        if count and seen[0] >= count:
            stop.set()

    def lost(uav: str, mission: str, steps: list[int]) -> None:
        if as_json:
            out(
                strict_json({"event": "lost", "uav_id": uav, "mission_id": mission, "steps": steps})
            )
        else:
            span = f"{steps[0]}-{steps[-1]}"
            out(f"{uav} {mission}: {len(steps)} steps ({span}) not in the SDL either")

    catch_up = CatchUp(session, lambda t: shown(t, from_sdl=True), lost)

    def on_telemetry(sample: zenoh.Sample) -> None:
        try:
            t = decode(Telemetry, sample.payload, sample.encoding)
        except WireError as exc:
            out(dropped(sample, exc))
            return
        shown(t)
        catch_up.seen(t)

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
        catch_up.close()
    return seen[0]
