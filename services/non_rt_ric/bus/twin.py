"""The twin as the rApp keeps it: each scenario's map fused from what flights measured there,
versioned in the Shared Data Layer.

The rApp fuses (not the SDL): fusion is analytics over the SDL's data, the Non-RT RIC's part,
and its CPU time (up to about a second for a 3 km city) stays off the service that stores
every UAV's telemetry. When a mission is to fly the fused map, :meth:`TwinMaps.for_mission`
reads the scenario's measured layer (``oran/v1/sdl/measured/{scenario}``); if it has grown by
:data:`REFUSE_GROWTH` since the newest stored version was fused, it fuses the prediction (the
scenario's radio map) with it (:func:`uavoran.radio.fusion.fuse`, the project's map-error
model as the prior: :data:`PRIOR`) and stores the result as the next version, an acked upload
(``oran/v1/sdl/upload/fusedmaps``); the mission records the version it flies. Every part that
reads the map (the UAV's fine-tune and flight, the xApp) fetches that version from the SDL
(``oran/v1/sdl/fused/{scenario}?version=N``), so all of them plan on the same bytes, and a
version, once stored, never changes.
"""

from __future__ import annotations

import logging
import threading
import time

import zenoh

from uavoran.env.scenarios import Scenario
from uavoran.radio.fusion import fuse
from uavoran.radio.map_error import REALISTIC_MAP_ERROR
from uavoran.radio.wire import grid_to_proto, measured_layer_of, radiomap_to_proto
from uavoran.wire import keys
from uavoran.wire.errors import RemoteError
from uavoran.wire.messages import Error, FusedMap, MeasuredLayer
from uavoran.wire.query import request, upload

log = logging.getLogger(__name__)

REFUSE_GROWTH = 0.1
"""A new version is fused once the measured layer holds this fraction more samples than the
newest version was fused from (any sample, before the first): a version per handful of
flights, not one per mission, so versions (about 0.6 MB each for a 2 km city) do not pile up
in the SDL as fast as missions do."""

PRIOR = (float(REALISTIC_MAP_ERROR["map_error_db"]), float(REALISTIC_MAP_ERROR["map_error_corr_m"]))
"""The map error the fusion assumes, standard deviation [dB] and decorrelation distance [m]:
the project's model of a real radio map's error (6 dB at 50 m)."""


class TwinMaps:
    """Fused maps of the scenarios, over the rApp's Zenoh session (module docstring).

    Queries raise :class:`~uavoran.wire.errors.ReplyTimeout` when the SDL does not answer
    and :class:`RemoteError` when it refuses.
    """

    def __init__(self, session: zenoh.Session, *, timeout_s: float = 10.0) -> None:
        self.session = session
        self.timeout_s = timeout_s
        self._lock = threading.Lock()  # one fusion at a time: versions count up one by one

    def measured(self, scenario: str) -> MeasuredLayer:
        """The scenario's measured layer, as the SDL aggregates it now."""
        return request(
            self.session, keys.sdl_measured(scenario), MeasuredLayer, timeout_s=self.timeout_s
        )

    def version(self, scenario: str, version: int | None = None) -> FusedMap | None:
        """Version ``version`` of the scenario's fused map (None: the newest); None if the
        SDL holds no such version."""
        try:
            return request(
                self.session,
                keys.sdl_fused(scenario, version),
                FusedMap,
                timeout_s=self.timeout_s,
            )
        except RemoteError as exc:
            if exc.code == Error.CODE_NOT_FOUND:
                return None
            raise

    def for_mission(self, scenario: Scenario) -> int:
        """The fused map version a mission in ``scenario`` flies now: the newest, fused again
        first when the measured layer has grown by :data:`REFUSE_GROWTH` since; 0 (the
        prediction) while nothing has been measured there."""
        with self._lock:
            layer = self.measured(scenario.name)
            if layer.samples == 0:
                return 0
            newest = self.version(scenario.name)
            if newest is not None and layer.samples < (1 + REFUSE_GROWTH) * newest.samples:
                return newest.version
            message = self._fused(scenario, layer, 1 if newest is None else newest.version + 1)
            upload(self.session, keys.UploadKind.FUSED_MAPS, message, timeout_s=self.timeout_s)
            log.info(
                "fused map %s v%d stored: %d samples over %d cells",
                scenario.name,
                message.version,
                message.samples,
                message.cells_observed,
            )
            return message.version

    @staticmethod
    def _fused(scenario: Scenario, layer: MeasuredLayer, version: int) -> FusedMap:
        """Version ``version`` of the scenario's map fused with ``layer``."""
        prediction = scenario.radio_map()
        t0 = time.process_time()
        fused = fuse(prediction, measured_layer_of(layer, prediction), *PRIOR)
        log.debug("fused %s in %.2f CPU-s", scenario.name, time.process_time() - t0)
        radio_map = radiomap_to_proto(fused.radio_map)
        radio_map.name = scenario.name
        return FusedMap(
            scenario=scenario.name,
            version=version,
            radio_map=radio_map,
            std_db=grid_to_proto(fused.std_db),
            samples=layer.samples,
            cells_observed=fused.cells_observed,
            prior_db=PRIOR[0],
            prior_corr_m=PRIOR[1],
            created_unix_ms=int(time.time() * 1e3),
        )
