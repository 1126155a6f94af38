"""The registry's announcements from an outbox in the database: a model row is written
``announced = false`` in its upload's own transaction, and the :class:`Announcer` publishes
the ``ModelRegistered`` event of every such row, oldest first, and only then marks it
announced. So no commit goes unannounced: an SDL that dies between the commit and the
announcement leaves the row unannounced, and the next SDL announces it when it starts.

A row is marked after its event was handed to Zenoh; one lost in the send queue of an SDL
killed right then is covered by the start: the newest announced model of each scenario is
announced again (the xApp keeps the newest it has, so a repeat changes nothing).
"""

from __future__ import annotations

import logging
import threading

import zenoh.ext
from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from services.shared_data_layer.bus.replies import model_registered
from services.shared_data_layer.storage.tables import ModelRow
from uavoran.wire import durable

log = logging.getLogger(__name__)


class Announcer:
    """Publishes the outbox of model announcements on the registry events' publisher."""

    def __init__(self, sessions: sessionmaker[Session], events: zenoh.ext.AdvancedPublisher):
        self._sessions = sessions
        self._events = events
        self._lock = threading.Lock()

    def announce_pending(self) -> int:
        """Publish every unannounced model's event, oldest first, marking each once it is
        published; how many. One caller at a time (an event is published once)."""
        with self._lock, self._sessions() as session:
            rows = session.scalars(
                select(ModelRow)
                .where(ModelRow.announced.is_(False))
                .order_by(ModelRow.created_unix_ms, ModelRow.id)
            ).all()
            for row in rows:
                durable.publish(self._events, model_registered(row))
                row.announced = True
                session.commit()
            return len(rows)

    def start(self) -> None:
        """What an SDL does when it starts: the outbox left by an earlier one, then the newest
        announced model of each scenario once more."""
        pending = self.announce_pending()
        if pending:
            log.warning(
                "%d model(s) stored but not announced by an earlier SDL: announced", pending
            )
        with self._lock, self._sessions() as session:
            newest = (
                select(ModelRow.scenario, func.max(ModelRow.created_unix_ms).label("created"))
                .where(ModelRow.announced.is_(True), ModelRow.withheld.is_(False))
                .group_by(ModelRow.scenario)
                .subquery()
            )
            rows = session.scalars(
                select(ModelRow).join(
                    newest,
                    (ModelRow.scenario == newest.c.scenario)
                    & (ModelRow.created_unix_ms == newest.c.created),
                )
            ).all()
            for row in rows:
                durable.publish(self._events, model_registered(row))
