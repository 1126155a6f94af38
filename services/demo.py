"""``uavoran demo``: the system up on this machine, one mission end to end in a ray-traced
city, with live progress, a summary and a picture.

The mission is requested from the rApp over REST like any client would; everything after
that is watched on the wire: MissionStatus (fine-tuning progress), Telemetry (the flight) and
the MissionResult, then the models' metadata from the Shared Data Layer over Zenoh.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import zenoh
from tqdm import tqdm

from services.catch_up import CatchUp
from services.launcher import System
from uavoran.errors import UserError
from uavoran.jsonio import strict_json
from uavoran.model.generalist import root_scenarios
from uavoran.studies.reference import compare_with_scratch, describe_map_error, finetune_figures
from uavoran.wire import keys
from uavoran.wire.codec import decode
from uavoran.wire.errors import RemoteError, ReplyTimeout, WireError
from uavoran.wire.messages import MissionResult, MissionStatus, ModelArtifact, Telemetry
from uavoran.wire.query import request

Phase = MissionStatus.Phase


@dataclass
class DemoOptions:
    """What the demo flies.

    Attributes:
        scenario: the mission's city.
        uav_id: the UAV flying it.
        finetune_episodes: fine-tuning budget of the mission [episodes].
        out: folder of the picture and the summary.
        timeout_s: give up waiting after this long [s].
        map_error: the mission's map error, the ``map_error_*`` fields of ``POST
            /v1/missions`` it sets (none: no error; ``uavoran demo`` sets 6 dB at 50 m
            unless told otherwise).
    """

    scenario: str = "munich"
    uav_id: str = "uav-1"
    finetune_episodes: int = 400
    out: Path = Path("out/demo")
    timeout_s: float = 1800.0
    map_error: dict[str, Any] = field(default_factory=dict)


class MissionWatch:
    """Collects one mission's status, telemetry and result from Zenoh, with progress bars;
    the flight steps missed while the link was down are caught up from the SDL
    (:mod:`services.catch_up`)."""

    def __init__(self, session: zenoh.Session, uav_id: str) -> None:
        self.mission_id = ""
        self.statuses: list[MissionStatus] = []
        self.telemetry: list[Telemetry] = []
        self.result: MissionResult | None = None
        self.done = threading.Event()
        self._bars: dict[str, tqdm] = {}
        self._lock = threading.Lock()
        self._catch_up = CatchUp(session, self._add_telemetry)
        self._subscribers = [
            session.declare_subscriber(keys.uav_mission_status(uav_id), self._on_status),
            session.declare_subscriber(keys.uav_telemetry(uav_id), self._on_telemetry),
            session.declare_subscriber(keys.uav_mission_result(uav_id), self._on_result),
        ]

    def _bar(self, name: str, total: int | None, unit: str) -> tqdm:
        if name not in self._bars:
            self._bars[name] = tqdm(total=total, desc=name, unit=unit, leave=True)
        return self._bars[name]

    def _on_status(self, sample: zenoh.Sample) -> None:
        status = self._decode(MissionStatus, sample)
        if status is None or status.mission_id != self.mission_id:
            return
        with self._lock:
            self.statuses.append(status)
            if status.phase == Phase.PHASE_FINETUNING and status.episodes_budget:
                bar = self._bar("fine-tune", status.episodes_budget, "ep")
                bar.update(status.episodes_done - bar.n)
                return
            self._end_finetune_bar()
            if status.phase == Phase.PHASE_FAILED:
                tqdm.write(f"mission failed: {status.detail}")
                self.done.set()
            elif status.phase in (Phase.PHASE_FLYING, Phase.PHASE_NOT_REACHED) and status.detail:
                tqdm.write(
                    f"  mission {Phase.Name(status.phase).removeprefix('PHASE_').lower()}"
                    f": {status.detail}"
                )
            else:
                tqdm.write(f"  mission {Phase.Name(status.phase).removeprefix('PHASE_').lower()}")

    def _end_finetune_bar(self) -> None:
        """Close the fine-tune's bar at the episode it stopped at (it stops early once the
        model converges), its total set to that episode so the bar ends full."""
        bar = self._bars.get("fine-tune")
        if bar is None or bar.disable:
            return
        budget = bar.total
        if bar.n < (budget or 0):
            bar.total = bar.n
            bar.set_postfix_str(f"stopped at {bar.n} of a {budget}-episode budget")
        bar.close()

    def _on_telemetry(self, sample: zenoh.Sample) -> None:
        t = self._decode(Telemetry, sample)
        if t is None or t.mission_id != self.mission_id:
            return
        self._add_telemetry(t)
        self._catch_up.seen(t)

    def _add_telemetry(self, t: Telemetry) -> None:
        """A flight step, live or caught up from the SDL (in the step order it had)."""
        with self._lock:
            self.telemetry.append(t)
            self.telemetry.sort(key=lambda sample: sample.step)
            self._bar("flight", None, "step").update(1)

    def _on_result(self, sample: zenoh.Sample) -> None:
        result = self._decode(MissionResult, sample)
        if result is not None and result.mission_id == self.mission_id:
            self.result = result
            self.done.set()

    @staticmethod
    def _decode(message_type: type, sample: zenoh.Sample) -> Any:
        try:
            return decode(message_type, sample.payload, sample.encoding)
        except WireError as exc:
            tqdm.write(f"dropped a sample on {sample.key_expr}: {exc}")
            return None

    def close(self) -> None:
        """Stop listening and close the bars."""
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self._catch_up.close()
        for bar in self._bars.values():
            bar.close()


def wait_for_root_model(system: System, timeout_s: float) -> ModelArtifact:
    """The metadata of the model missions fly from: the newest generalist, else the newest
    ``base`` (:func:`~uavoran.model.generalist.root_scenarios`); while the rApp trains the
    first ``base`` (a ``base`` bootstrap on an empty registry), its progress as a bar."""
    assert system.session is not None
    deadline = time.monotonic() + timeout_s
    bar: tqdm | None = None
    waiting_said = False
    try:
        while time.monotonic() < deadline:
            for scenario in root_scenarios():
                try:
                    selector = keys.sdl_model_latest(scenario, weights=False)
                    return request(system.session, selector, ModelArtifact, timeout_s=2.0)
                except (RemoteError, ReplyTimeout):
                    pass
            if not waiting_said:
                print("waiting for a root model (the generalist or base) in the SDL ...")
                waiting_said = True
            running = [
                t
                for t in _get(system, "/v1/trainings").get("trainings", [])
                if t.get("scenario") == "base" and t.get("status") in ("queued", "running")
            ]
            if running:
                training = running[0]
                if bar is None:
                    print("no base model yet: the rApp trains one from scratch (first start)")
                    bar = tqdm(total=training["max_episodes"], desc="base training", unit="ep")
                bar.set_postfix_str(training["status"])
                done = int((training.get("progress") or {}).get("episodes", 0))
                bar.update(min(done, bar.total) - bar.n)
            time.sleep(1.0)
    finally:
        if bar is not None:
            bar.close()
    raise UserError(f"no root model (the generalist or base) after {timeout_s:.0f} s")


def _get(system: System, path: str) -> dict[str, Any]:
    response = httpx.get(system.rapp_url + path, timeout=10.0)
    response.raise_for_status()
    return response.json()


def lineage(system: System, model_id: str) -> list[ModelArtifact]:
    """The model's metadata, its parent's... back to the root (from the SDL over Zenoh)."""
    assert system.session is not None
    chain: list[ModelArtifact] = []
    while model_id and len(chain) < 50:
        meta = request(system.session, keys.sdl_model(model_id, weights=False), ModelArtifact)
        chain.append(meta)
        model_id = meta.parent_model_id
    return chain


def training_figures(meta: ModelArtifact) -> dict[str, Any]:
    """Episodes, training CPU seconds, energy (with its method), the quality reached and the
    map error flown of the run that made a model
    (:func:`uavoran.studies.reference.finetune_figures`)."""
    return finetune_figures(
        meta.model_id,
        meta.scenario,
        json.loads(meta.metrics_json or "{}"),
        json.loads(meta.config_json or "{}"),
    )


def run_demo(system: System, options: DemoOptions) -> dict[str, Any]:
    """Fly one mission on a started ``system``; returns the summary (also written as JSON)."""
    assert system.session is not None
    base = wait_for_root_model(system, options.timeout_s)
    print(f"base model {base.model_id} ({base.scenario})")
    watch = MissionWatch(system.session, options.uav_id)
    try:
        response = httpx.post(
            system.rapp_url + "/v1/missions",
            json={
                "uav_id": options.uav_id,
                "scenario": options.scenario,
                "base_model_id": base.model_id,
                "finetune_episodes": options.finetune_episodes,
                **options.map_error,
            },
            headers=system.auth_headers,
            timeout=30.0,
        )
        if response.status_code != 202:
            raise UserError(f"the rApp refused the mission: {response.status_code} {response.text}")
        accepted = response.json()
        watch.mission_id = accepted["mission_id"]
        print(
            f"mission {watch.mission_id} for {options.uav_id} in {options.scenario}: "
            f"target {accepted['target']}"
        )
        if not watch.done.wait(options.timeout_s) or watch.result is None:
            raise UserError(f"mission {watch.mission_id} did not complete")
    finally:
        watch.close()
    return summarise(system, options, accepted, watch)


def summarise(
    system: System, options: DemoOptions, accepted: dict[str, Any], watch: MissionWatch
) -> dict[str, Any]:
    """Print and write the summary and the trajectory picture of a finished mission."""
    from uavoran.cost import TrajectoryCost
    from uavoran.env.config import EnvConfig
    from uavoran.env.core import map_error_of
    from uavoran.env.scenarios import get_scenario
    from uavoran.planner import Planner
    from uavoran.plots import plot_radiomap
    from uavoran.radio.map_error import true_map

    result = watch.result
    assert result is not None
    chain = lineage(system, result.finetuned_model_id or result.model_id)
    finetune = training_figures(chain[0])
    comparison = compare_with_scratch(finetune)
    gap = result.cost / result.optimal_cost - 1 if result.optimal_cost else None
    trajectory = np.array([[p.x_m, p.y_m] for p in result.trajectory])
    target = np.array([accepted["target"]["x_m"], accepted["target"]["y_m"]])
    scenario = get_scenario(result.scenario)
    env = EnvConfig(**options.map_error)
    error = map_error_of(env, scenario)
    # the true map the mission flew (the scenario's map, the one given, without an error)
    radio_map = true_map(scenario.radio_map(), error)
    cost = TrajectoryCost()
    optimal = Planner(radio_map, step_m=env.step_m, cost=cost).plan(
        trajectory[0], target, env.reach_tolerance_m
    )
    # what a planner with only the map given flies on this mission: its plan there, flown
    # through the true map (the same launch, target and world as the UAV's flight)
    given = Planner(scenario.radio_map(), step_m=env.step_m, cost=cost).plan(
        trajectory[0], target, env.reach_tolerance_m
    )
    given_cost = cost.of(radio_map.outage_at(given.path_xy_m[1:]))
    routes = {"flown (xApp actions)": trajectory, "optimal (exact planner)": optimal.path_xy_m}
    if error.active:
        routes["planner on the map given"] = given.path_xy_m
    out = Path(options.out)
    png = plot_radiomap(
        radio_map,
        out / "demo_trajectory.png",
        areas=scenario.areas(),
        trajectories=routes,
        points={"launch": trajectory[0], "target p*": target},
        title=f"mission {result.mission_id}: {result.uav_id} in {result.scenario}",
    )
    summary = {
        "mission_id": result.mission_id,
        "uav_id": result.uav_id,
        "scenario": result.scenario,
        "target": accepted["target"],
        "served_users": accepted.get("served_users"),
        "served_fraction": accepted.get("served_fraction"),
        "reached": result.reached,
        "outcome": "completed" if result.reached else "not_reached",
        "flown_model_id": result.model_id,
        "finetune_promoted": result.finetune_promoted,
        "gate": result.gate_detail,
        "steps": result.steps,
        "outage_events": result.outage_events,
        "cost": result.cost,
        "optimal_cost": result.optimal_cost,
        "optimality_gap": gap,
        "map_error": error.to_dict(),
        "planner_on_given_map": {
            "cost": given_cost,
            "optimality_gap": given_cost / result.optimal_cost - 1 if result.optimal_cost else None,
        },
        "evaluation_set": _evaluation_set(chain[0]),
        "xapp_actions": result.xapp_actions,
        "local_fallback_actions": result.local_fallback_actions,
        "telemetry_samples": len(watch.telemetry),
        "mission_energy_wh": result.energy_wh,
        "finetune": finetune,
        "scratch_reference": {k: v for k, v in comparison.items() if k != "finetune"},
        "lineage": [m.model_id for m in chain],
        "picture": str(png),
    }
    # strict JSON: a non-finite number (an unknown gap) is null
    (out / "demo_summary.json").write_text(strict_json(summary, indent=2))
    print_summary(summary)
    return summary


def _evaluation_set(meta: ModelArtifact) -> dict[str, Any] | None:
    """The parent and the fine-tune on the fine-tune's evaluation set (the promotion gate's
    scores: the same episodes for both); None without a gate (no fine-tune)."""
    gate = json.loads(meta.metrics_json or "{}").get("gate")
    if not gate:
        return None
    return {
        "parent": {
            "success_rate": gate["parent_success_rate"],
            "optimality_gap": gate["parent_optimality_gap"],
        },
        "finetune": {
            "success_rate": gate["success_rate"],
            "optimality_gap": gate["optimality_gap"],
        },
    }


def _num(x: Any, digits: int) -> str:
    return f"{x:.{digits}f}" if x is not None else "n/a"


def _pct(x: Any) -> str:
    return f"{100 * x:.1f} %" if x is not None else "n/a"


def comparison_lines(ft: dict[str, Any], ref: dict[str, Any]) -> list[str]:
    """The fine-tune, and beside it the from-scratch reference in its city at the gap it
    reached (or the line saying there is none): never its parent's training elsewhere."""
    lines = [
        f"fine-tune ({ft['scenario']}): {ft['episodes']} episodes, "
        f"{ft['train_cpu_s'] or 0:.1f} CPU-s, {ft['energy_wh'] or 0:.4f} Wh; reached gap "
        f"{_pct(ft['optimality_gap'])} at {_pct(ft['success_rate'])} success (evaluation set;"
        " its parent's own training, elsewhere, is not counted)"
    ]
    r = ref["reference"]
    if r is None:
        reason = f" ({ref['reason']})" if ref.get("reason") else ""
        return [*lines, f"{ref['note']}{reason}"]
    got = f"{r['reached']} of {r['n']} seeds got there"
    if r["episodes"] is None:
        budget = max(r["budget_episodes"])
        return [*lines, f"{r['label']}: median not reached within {budget} episodes ({got})"]
    ratio = ref["ratio"]
    ratios = ", ".join(
        f"{name} {ratio[key]:.2f}x" if ratio[key] is not None else f"{name} n/a"
        for name, key in (
            ("episodes", "episodes"),
            ("CPU time", "train_cpu_s"),
            ("energy", "energy_wh"),
        )
    )
    return [
        *lines,
        f"{r['label']}: {r['episodes']} episodes, {_num(r['train_cpu_s'], 1)} CPU-s, "
        f"{_num(r['energy_wh'], 4)} Wh ({got}) -> fine-tune/scratch {ratios}",
        f"reference measured by: {'; '.join(r['commands'])}",
    ]


