"""Engine and session factory, one per database URL, shared by the API, workers and CLI."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator
from pathlib import Path

from sqlalchemy import create_engine, event
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session, sessionmaker

from backend.settings import get_settings

_lock = threading.Lock()
_engines: dict[str, Engine] = {}
_factories: dict[str, sessionmaker[Session]] = {}


def _sqlite_pragmas(dbapi_conn, _record) -> None:
    cur = dbapi_conn.cursor()
    # WAL lets the API read while a worker writes; busy_timeout waits out short write locks.
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA busy_timeout=30000")
    cur.execute("PRAGMA foreign_keys=ON")
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.close()


def normalise_url(url: str) -> str:
    """``postgresql://`` means psycopg 3 here."""
    if url.startswith("postgresql://") or url.startswith("postgres://"):
        return "postgresql+psycopg://" + url.split("://", 1)[1]
    return url


def _create(url: str) -> Engine:
    if url.startswith("sqlite"):
        path = url.split("///", 1)[-1]
        if path and path != ":memory:":
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        eng = create_engine(url, connect_args={"check_same_thread": False, "timeout": 30})
        event.listen(eng, "connect", _sqlite_pragmas)
        return eng
    return create_engine(normalise_url(url), pool_pre_ping=True, pool_size=10, max_overflow=20,
                         connect_args={"connect_timeout": 5})


def engine_for(url: str) -> Engine:
    with _lock:
        if url not in _engines:
            _engines[url] = _create(url)
        return _engines[url]


def get_engine() -> Engine:
    return engine_for(get_settings().database_url)


def session_factory() -> sessionmaker[Session]:
    url = get_settings().database_url
    eng = engine_for(url)
    with _lock:
        if url not in _factories:
            _factories[url] = sessionmaker(bind=eng, expire_on_commit=False)
        return _factories[url]


@contextlib.contextmanager
def session_scope() -> Iterator[Session]:
    """A session that commits on success and rolls back on error."""
    session = session_factory()()
    try:
        yield session
        session.commit()
    except BaseException:
        session.rollback()
        raise
    finally:
        session.close()


# --- handing a request's connection back early ---------------------------------------------------

@event.listens_for(Session, "after_flush")
def _mark_unsaved(session: Session, _ctx) -> None:
    session.info["unsaved_writes"] = True


@event.listens_for(Session, "after_commit")
@event.listens_for(Session, "after_soft_rollback")
def _mark_saved(session: Session, *_a) -> None:
    session.info.pop("unsaved_writes", None)


def release_connection(db: Session) -> None:
    """End a read-only transaction, handing its pooled connection back; loaded objects stay usable
    (sessions do not expire them on commit). A session with writes not yet committed is left as
    it is: committing them is its owner's decision.

    The API calls this before a request waits for another thread: holding a connection through
    that wait lets waiting requests take the whole pool while the threads that could finish them
    wait for a connection — a deadlock under load."""
    if db.in_transaction() and not (db.new or db.dirty or db.deleted or db.info.get("unsaved_writes")):
        db.commit()


def dispose_all(after_fork: bool = False) -> None:
    """Drop every pooled connection: closed between tests; after a fork only forgotten (the parent
    process still uses them, and SQLite's must not be touched from the child)."""
    with _lock:
        for eng in _engines.values():
            eng.dispose(close=not after_fork)
        _engines.clear()
        _factories.clear()
