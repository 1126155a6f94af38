"""One mission, phase by phase: base model download -> fine-tune (transfer learning) and its
promotion gate (:mod:`services.uav_oru.gate`) -> acked upload of the model (withheld when the
gate fails) and its training record -> flight with the model the gate picked -> result
published and uploaded. Each phase change is published as a MissionStatus; a flight that
does not reach its target ends NOT_REACHED (logged as a warning), not COMPLETED.

A mission's map error (``map_error_*``, :func:`mission_env`) makes the true map the
fine-tune and the flight fly out of the scenario's, the prediction; the map the UAV is given
is the prediction, or version ``map_version`` of the scenario's fused map (fetched from the
SDL; the xApp is asked to plan on the same version); the result's optimal cost is the
planner's on the true map, and its ``map_version`` the map flown."""

from __future__ import annotations

import hashlib
import logging
import threading
import time
from collections.abc import Mapping
from dataclasses import replace
from typing import Any, TypeVar

import numpy as np
import zenoh
from google.protobuf.message import Message

from services.uav_oru.acked import sdl_busy
from services.uav_oru.flight import ActionSource, Flight, FlightLog
from services.uav_oru.gate import GateVerdict, gate_verdict, promotion_gate
from services.uav_oru.outbox import FINAL_PHASES, Outbox
from services.uav_oru.publishers import UavPublishers
from uavoran.agent.config import RunConfig, TrainConfig
from uavoran.agent.finetune import FineTuneConfig, finetune
from uavoran.agent.trainer import train
from uavoran.agent.transfer import transfer_config
from uavoran.agent.wire import finetune_record, training_record
from uavoran.demand import identify_target
from uavoran.energy import make_meter
from uavoran.env.config import EnvConfig
from uavoran.env.core import TrajectoryCore
from uavoran.env.presets import training_env_config
from uavoran.errors import UserError
from uavoran.model.checkpoint import SavedModel
from uavoran.model.policy import policy_of
from uavoran.model.wire import model_artifact, model_from_artifact
from uavoran.planner import Planner
from uavoran.radio.radiomap import RadioMap
from uavoran.radio.wire import fused_map_from_proto
from uavoran.wire import durable, keys
from uavoran.wire.messages import (
    FusedMap,
    Mission,
    MissionResult,
    MissionStatus,
    ModelArtifact,
    Point2,
    TrainingRecord,
)
from uavoran.wire.query import request
from uavoran.wire.retry import Stopped, retried

log = logging.getLogger(__name__)
M = TypeVar("M", bound=Message)

Phase = MissionStatus.Phase
DOWNLOAD_GIVE_UP_S = 120.0
"""How long [s] a mission asks an SDL that does not answer for its base model before it
fails."""
STATUS_INTERVAL_S = 0.5
"""Fine-tuning progress is published at most this often [s]."""
FINETUNE_DEFAULTS: Mapping[str, Any] = {"torch_threads": 1, "num_envs": 32}
"""Fine-tuning settings the UAV applies over the transfer config of its base model
(:func:`uavoran.agent.transfer.transfer_config`): one core
per UAV, so several UAVs share a machine, and 32 UAVs in parallel, since a short fine-tune
learns more per episode with 32 than with the library's 64 (munich, 400 episodes from a
1,200-episode ``base`` model, 6 seeds: greedy success 100 % in every one with 32, 80-100 %
with 64)."""


def now_unix_ms() -> int:
    """Wall-clock time [ms since the Unix epoch]."""
    return int(time.time() * 1e3)


def mission_seed(mission_id: str) -> int:
    """A seed derived from the mission id: a mission replays the same fine-tuning."""
    return int.from_bytes(hashlib.sha256(mission_id.encode()).digest()[:4], "little")


