"""The embedded broker: kombu's SQLAlchemy transport, made cheap to poll on SQLite.

A worker polls each of its queues every ``POLL_S`` (50 ms, so a job starts within a poll of its
submission). kombu's own ``_get`` takes SQLite's write lock (``BEGIN IMMEDIATE``) and runs two ORM
queries on every poll, found or not: ≈ 2 ms of CPU a poll here, 8–9 % of a core for an idle lab's
worker, taken from the simulations beside it. This channel looks with one plain read first (no
write lock while the queue is empty) and takes a message with one statement; it also runs the
broker file in WAL mode (a poll or a send no longer waits for the other) and removes consumed
messages, which kombu keeps for ever (one row a job, so the file and the look grew with the lab's
history). The messages, their order (oldest first) and their one delivery are kombu's; other
databases than SQLite get kombu's channel unchanged. A worker's pool process is not forked while a
poll or a send is inside SQLite (``workers.forkgate``).
"""

from __future__ import annotations

import datetime as dt
import time
from queue import Empty

from kombu.transport import TRANSPORT_ALIASES
from kombu.transport import sqlalchemy as _sqla
from kombu.utils.encoding import bytes_to_str
from kombu.utils.json import loads
from sqlalchemy import delete, event, false, select, true, update

from workers import forkgate

POLL_S = 0.05
KEEP_CONSUMED_S = 3600.0  # a consumed message is never delivered again; kept an hour for inspection
SWEEP_EVERY_S = 60.0
VISIBLE, CONSUMED = true(), false()


def _pragmas(dbapi_conn, _record) -> None:
    cur = dbapi_conn.cursor()
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.execute("PRAGMA busy_timeout=30000")
    cur.close()


class Channel(_sqla.Channel):
    def __init__(self, connection, **kwargs):
        super().__init__(connection, **kwargs)
        self._queue_ids: dict[str, int] = {}
        self._next_sweep = time.monotonic() + SWEEP_EVERY_S

    def _engine_from_config(self):
        engine = super()._engine_from_config()
        if engine.dialect.name == "sqlite":
            event.listen(engine, "connect", _pragmas)
        return engine

    def _queue_id(self, queue: str) -> int:
        qid = self._queue_ids.get(queue)
        if qid is None:
            qid = self._queue_ids[queue] = self._get_or_create(queue).id
        return qid

    def _put(self, queue, payload, **kwargs):
        with forkgate.inside():
            return super()._put(queue, payload, **kwargs)

    def _new_queue(self, queue, **kwargs):
        with forkgate.inside():
            return super()._new_queue(queue, **kwargs)

    def _size(self, queue):
        with forkgate.inside():
            return super()._size(queue)

    def _purge(self, queue):
        with forkgate.inside():
            return super()._purge(queue)

    def _get(self, queue):
        with forkgate.inside():  # a pool process is never forked while this thread is in SQLite
            return self._take(queue)

    def _take(self, queue):
        session = self.session
        if session.bind.dialect.name != "sqlite":
            return super()._get(queue)
        t = self.message_cls.__table__
        qid = self._queue_id(queue)
        if time.monotonic() >= self._next_sweep:
            self._sweep(session, t)
        oldest = (select(t.c.id).where(t.c.queue_id == qid, t.c.visible == VISIBLE)
                  .order_by(t.c.timestamp, t.c.id).limit(1))
        try:
            if session.execute(oldest).first() is None:  # a plain read: no write lock
                raise Empty()
            # take the oldest visible message in one statement (under SQLite's write lock), marking it
            # as kombu's ORM would: invisible, stamped, its version counted up
            row = session.execute(update(t).where(t.c.id == oldest.scalar_subquery(), t.c.visible == VISIBLE)
                                  .values(visible=False, timestamp=dt.datetime.now(), version=t.c.version + 1)
                                  .returning(t.c.payload)).first()
            if row is None:  # another consumer took it between the look and the take
                raise Empty()
            return loads(bytes_to_str(row.payload))
        finally:
            session.commit()

    def _sweep(self, session, t) -> None:
        self._next_sweep = time.monotonic() + SWEEP_EVERY_S
        cut = dt.datetime.now() - dt.timedelta(seconds=KEEP_CONSUMED_S)
        try:
            session.execute(delete(t).where(t.c.visible == CONSUMED, t.c.timestamp < cut))
            session.commit()
        except Exception:  # busy: the next sweep tries again
            session.rollback()


class Transport(_sqla.Transport):
    Channel = Channel
    polling_interval = POLL_S


def install() -> None:
    """Make ``sqla+…`` broker URLs use this transport (in this process)."""
    TRANSPORT_ALIASES["sqla"] = "workers.sqlite_broker:Transport"
    TRANSPORT_ALIASES["sqlalchemy"] = "workers.sqlite_broker:Transport"
