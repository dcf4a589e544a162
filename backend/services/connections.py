"""A request's database connection handed back while the request still runs (see ``backend.routes``):
the services own the sessions, so releasing one is theirs too."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from sqlalchemy.orm import Session

from backend.db.session import release_connection


def release_sessions(values: Iterable[Any], failed: bool) -> None:
    """End the open transaction of each database session among ``values``: a failed request's is rolled
    back (whatever it left half-done is discarded, as at close), a finished one's connection goes back
    to the pool. Anything that is not a session is left alone."""
    for value in values:
        if not isinstance(value, Session) or not value.in_transaction():
            continue
        if failed:
            value.rollback()
        else:
            release_connection(value)


def release(db: Session) -> None:
    """Hand ``db``'s connection back to the pool now (its loaded rows stay readable)."""
    release_connection(db)