class MissionRunner:
    """Flies missions for one UAV over its Zenoh session.

    Args:
        session: the UAV's Zenoh session.
        uav_id: this UAV.
        deadline_ms: how long each step waits for the xApp [ms].
        stop: set when the agent stops; the mission in hand is abandoned.
        publishers: the UAV's telemetry, status and result publishers.
        outbox: the UAV's outbox: its telemetry, uploads and the mission in hand
            (:mod:`services.uav_oru.outbox`).
        finetune_overrides: TrainConfig fields applied on top of the base model's config
            for fine-tuning (after :data:`FINETUNE_DEFAULTS`).
        step_interval_ms: wall time of one flight step [ms] (0: as fast as possible).
    """

    def __init__(
        self,
        session: zenoh.Session,
        uav_id: str,
        deadline_ms: int,
        stop: threading.Event,
        publishers: UavPublishers,
        outbox: Outbox,
        finetune_overrides: Mapping[str, Any] | None = None,
        step_interval_ms: int = 0,
    ) -> None:
        self._session, self._uav_id = session, uav_id
        self._publishers, self._outbox = publishers, outbox
        self._step_interval_ms = step_interval_ms
        self._deadline_ms, self._stop = deadline_ms, stop
        self._overrides = {**FINETUNE_DEFAULTS, **(finetune_overrides or {})}
        self._cancelled: dict[str, str] = {}

    def cancel(self, mission_id: str, reason: str) -> None:
        """Call off ``mission_id``: the mission in hand stops at its next fine-tuning batch or
        flight step and ends FAILED with ``reason``; one not begun is not flown."""
        self._cancelled[mission_id] = reason

    def cancelled(self, mission_id: str) -> str | None:
        """Why ``mission_id`` was called off (None: it was not)."""
        return self._cancelled.get(mission_id)

    def _check_cancel(self, mission: Mission) -> None:
        reason = self.cancelled(mission.mission_id)
        if reason is not None:
            raise Stopped(f"cancelled: {reason}")

    def status(self, mission: Mission, phase: MissionStatus.Phase, **fields: Any) -> None:
        """Record the mission's MissionStatus in the outbox (for a mission in hand), then
        publish it."""
        self.publish_status(self.status_message(mission, phase, **fields))

    def status_message(
        self, mission: Mission, phase: MissionStatus.Phase, **fields: Any
    ) -> MissionStatus:
        """The mission's MissionStatus, stamped now."""
        return MissionStatus(
            mission_id=mission.mission_id,
            uav_id=self._uav_id,
            phase=phase,
            time_unix_ms=now_unix_ms(),
            **fields,
        )

    def publish_status(self, message: MissionStatus) -> None:
        """Record ``message`` in the outbox (for a mission in hand), then publish it."""
        self._outbox.record_status(message)
        durable.publish(self._publishers.status, message)

    def run(self, mission: Mission) -> MissionResult | None:
        """Fly ``mission`` (taken: in the outbox); its result, or None when it failed (a
        FAILED status says why) or the agent stopped. The outbox lets it go once its final
        status is published."""
        try:
            self._check_cancel(mission)
            return self._run(mission)
        except Stopped as exc:
            final = self._outbox.recorded_status(mission.mission_id)
            if final is not None and final.phase in FINAL_PHASES:
                # flown, its result published: the outbox delivers the result on the next
                # start, and the mission ends as it did, not abandoned
                log.warning("mission %s stopped before its result was acked", mission.mission_id)
                self.publish_status(final)
                return None
            log.warning("mission %s abandoned: %s", mission.mission_id, exc)
            called_off = self.cancelled(mission.mission_id) is not None
            detail = str(exc) if called_off else f"abandoned: {exc}"
            self.status(mission, Phase.PHASE_FAILED, detail=detail)
        except Exception as exc:
            log.exception("mission %s failed", mission.mission_id)
            self.status(mission, Phase.PHASE_FAILED, detail=f"{type(exc).__name__}: {exc}")
            self._deliver_telemetry(mission)
        finally:
            self._outbox.release(mission.mission_id)
        return None

    def _deliver_telemetry(self, mission: Mission) -> None:
        """Deliver the mission's telemetry from the outbox (acked batches); what an agent
        stopping leaves there, its next start delivers."""
        try:
            n = self._outbox.deliver_telemetry(self._session, mission.mission_id, self._stop)
        except Stopped:
            return
        log.info("mission %s: %d telemetry samples acknowledged by the SDL", mission.mission_id, n)

    def _run(self, mission: Mission) -> MissionResult:
        started = now_unix_ms()
        meter = make_meter("auto").start()
        self.status(mission, Phase.PHASE_DOWNLOADING, model_id=mission.base_model_id)
        base = self._fetch_model(mission.base_model_id)
        log.info("mission %s: base model %s (%s)", mission.mission_id, base.model_id, base.scenario)

        model, run_id = base, ""
        finetuned: SavedModel | None = None
        verdict: GateVerdict | None = None
        given = self._given_map(mission, base)
        if base.plans:
            env = mission_env(self._planning_env(mission), mission)
        else:
            config = self._finetune_config(base, mission)
            env = config.env
        if mission.finetune_episodes > 0:
            run_id = f"{mission.mission_id}-finetune"
            if base.plans:
                finetuned, verdict, record = self._finetune_planning(
                    mission, env, base, run_id, given
                )
            else:
                finetuned, verdict, record = self._finetune(mission, config, base, run_id)
            (log.info if verdict.promoted else log.warning)(
                "mission %s: fine-tune %s %s",
                mission.mission_id,
                finetuned.model_id,
                verdict.detail,
            )
            self.status(mission, Phase.PHASE_UPLOADING, model_id=finetuned.model_id)
            artifact = model_artifact(finetuned)
            artifact.withheld = not verdict.promoted
            self._outbox.deliver(self._session, keys.UploadKind.MODELS, artifact, self._stop)
            self._outbox.deliver(self._session, keys.UploadKind.TRAININGS, record, self._stop)
            model = finetuned if verdict.flies_finetune else base

        flight = Flight(
            self._session,
            self._uav_id,
            mission.mission_id,
            env,
            lambda: meter.read().energy_wh,
            self._publishers.telemetry,
            self._outbox,
            self._step_interval_ms,
            given,
        )
        start, target = self._start_and_target(mission, flight.core)
        self.status(
            mission,
            Phase.PHASE_FLYING,
            model_id=model.model_id,
            detail=_flown(model, base, finetuned, verdict),
        )
        version = 0 if given is None else mission.map_version
        source = ActionSource(
            self._session,
            policy_of(model),
            self._uav_id,
            mission.scenario,
            self._deadline_ms,
            version,
        )
        flown = flight.fly(source, start, target, on_step=lambda _: self._check_stop(mission))
        energy = meter.stop()
        # the optimum is the oracle's: the planner on the true map the UAV flew
        oracle = Planner(flight.core.true_maps[0], step_m=env.step_m, cost=env.cost)
        plan = oracle.plan(start, target, env.reach_tolerance_m)
        result = self._result(mission, model, run_id, flown, env, plan.cost, started)
        result.energy_wh, result.map_version = energy.energy_wh, version
        if finetuned is not None and verdict is not None:
            result.finetuned_model_id = finetuned.model_id
            result.finetune_promoted = verdict.promoted
            result.gate_detail = verdict.detail
        self._deliver_telemetry(mission)
        if flown.reached:
            phase, detail = Phase.PHASE_COMPLETED, f"reached in {flown.steps} steps"
        else:
            left_m = float(np.hypot(*(flight.core.pos[0] - target)))
            phase = Phase.PHASE_NOT_REACHED
            detail = (
                f"not reached: {flown.steps} steps flown (S_max {flight.core.max_steps}), "
                f"{left_m:.0f} m short of the target, cost {result.cost:.1f} "
                f"(optimum {plan.cost:.1f}), model {model.model_id}"
            )
            log.warning("mission %s %s", mission.mission_id, detail)
        # the final status recorded first: an agent killed from here on publishes it again
        final = self.status_message(
            mission, phase, model_id=model.model_id, step=flown.steps, detail=detail
        )
        self._outbox.record_status(final)
        durable.publish(self._publishers.result, result)
        self._outbox.deliver(self._session, keys.UploadKind.MISSION_RESULTS, result, self._stop)
        self.publish_status(final)
        return result

    def _check_stop(self, mission: Mission) -> None:
        if self._stop.is_set():
            raise Stopped("stopped in flight")
        self._check_cancel(mission)

    def _fetch_model(self, model_id: str) -> SavedModel:
        """The model ``model_id`` (or the newest one if empty) from the SDL, its sha256
        verified; an SDL that does not answer (restarting) is asked again for
        :data:`DOWNLOAD_GIVE_UP_S`."""
        selector = keys.sdl_model(model_id) if model_id else keys.sdl_model_latest()
        return model_from_artifact(self._download(selector, ModelArtifact, "base model"))

    def _download(self, selector: str, message_type: type[M], what: str) -> M:
        """The SDL's answer to ``selector``; an SDL that does not answer (restarting) is
        asked again for :data:`DOWNLOAD_GIVE_UP_S`."""
        return retried(
            lambda: request(self._session, selector, message_type),
            f"{what} download",
            retry_on=sdl_busy,
            give_up_s=DOWNLOAD_GIVE_UP_S,
            stop=self._stop,
        )

    def _given_map(self, mission: Mission, base: SavedModel) -> RadioMap | None:
        """The map the mission gives the UAV in place of the scenario's: version
        ``map_version`` of its fused map from the SDL (asked again while it does not answer,
        for :data:`DOWNLOAD_GIVE_UP_S`); None for the prediction, and for a flat model, which
        observes the scenario's own map (it flies the prediction, and its result says so)."""
        if mission.map_version == 0:
            return None
        if not base.plans:
            log.warning(
                "mission %s: the flat model %s flies the prediction, not fused map v%d",
                mission.mission_id,
                base.model_id,
                mission.map_version,
            )
            return None
        selector = keys.sdl_fused(mission.scenario, mission.map_version)
        radio_map, _std_db = fused_map_from_proto(self._download(selector, FusedMap, "fused map"))
        return radio_map

    def _finetune_config(self, base: SavedModel, mission: Mission) -> TrainConfig:
        config = transfer_config(
            base,
            mission.scenario,
            max_episodes=int(mission.finetune_episodes),
            seed=mission_seed(mission.mission_id),
            **self._overrides,
        )
        if mission.tolerance_m > 0:
            config = replace(config, env=replace(config.env, reach_tolerance_m=mission.tolerance_m))
        return replace(config, env=mission_env(config.env, mission))

    def _planning_env(self, mission: Mission) -> EnvConfig:
        """The env a planning model fine-tunes and flies in: the training env of the
        mission's scenario, reading the map (the mission's tolerance, if set)."""
        env = training_env_config(mission.scenario, observation="map")
        if mission.tolerance_m > 0:
            env = replace(env, reach_tolerance_m=mission.tolerance_m)
        return env

    def _progress(self, mission: Mission, base: SavedModel, budget: int):
        """A progress callback of a fine-tune: FINETUNING statuses at most every
        :data:`STATUS_INTERVAL_S`; raises Stopped when the agent stops."""
        last = [0.0]

        def on_progress(episodes: int) -> None:
            if self._stop.is_set():
                raise Stopped("stopped while fine-tuning")
            self._check_cancel(mission)
            if time.monotonic() - last[0] >= STATUS_INTERVAL_S or episodes >= budget:
                last[0] = time.monotonic()
                self.status(
                    mission,
                    Phase.PHASE_FINETUNING,
                    model_id=base.model_id,
                    episodes_done=min(episodes, budget),
                    episodes_budget=budget,
                )

        self.status(mission, Phase.PHASE_FINETUNING, model_id=base.model_id, episodes_budget=budget)
        return on_progress

    def _finetune(
        self, mission: Mission, config: TrainConfig, base: SavedModel, run_id: str
    ) -> tuple[SavedModel, GateVerdict, TrainingRecord]:
        """A flat model's fine-tune (DQN transfer), its gate verdict and training record."""
        progress = self._progress(mission, base, config.run.max_episodes)
        result = train(config, base, progress=False, on_progress=lambda p: progress(p.episodes))
        log.info(
            "mission %s: fine-tuned %s in %d episodes, %.1f s (success %.2f, gap %.3f)",
            mission.mission_id,
            result.model.model_id,
            result.metrics.episodes,
            result.metrics.train_time_s,
            result.metrics.success_rate,
            result.metrics.optimality_gap,
        )
        verdict = promotion_gate(result, config)
        result.model = replace(
            result.model, metrics={**result.model.metrics, "gate": verdict.to_dict()}
        )
        record = training_record(result, run_id, mission_id=mission.mission_id, uav_id=self._uav_id)
        return result.model, verdict, record

    def _finetune_planning(
        self,
        mission: Mission,
        env: EnvConfig,
        base: SavedModel,
        run_id: str,
        given: RadioMap | None,
    ) -> tuple[SavedModel, GateVerdict, TrainingRecord]:
        """A planning model's reward-only fine-tune (:mod:`uavoran.agent.finetune`) on the
        map given (None: the scenario's), its gate verdict and training record."""
        config = planning_finetune_config(mission, self._overrides)
        progress = self._progress(mission, base, config.episodes)
        meter = make_meter("auto").start()
        t0 = time.monotonic()
        maps = None if given is None else [given]
        summary, tuned = finetune(base, env, config, on_batch=progress, given_maps=maps)
        wall_s, energy = time.monotonic() - t0, meter.stop()
        log.info(
            "mission %s: fine-tuned %s in %d episodes, %.1f CPU-s (success %.2f, gap %.3f; "
            "the parent %.2f, %.3f)",
            mission.mission_id,
            tuned.model_id,
            summary["episodes"],
            summary["train_cpu_s"],
            summary["final_success_rate"],
            summary["final_optimality_gap"],
            summary["initial_success_rate"],
            summary["initial_optimality_gap"],
        )
        verdict = gate_verdict(
            (summary["initial_success_rate"], summary["initial_optimality_gap"]),
            (summary["final_success_rate"], summary["final_optimality_gap"]),
            RunConfig(
                max_episodes=config.episodes,
                success_threshold=config.success_threshold,
                gap_threshold=config.gap_threshold,
            ),
        )
        measured = {
            "train_time_s": wall_s,
            "total_energy_wh": energy.energy_wh,
            "energy_method": energy.method,
            "energy_measured": energy.measured,
        }
        tuned = replace(tuned, metrics={**tuned.metrics, **measured, "gate": verdict.to_dict()})
        record = finetune_record(
            tuned, run_id, energy, wall_s, mission_id=mission.mission_id, uav_id=self._uav_id
        )
        return tuned, verdict, record

    @staticmethod
    def _start_and_target(mission: Mission, core: TrajectoryCore) -> tuple[np.ndarray, ...]:
        """The mission's launch position and target p*; whatever it leaves unset is drawn
        (launch) or identified from its users (target)."""
        sampler = core.sampler
        rng = np.random.default_rng(mission_seed(mission.mission_id))
        start = (
            np.array([mission.start.x_m, mission.start.y_m])
            if mission.HasField("start")
            else sampler.starts_m[rng.integers(len(sampler.starts_m))]
        )
        if mission.HasField("target"):
            target = np.array([mission.target.x_m, mission.target.y_m])
        elif mission.users:
            users = np.array([[u.x_m, u.y_m] for u in mission.users])
            altitude_m = core.radio_map.altitude_m
            target = identify_target(users, sampler.candidates_m, altitude_m).target_xy_m
        else:
            raise UserError(f"mission {mission.mission_id} names neither a target nor users")
        return start, target

    def _result(
        self,
        mission: Mission,
        model: SavedModel,
        run_id: str,
        flown: FlightLog,
        env: EnvConfig,
        optimal_cost: float,
        started_unix_ms: int,
    ) -> MissionResult:
        return MissionResult(
            mission_id=mission.mission_id,
            uav_id=self._uav_id,
            scenario=mission.scenario,
            model_id=model.model_id,
            training_run_id=run_id,
            reached=flown.reached,
            steps=flown.steps,
            outage_events=flown.outage_events,
            cost=env.cost.of(np.asarray(flown.outages)),
            optimal_cost=optimal_cost,
            trajectory=[Point2(x_m=x, y_m=y) for x, y in flown.positions_xy_m],
            xapp_actions=flown.xapp_actions,
            local_fallback_actions=flown.local_fallback_actions,
            started_unix_ms=started_unix_ms,
            finished_unix_ms=now_unix_ms(),
        )


