"""What every service shares: the database session a caller works in, pagination, and handing a
request's connection back early.

The API edge and the CLI never open or query the database themselves: the API gets a session per
request from ``request_session`` (``backend.auth.SessionDep``) and the CLI one per command from
``session_scope``, and both pass it to service functions.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import anyio
from sqlalchemy import Select, func, select, text
from sqlalchemy.orm import Session

from backend.db.session import (
    get_engine,
    release_connection,
    session_factory,
    session_scope,
)

__all__ = ["Session", "session_scope", "request_session", "release_connection", "release_sessions", "paginate",
           "page", "ping_database"]


# --- sessions -----------------------------------------------------------------------------------

async def request_session():
    """A session per request. Opening one does no I/O (it connects on first use), so this runs on
    the event loop; closing only needs a thread when a transaction is still open (a rollback).

    That thread comes from its own limiter, not the shared pool of request threads: a close
    waiting for a request thread while it holds a pooled connection, and request threads waiting
    for a connection, would deadlock under load (FastAPI closes its own dependencies the same way,
    shielded from cancellation).
    """
    db = session_factory()()
    try:
        yield db
    finally:
        if db.in_transaction():
            with anyio.CancelScope(shield=True):  # a client that went away still gets its connection back
                await anyio.to_thread.run_sync(db.close, limiter=anyio.CapacityLimiter(1))
        else:
            db.close()


def release_sessions(values: Iterable[Any], failed: bool) -> None:
    """End the transactions of the sessions among ``values`` (an endpoint's arguments): a failed
    endpoint's half-done work is rolled back, as at close; a read-only one hands its connection back."""
    for value in values:
        if not isinstance(value, Session) or not value.in_transaction():
            continue
        if failed:
            value.rollback()
        else:
            release_connection(value)


# --- lists --------------------------------------------------------------------------------------

def paginate(db: Session, stmt: Select, limit: int, offset: int) -> tuple[list, int]:
    """One page of ``stmt``'s rows and the number of rows in all."""
    total = db.scalar(select(func.count()).select_from(stmt.order_by(None).subquery())) or 0
    items = list(db.scalars(stmt.limit(limit).offset(offset)))
    return items, int(total)


def page(db: Session, stmt: Select, limit: int, offset: int, document=None) -> dict[str, Any]:
    """A page as the API lists it (``schemas.Page``); ``document(items)`` turns the rows into what is shown."""
    items, total = paginate(db, stmt, limit, offset)
    return {"items": document(items) if document is not None else items, "total": total, "limit": limit,
            "offset": offset}


# --- readiness ----------------------------------------------------------------------------------

def ping_database() -> None:
    """Raise when the database cannot be reached."""
    with get_engine().connect() as conn:
        conn.execute(text("SELECT 1"))
