"""What the 3D viewer reads from the database: a trial's rows (streams, subject, prosthesis), the
result of the job that produced it and its prosthesis as the core's entry; and who a viewer's
WebSocket belongs to. Each opens its own short session and closes it before the caller reads any
artifact."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from sqlalchemy.orm import Session, selectinload

from backend.db.models import Job, Trial, User
from backend.db.session import session_scope
from backend.services.errors import NotFound
from backend.services.prostheses import prosthesis_entry


@dataclass
class TrialForView:
    """A trial's rows for its 3D view, read and detached (the session is closed): ``trial`` has its
    streams, subject and prosthesis loaded; ``result`` is its producing job's result ({} if none);
    ``prosthesis`` its prosthesis as ``gse.catalogue``'s entry (None without one)."""

    trial: Trial
    result: dict[str, Any] = field(default_factory=dict)
    prosthesis: dict[str, Any] | None = None


def trial_for_view(trial_id: int) -> TrialForView:
    with session_scope() as db:
        trial = db.get(Trial, trial_id, options=[selectinload(Trial.streams), selectinload(Trial.subject),
                                                 selectinload(Trial.prosthesis)])
        if trial is None:
            raise NotFound("trial", trial_id)
        result = {}
        if trial.produced_by_job_id is not None:
            job = db.get(Job, trial.produced_by_job_id)
            result = dict(job.result or {}) if job is not None else {}
        entry = prosthesis_entry(trial.prosthesis) if trial.prosthesis is not None else None
    return TrialForView(trial, result, entry)


def active_user(find_session: Callable[[Session], Any]) -> User | None:
    """The active user of the web session ``find_session(db)`` returns (None: no such session, or the
    user is gone or inactive), detached from its closed session."""
    with session_scope() as db:
        ws = find_session(db)
        if ws is None:
            return None
        user = db.get(User, ws.user_id)
        if user is None or not user.active:
            return None
        db.expunge(user)
        return user
