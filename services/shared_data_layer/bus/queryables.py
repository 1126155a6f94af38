"""The SDL's queryables. Each query is served on a worker thread (database work never
blocks Zenoh's own threads); any failure becomes an ``Error`` reply and is logged, and the
SDL keeps serving.

- ``oran/v1/sdl/models/{model_id}`` and ``oran/v1/sdl/models/latest?scenario=S``
  (``weights=false``: metadata only) -> ModelArtifact; ``oran/v1/sdl/models/*`` (with an
  optional ``?scenario=S``) -> one metadata-only ModelArtifact per model (the newest 1000);
- ``oran/v1/sdl/radiomaps/{scenario}`` -> RadioMap (a library scenario is stored on its
  first request);
- ``oran/v1/sdl/scenarios/{name}`` -> the registered Scenario with its map;
  ``oran/v1/sdl/scenarios/*`` -> one Scenario without its map per registered scenario;
- ``oran/v1/sdl/upload/{kind}`` -> UploadAck; a model is announced on
  ``oran/v1/registry/events`` (an advanced publisher: the xApp fetches what it missed from
  its cache) before it is acknowledged, from the outbox its upload's transaction wrote
  (:mod:`services.shared_data_layer.bus.announcer`).
"""

from __future__ import annotations

import hashlib
import logging
import threading
from collections.abc import Callable
from concurrent.futures import Executor
from typing import Any

import zenoh
import zenoh.ext
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session, sessionmaker

from services.shared_data_layer.bus.announcer import Announcer
from services.shared_data_layer.bus.replies import (
    model_artifact,
    scenario_message,
    telemetry_message,
)
from services.shared_data_layer.core.db import database_unavailable
from services.shared_data_layer.storage import ingest, reads
from services.shared_data_layer.storage.ingest import Rejected
from services.shared_data_layer.storage.measured import measured_layer
from services.shared_data_layer.storage.telemetry import DatabaseUnavailable, TelemetryWriter
from uavoran.errors import UserError
from uavoran.radio.wire import radiomap_to_proto
from uavoran.wire import durable, keys
from uavoran.wire.codec import check_encoding, encode, encoding_of, parse, reply, reply_error
from uavoran.wire.errors import WireError
from uavoran.wire.messages import Error, FusedMap, RadioMap, TelemetryBatch, UploadAck

log = logging.getLogger(__name__)

TELEMETRY_REPLY_SAMPLES = 5000
"""Telemetry samples one reply of ``oran/v1/sdl/telemetry/...`` carries at most (about
600 kB: a long flight takes a few queries)."""

Handler = Callable[[zenoh.Query], None]

MODEL_LIST_LIMIT = 1000
"""Most models a listing query on ``oran/v1/sdl/models/*`` answers (the newest)."""
SCENARIO_LIST_LIMIT = 1000
"""Most scenarios a listing query on ``oran/v1/sdl/scenarios/*`` answers (by name)."""
REGISTRY_EVENTS_CACHE_SAMPLES = 64
"""ModelRegistered events the SDL keeps for an xApp that missed them (the router down)."""