def print_summary(s: dict[str, Any]) -> None:
    """The summary as a few readable lines."""
    ft = s["finetune"]
    compared = "".join(f"  {line}\n" for line in comparison_lines(ft, s["scratch_reference"]))
    gap = f"{100 * s['optimality_gap']:.1f} %" if s["optimality_gap"] is not None else "n/a"
    gate = f" (fine-tune {s['gate']})" if s.get("gate") else ""
    served = (
        f", serves {s['served_users']} users ({100 * s['served_fraction']:.0f} %)"
        if s.get("served_users") is not None
        else ""
    )
    given = s["planner_on_given_map"]
    world = (
        f"  the planner on the map given, same launch and target: gap "
        f"{_pct(given['optimality_gap'])}\n"
        if s["map_error"]["db"]
        else ""
    )
    tested = s.get("evaluation_set")
    evaluated = (
        f"  on the fine-tune's evaluation set: the parent's gap "
        f"{_pct(tested['parent']['optimality_gap'])}, the fine-tune's "
        f"{_pct(tested['finetune']['optimality_gap'])}\n"
        if tested
        else ""
    )
    print(
        f"\nmission {s['mission_id']} ({s['uav_id']} in {s['scenario']}, "
        f"{describe_map_error(s['map_error'])})\n"
        f"  target p* ({s['target']['x_m']:.0f}, {s['target']['y_m']:.0f}) m{served}\n"
        f"  {'reached' if s['reached'] else 'NOT REACHED'} in {s['steps']} steps, "
        f"{s['outage_events']:.2f} expected outage events, cost {s['cost']:.1f} vs optimum "
        f"{s['optimal_cost']:.1f} (gap {gap})\n"
        f"{world}"
        f"  flown by {s['flown_model_id']}{gate}\n"
        f"  actions: {s['xapp_actions']} from the xApp, {s['local_fallback_actions']} local "
        f"fallback; {s['telemetry_samples']} telemetry samples\n"
        f"{evaluated}"
        f"{compared}"
        f"  energy method: {ft['energy_method']}\n"
        f"  lineage: {' <- '.join(s['lineage'])}\n"
        f"  picture: {s['picture']}"
    )