def planning_finetune_config(
    mission: Mission, overrides: Mapping[str, Any] | None = None
) -> FineTuneConfig:
    """The fine-tune of a planning parent for ``mission``: its budget and the evaluation
    interval rounded up to whole batches (the fine-tune flies :attr:`FineTuneConfig.batch`
    episodes at a time), seeded by the mission; ``overrides`` may set ``eval_episodes`` and
    ``eval_every_episodes`` (the names of the flat fine-tune's settings)."""
    overrides = overrides or {}
    batch = FineTuneConfig.batch
    whole = lambda n: max(batch, -(-int(n) // batch) * batch)  # noqa: E731
    return FineTuneConfig(
        episodes=whole(mission.finetune_episodes),
        eval_every=whole(overrides.get("eval_every_episodes", FineTuneConfig.eval_every)),
        eval_episodes=int(overrides.get("eval_episodes", FineTuneConfig.eval_episodes)),
        seed=mission_seed(mission.mission_id),
    )


def mission_env(env: EnvConfig, mission: Mission) -> EnvConfig:
    """``env`` with the mission's map error (``map_error_*``; a decorrelation distance of 0,
    as in a message from before the field, is the environment's default): the fine-tune and
    the flight fly the true map it makes of the scenario's, the map the UAV is given."""
    return replace(
        env,
        map_error_db=float(mission.map_error_db),
        map_error_corr_m=float(mission.map_error_corr_m) if mission.map_error_corr_m > 0 else None,
        map_error_seed=int(mission.map_error_seed),
    )


def _flown(
    model: SavedModel,
    base: SavedModel,
    finetuned: SavedModel | None,
    verdict: GateVerdict | None,
) -> str:
    """Which model flies, and why, in words (the FLYING status's detail)."""
    if finetuned is None or verdict is None:
        return f"flying the base model {base.model_id} (no fine-tune)"
    if model is finetuned:
        what = "promoted" if verdict.promoted else "withheld, but better than its parent"
        return f"flying the fine-tune {finetuned.model_id} ({what})"
    return f"flying the parent {base.model_id}: fine-tune {finetuned.model_id} {verdict.detail}"