class SdlQueryables:
    """Handlers of the SDL's queryables over one store and one Zenoh session."""

    def __init__(
        self,
        sessions: sessionmaker[Session],
        zenoh_session: zenoh.Session,
        executor: Executor,
        *,
        upload_max_bytes: int,
        telemetry: TelemetryWriter | None = None,
    ) -> None:
        """``upload_max_bytes``: the largest upload payload accepted [bytes];
        ``telemetry``: the writer that stores telemetry batch uploads (None: refused)."""
        self._sessions = sessions
        self._telemetry = telemetry
        self._zenoh = zenoh_session
        self._executor = executor
        self._upload_max_bytes = upload_max_bytes
        self._radiomap_lock = threading.Lock()
        self._events: zenoh.ext.AdvancedPublisher | None = None
        self.announcer: Announcer | None = None
        """The registry's outbox of announcements (once declared)."""

    def declare(self) -> list[Any]:
        """Declare the queryables and the registry events' publisher on the Zenoh session."""
        routes: dict[str, Handler] = {
            keys.sdl_model(keys.ANY): self.on_model,
            keys.sdl_radiomap(keys.ANY): self.on_radiomap,
            keys.sdl_scenario(keys.ANY): self.on_scenario,
            keys.sdl_upload_any(): self.on_upload,
            keys.sdl_telemetry(keys.ANY, keys.ANY): self.on_telemetry,
            keys.sdl_measured(keys.ANY): self.on_measured,
            keys.sdl_fused(keys.ANY): self.on_fused,
        }
        self._events = durable.declare_publisher(
            self._zenoh, keys.registry_events(), REGISTRY_EVENTS_CACHE_SAMPLES
        )
        self.announcer = Announcer(self._sessions, self._events)
        return [
            self._events,
            *(
                self._zenoh.declare_queryable(key, self._dispatcher(handler))
                for key, handler in routes.items()
            ),
        ]

    def _dispatcher(self, handler: Handler) -> Callable[[zenoh.Query], None]:
        def dispatch(query: zenoh.Query) -> None:
            self._executor.submit(self.serve, handler, query)

        return dispatch

    @staticmethod
    def serve(handler: Handler, query: zenoh.Query) -> None:
        """Run ``handler``; turn its failure into an Error reply; finalise the query."""
        with query:
            try:
                handler(query)
            except Rejected as exc:
                level = logging.INFO if exc.code == Error.CODE_NOT_FOUND else logging.WARNING
                log.log(level, "%s refused: %s", query.key_expr, exc.message)
                reply_error(query, exc.code, exc.message)
            except WireError as exc:
                log.warning("%s refused: %s", query.key_expr, exc)
                reply_error(query, Error.CODE_INVALID_ARGUMENT, str(exc))
            except Exception as exc:
                if database_unavailable(exc):
                    log.warning("%s not served: database unavailable", query.key_expr)
                    reply_error(query, Error.CODE_UNAVAILABLE, "database unavailable; try again")
                    return
                log.exception("%s failed", query.key_expr)
                reply_error(query, Error.CODE_INTERNAL, "internal error (see the SDL's log)")

    def _store_telemetry(self, payload: bytes) -> UploadAck:
        """Store a TelemetryBatch now (the samples stored before skipped) and acknowledge it:
        ``id`` is its first sample's mission, ``duplicate`` that no row was new."""
        if self._telemetry is None:
            raise Rejected(Error.CODE_UNAVAILABLE, "this SDL stores no telemetry")
        batch = parse(TelemetryBatch, payload)
        if not batch.samples:
            raise Rejected(Error.CODE_INVALID_ARGUMENT, "a telemetry batch with no samples")
        try:
            written = self._telemetry.store_batch(batch)
        except DatabaseUnavailable:
            raise Rejected(Error.CODE_UNAVAILABLE, "database unavailable; try again") from None
        mission = batch.samples[0].mission_id
        log.info("telemetry batch of %s: %d samples, %d new", mission, len(batch.samples), written)
        return UploadAck(
            kind=keys.UploadKind.TELEMETRY.value,
            id=mission,
            sha256=hashlib.sha256(payload).hexdigest(),
            duplicate=written == 0,
            size_bytes=len(payload),
        )

    def on_telemetry(self, query: zenoh.Query) -> None:
        """The stored telemetry of one mission after ``after_step``, one TelemetryBatch of
        at most :data:`TELEMETRY_REPLY_SAMPLES` samples in step order (ask again after its
        last step for more)."""
        uav_id, mission_id = keys.telemetry_query_of(query.key_expr)
        raw = query.parameters.get(keys.AFTER_STEP_PARAM) or "-1"
        try:
            after_step = int(raw)
        except ValueError:
            raise Rejected(
                Error.CODE_INVALID_ARGUMENT, f"after_step {raw[:20]!r} is not an integer"
            ) from None
        with self._sessions() as session:
            rows = reads.telemetry(
                session,
                mission_id,
                uav_id=uav_id,
                after_step=max(-1, min(after_step, 2**31 - 1)),
                limit=TELEMETRY_REPLY_SAMPLES,
            )
            batch = TelemetryBatch(samples=[telemetry_message(row) for row in rows])
        reply(query, batch)

    def on_model(self, query: zenoh.Query) -> None:
        """ModelArtifact of one model, or of the latest (of a scenario); on
        ``oran/v1/sdl/models/*`` one metadata-only reply per stored model."""
        if str(query.key_expr) == keys.sdl_model(keys.ANY):
            self._list_models(query)
            return
        model_id = keys.model_id_of(query.key_expr)
        weights_param = query.parameters.get(keys.WEIGHTS_PARAM)
        weights = weights_param is None or weights_param.lower() != "false"
        scenario = query.parameters.get(keys.SCENARIO_PARAM)
        with self._sessions() as session:
            if model_id == keys.LATEST:
                row = reads.latest_model(session, scenario, weights=weights)
                missing = "no model stored" + (f" for scenario {scenario!r}" if scenario else "")
            else:
                row = reads.model(session, model_id, weights=weights)
                missing = f"model {model_id!r} is not stored"
            if row is None:
                raise Rejected(Error.CODE_NOT_FOUND, missing)
            reply(query, model_artifact(row, weights=weights))

    def _list_models(self, query: zenoh.Query) -> None:
        scenario = query.parameters.get(keys.SCENARIO_PARAM)
        with self._sessions() as session:
            rows = reads.models(session, scenario, limit=MODEL_LIST_LIMIT)
            for row in rows:
                data, encoding = encode(model_artifact(row, weights=False))
                query.reply(keys.sdl_model(row.id), data, encoding=encoding)

    def on_radiomap(self, query: zenoh.Query) -> None:
        """The stored RadioMap of a scenario; a library scenario is stored on first use."""
        scenario = keys.scenario_of(query.key_expr)
        with self._sessions() as session:
            row = reads.radio_map(session, scenario)
        data = row.message if row is not None else self._library_radiomap(scenario)
        query.reply(query.key_expr, data, encoding=encoding_of(RadioMap))

    def on_measured(self, query: zenoh.Query) -> None:
        """What flights measured in a scenario: one MeasuredLayer on its map's grid."""
        scenario = keys.scenario_of(query.key_expr)
        with self._sessions() as session:
            row = reads.radio_map(session, scenario)
        data = row.message if row is not None else self._library_radiomap(scenario)
        with self._sessions() as session:
            reply(query, measured_layer(session, scenario, data))

    def on_fused(self, query: zenoh.Query) -> None:
        """A version of a scenario's fused map (``version=N``; none: the newest)."""
        scenario = keys.scenario_of(query.key_expr)
        raw = query.parameters.get(keys.VERSION_PARAM)
        version = None
        if raw is not None:
            try:
                version = int(raw)
            except ValueError:
                raise Rejected(
                    Error.CODE_INVALID_ARGUMENT, f"version {raw[:20]!r} is not an integer"
                ) from None
        with self._sessions() as session:
            row = reads.fused_map(session, scenario, version)
        if row is None:
            which = "no fused map" if version is None else f"no fused map version {version}"
            raise Rejected(Error.CODE_NOT_FOUND, f"{which} of scenario {scenario!r} is stored")
        query.reply(query.key_expr, row.message, encoding=encoding_of(FusedMap))

    def on_scenario(self, query: zenoh.Query) -> None:
        """A registered scenario with its map; on ``oran/v1/sdl/scenarios/*`` one reply per
        registered scenario, without its map."""
        with self._sessions() as session:
            if str(query.key_expr) == keys.sdl_scenario(keys.ANY):
                for listed in reads.scenarios(session, limit=SCENARIO_LIST_LIMIT):
                    data, encoding = encode(scenario_message(listed, None))
                    query.reply(keys.sdl_scenario(listed.name), data, encoding=encoding)
                return
            name = keys.scenario_of(query.key_expr)
            row = reads.scenario(session, name)
            stored_map = reads.radio_map(session, name) if row is not None else None
            if row is None or stored_map is None:
                raise Rejected(Error.CODE_NOT_FOUND, f"scenario {name!r} is not registered")
            reply(query, scenario_message(row, stored_map.message))

    def _library_radiomap(self, scenario: str) -> bytes:
        """Generate (or load) the library's map of ``scenario``, store it, return its bytes."""
        # the scenario library on first need only: it loads the channel models (numba, scipy)
        from uavoran.env.scenarios import get_named_scenario, is_library

        if not is_library(scenario):  # a registered scenario's map is stored with it
            raise Rejected(
                Error.CODE_NOT_FOUND,
                f"unknown scenario {scenario[:80]!r}: neither the library's nor registered",
            )
        with self._radiomap_lock:
            try:
                radio_map = get_named_scenario(scenario).radio_map()
            except UserError as exc:
                raise Rejected(Error.CODE_NOT_FOUND, str(exc)) from None
            message = radiomap_to_proto(radio_map)
            message.name = scenario
            data = message.SerializeToString()
            try:
                ingest.store(self._sessions, keys.UploadKind.RADIOMAPS, data)
            except (Rejected, IntegrityError) as exc:
                log.warning("library radio map %r not stored: %s", scenario, exc)
            else:
                log.info("radio map %r stored from the library", scenario)
            return data

    def on_upload(self, query: zenoh.Query) -> None:
        """Store an upload and acknowledge it; announce a new model."""
        kind = keys.upload_kind_of(query.key_expr)
        payload = query.payload
        if payload is None or len(payload) == 0:
            raise Rejected(Error.CODE_INVALID_ARGUMENT, f"empty {kind.value} upload")
        if len(payload) > self._upload_max_bytes:
            raise Rejected(
                Error.CODE_TOO_LARGE,
                f"{kind.value} upload of {len(payload)} bytes exceeds the limit of "
                f"{self._upload_max_bytes} bytes",
            )
        check_encoding(ingest.message_type(kind), query.encoding)
        if kind is keys.UploadKind.TELEMETRY:
            reply(query, self._store_telemetry(payload.to_bytes()))
            return
        stored = ingest.store(self._sessions, kind, payload.to_bytes())
        log.info(
            "%s %s %s (%d bytes)",
            kind.value,
            stored.id,
            "acked again" if stored.duplicate else "stored",
            stored.size_bytes,
        )
        if kind is keys.UploadKind.MODELS and self.announcer is not None:
            self.announcer.announce_pending()  # the outbox, this model in it: before the ack
        reply(query, stored.ack())
