"""The xApp's models: greedy policies (flat or planning) fetched from the Shared Data Layer,
cached by model id, and the latest policy of each scenario, swapped atomically when a newer
model is registered.

Lookups never block (a dictionary read under a lock); fetches run on an executor, one
download per selector however many requests wait for it. A request holds the policy it was
given, so a swap never disturbs the requests in flight.
"""

from __future__ import annotations

import logging
import threading
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from typing import TYPE_CHECKING

import zenoh

from services.near_rt_ric.inference.errors import (
    BadModel,
    InvalidRequest,
    NoModel,
    SdlUnavailable,
    Stopping,
)
from services.near_rt_ric.inference.inflight import InFlight
from uavoran.errors import UserError
from uavoran.model.policy import policy_of
from uavoran.model.wire import model_from_artifact
from uavoran.wire import keys
from uavoran.wire.errors import RemoteError, ReplyTimeout, WireError
from uavoran.wire.messages import Error, ModelArtifact, ModelRegistered
from uavoran.wire.query import request, sdl_answers

if TYPE_CHECKING:
    from services.near_rt_ric.inference.batcher import Policy

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class _Latest:
    """The latest policy known for a scenario and when its model was created [ms]."""

    policy: Policy
    created_unix_ms: int


class PolicyStore:
    """Greedy policies of the SDL's models, fetched on first use and kept.

    Args:
        session: the Zenoh session the SDL is queried on.
        executor: where downloads run (never on Zenoh's callback threads).
        fetch_timeout_s: how long a download waits for the SDL's reply [s].
        cache_size: models kept by id (least recently used dropped first); the latest model
            of each scenario is kept regardless.
    """

    def __init__(
        self,
        session: zenoh.Session,
        executor: Executor,
        *,
        fetch_timeout_s: float,
        cache_size: int,
    ) -> None:
        self._session = session
        self._fetch_timeout_s = fetch_timeout_s
        self._cache_size = cache_size
        self._lock = threading.Lock()
        self._by_id: OrderedDict[str, Policy] = OrderedDict()
        self._latest: dict[str, _Latest] = {}
        self._downloads = InFlight(executor)

    def lookup(self, scenario: str, model_id: str | None) -> Policy | None:
        """The cached policy of ``model_id`` (or, when None, the latest of ``scenario``);
        None when it has to be fetched."""
        with self._lock:
            if model_id is None:
                latest = self._latest.get(scenario)
                return None if latest is None else latest.policy
            return self._find(model_id)

    def fetch(self, scenario: str, model_id: str | None) -> Future[Policy]:
        """Download the policy :meth:`lookup` did not have, in the background; the latest
        of a scenario becomes its latest policy. The future fails with an
        :class:`~services.near_rt_ric.inference.errors.ActionError`.

        Raises:
            InvalidRequest: ``scenario`` or ``model_id`` is not a valid id.
            Stopping: the executor is shut down.
        """
        try:
            if model_id is None:
                return self._download(keys.sdl_model_latest(scenario), latest_of=scenario)
            return self._download(keys.sdl_model(model_id), latest_of=None)
        except WireError as exc:
            raise InvalidRequest(str(exc)) from None

    def refresh(self, event: ModelRegistered) -> None:
        """A model was registered: unless it is withheld (a fine-tune that failed its
        promotion gate: never the latest) or a newer one is already the latest of its
        scenario, fetch it in the background and make it the latest. For a scenario not
        served yet, the SDL's latest of that scenario is fetched instead: one download
        however many events come at once (the SDL's cached events, fetched when the xApp
        starts), checked against the event when it lands. Never blocks; a failure is logged
        and the current latest stays."""
        if event.withheld:
            log.info(
                "registered model %s is withheld: not the latest of %s",
                event.model_id,
                event.scenario,
            )
            return
        with self._lock:
            latest = self._latest.get(event.scenario)
            if latest is not None and latest.created_unix_ms > event.created_unix_ms:
                log.info("registered model %s is older than the latest; kept", event.model_id)
                return
            cached = self._find(event.model_id)
        if cached is not None:
            self._offer(event.scenario, cached, event.created_unix_ms)
            return
        if latest is None:
            selector, done = keys.sdl_model_latest(event.scenario), self._recheck(event)
        else:
            selector, done = keys.sdl_model(event.model_id), _log_failure(event.model_id)
        try:
            download = self._download(selector, latest_of=event.scenario)
        except (WireError, Stopping) as exc:
            log.warning("registered model %r not loaded: %s", event.model_id, exc)
            return
        download.add_done_callback(done)

    def _recheck(self, event: ModelRegistered) -> Callable[[Future[Policy]], None]:
        """A done-callback of a scenario's latest download: when what landed is older than
        ``event``'s model (the download began before it was stored), fetch that model."""

        def done(future: Future[Policy]) -> None:
            _log_failure(event.model_id)(future)
            if future.cancelled() or future.exception() is not None:
                return
            with self._lock:
                latest = self._latest.get(event.scenario)
                behind = latest is not None and latest.created_unix_ms < event.created_unix_ms
            if behind:
                self.refresh(event)

        return done

    def resync(self) -> None:
        """Fetch the latest model of every scenario served again, in the background (after
        registry events were lost); a newer one becomes the latest."""
        with self._lock:
            scenarios = list(self._latest)
        for scenario in scenarios:
            try:
                download = self._download(keys.sdl_model_latest(scenario), latest_of=scenario)
            except (WireError, Stopping) as exc:
                log.warning("latest model of %s not checked: %s", scenario, exc)
                continue
            download.add_done_callback(_log_failure(f"latest of {scenario}"))

    def cached_models(self) -> int:
        """How many distinct models are loaded (cached by id or latest of a scenario)."""
        with self._lock:
            ids = set(self._by_id) | {latest.policy.model_id for latest in self._latest.values()}
        return len(ids)

    def latest(self) -> dict[str, str]:
        """The model id of the latest policy of each scenario loaded so far."""
        with self._lock:
            return {scenario: latest.policy.model_id for scenario, latest in self._latest.items()}

    def sdl_reachable(self, timeout_s: float = 0.5) -> bool:
        """Whether the SDL answers within ``timeout_s`` [s]."""
        return sdl_answers(self._session, timeout_s)

    def _download(self, selector: str, *, latest_of: str | None) -> Future[Policy]:
        """The download of ``selector`` in flight, or a new one."""
        return self._downloads.submit(
            (selector, latest_of), lambda: self._load(selector, latest_of)
        )

    def _load(self, selector: str, latest_of: str | None) -> Policy:
        """Fetch and build a policy, cache it (and offer it as the latest of ``latest_of``)."""
        artifact = self._request(selector)
        policy = self._keep(artifact)
        if latest_of is not None:
            self._offer(latest_of, policy, artifact.created_unix_ms)
        return policy

    def _request(self, selector: str) -> ModelArtifact:
        try:
            return request(self._session, selector, ModelArtifact, timeout_s=self._fetch_timeout_s)
        except RemoteError as exc:
            if exc.code == Error.CODE_NOT_FOUND:
                raise NoModel(exc.reason) from None
            raise SdlUnavailable(f"the Shared Data Layer failed: {exc.reason}") from None
        except ReplyTimeout:
            raise SdlUnavailable(
                f"the Shared Data Layer did not answer within {self._fetch_timeout_s:g} s"
            ) from None

    def _keep(self, artifact: ModelArtifact) -> Policy:
        """The policy of ``artifact``, cached by id; one policy object per model, so that
        the batcher's groups are whole."""
        with self._lock:
            cached = self._find(artifact.model_id)
        if cached is not None:
            return cached
        try:
            built = policy_of(model_from_artifact(artifact))
        except (WireError, UserError) as exc:
            raise BadModel(str(exc)) from None
        with self._lock:
            policy = self._find(built.model_id) or built
            self._by_id[policy.model_id] = policy
            self._by_id.move_to_end(policy.model_id)
            while len(self._by_id) > self._cache_size:
                self._by_id.popitem(last=False)
        if policy is built:
            log.info("model %s loaded (%s)", policy.model_id, artifact.scenario)
        return policy

    def _find(self, model_id: str) -> Policy | None:
        """The loaded policy of ``model_id`` (call with the lock held)."""
        policy = self._by_id.get(model_id)
        if policy is not None:
            self._by_id.move_to_end(model_id)
            return policy
        for latest in self._latest.values():
            if latest.policy.model_id == model_id:
                return latest.policy
        return None

    def _offer(self, scenario: str, policy: Policy, created_unix_ms: int) -> None:
        """Make ``policy`` the latest of ``scenario`` unless a newer one already is."""
        with self._lock:
            current = self._latest.get(scenario)
            if current is not None and current.created_unix_ms > created_unix_ms:
                return
            self._latest[scenario] = _Latest(policy, created_unix_ms)
        if current is None or current.policy is not policy:
            log.info("latest model of %s: %s", scenario, policy.model_id)


def _log_failure(model_id: str) -> Callable[[Future[Policy]], None]:
    """A done-callback logging the failed download of a registered model."""

    def done(future: Future[Policy]) -> None:
        if not future.cancelled() and future.exception() is not None:
            log.warning("registered model %r not loaded: %s", model_id, future.exception())

    return done
