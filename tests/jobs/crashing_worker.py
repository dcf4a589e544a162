"""`python -m tests.jobs.crashing_worker worker …`: the real worker (`backend.cli`), whose pool process
dies (os._exit, as a kill -9 would leave it) on a job's first attempt at the point named by
``GSE_TEST_CRASH_AT``:

- ``before_success``: the kind has returned and stored its files; the success (and its rows) not yet written;
- ``after_success``: the success is committed; the Celery task has not returned;
- ``mid_submit``: a parent has made two of its children.

Later attempts run normally. The patch is made before the pool forks, so every pool process has it."""

from __future__ import annotations

import os

from sqlalchemy import select

from backend.db.models import Job
from backend.db.session import session_scope
from backend.services import job_engine

POINT = os.environ.get("GSE_TEST_CRASH_AT", "")


def _first_attempt(job_id: int) -> bool:
    with session_scope() as db:
        return db.scalar(select(Job.attempts).where(Job.id == job_id)) == 1


def _die() -> None:
    os._exit(137)


_finish = job_engine.finish
_create_child = job_engine.create_child
_made: dict[int, int] = {}


def finish(job_id, token, status, values, writers=()):
    if POINT == "before_success" and status == "succeeded" and _first_attempt(job_id):
        _die()
    out = _finish(job_id, token, status, values, writers)
    if POINT == "after_success" and status == "succeeded" and out[0] and _first_attempt(job_id):
        _die()
    return out


def create_child(parent_id, token, kind, params, user_id, key):
    out = _create_child(parent_id, token, kind, params, user_id, key)
    if POINT == "mid_submit" and out is not None and out[3] and _first_attempt(parent_id):
        _made[parent_id] = _made.get(parent_id, 0) + 1
        if _made[parent_id] == 2:
            _die()
    return out


job_engine.finish = finish
job_engine.create_child = create_child

if __name__ == "__main__":
    from backend.cli import app

    app()
