"""The job engine's state in the database: every read and write the runner, the reaper and a worker
node make of the job rows. Each write after a claim is conditional on the attempt token, so a stale
attempt (one the reaper gave up on and re-queued) can never overwrite a newer attempt's state.

``workers.runner`` holds the control flow (exceptions, threads, the Celery task) and calls these;
sending a message is passed in as ``send(job_id, token, queue, countdown=None)`` so this module
knows nothing of the broker."""

from __future__ import annotations

import datetime as dt
import uuid
from collections.abc import Callable
from typing import Any

from sqlalchemy import and_, bindparam, case, func, or_, select, update

from backend.db.models import TERMINAL, Job, JobLog, WorkerNode, utcnow
from backend.db.session import session_scope

Send = Callable[..., None]


class AttemptLost(Exception):
    """The attempt no longer holds its job (superseded by the reaper, or asked to stop)."""


# --- one attempt ---------------------------------------------------------------------------------

# Built once: a job's start waits on this statement, and building it costs more than running it.
_CLAIM = (
    update(Job)
    .where(Job.id == bindparam("job_id"), Job.attempt_token == bindparam("token"),
           Job.status.in_(("queued", "running")), Job.cancel_requested.is_(False))
    .where((Job.status == "queued") | (Job.phase == "collect"))
    .values(status="running", started_at=func.coalesce(Job.started_at, bindparam("now", type_=Job.started_at.type)),
            heartbeat_at=bindparam("now", type_=Job.heartbeat_at.type),
            attempts=Job.attempts + case((Job.phase == "collect", 0), else_=1), worker=bindparam("worker"),
            error_reason=None, error_detail=None, reserved_by=None, not_before=None)
    .execution_options(synchronize_session=False)  # a fresh session: no loaded rows to update
)


def claim(job_id: int, token: str, worker: str) -> Job | None:
    """Take a queued job (or a parent re-queued to collect) for this attempt; the row, detached."""
    with session_scope() as db:
        res = db.execute(_CLAIM, {"job_id": job_id, "token": token, "worker": worker, "now": utcnow()})
        if res.rowcount != 1:
            return None
        job = db.get(Job, job_id)
        db.expunge(job)
        return job


def queued_message(job_id: int) -> tuple[str, str]:
    """(attempt token, queue) of a job, to send it."""
    with session_scope() as db:
        job = db.get(Job, job_id)
        return job.attempt_token, job.queue


def guarded_update(job_id: int, token: str, **values: Any) -> bool:
    """Write ``values`` if the attempt still holds the job."""
    with session_scope() as db:
        res = db.execute(update(Job).where(Job.id == job_id, Job.attempt_token == token).values(**values))
        return res.rowcount == 1


def append_log(job_id: int, token: str, lines: list[str]) -> None:
    """Lines for the job's log, numbered in order; an attempt that lost the job writes none."""
    with session_scope() as db:
        job = db.execute(select(Job).where(Job.id == job_id).with_for_update()).scalar_one()
        if job.attempt_token != token:
            return
        for part in lines:
            job.log_lines += 1
            db.add(JobLog(job_id=job_id, seq=job.log_lines, line=part[:4000]))


def asked_to_stop(job_id: int, token: str) -> bool:
    """True once the job was cancelled, superseded, ended, or deleted."""
    with session_scope() as db:
        row = db.execute(select(Job.cancel_requested, Job.attempt_token, Job.status)
                         .where(Job.id == job_id)).one_or_none()
    return row is None or bool(row.cancel_requested) or row.attempt_token != token or row.status != "running"


def beat(job_id: int, token: str) -> None:
    """A running attempt is alive."""
    with session_scope() as db:
        db.execute(update(Job).where(Job.id == job_id, Job.attempt_token == token, Job.status == "running")
                   .values(heartbeat_at=utcnow()))


def cancel_requested(job_id: int, token: str) -> bool:
    with session_scope() as db:
        return bool(db.scalar(select(Job.cancel_requested).where(Job.id == job_id, Job.attempt_token == token)))


def finish(job_id: int, token: str, status: str, values: dict[str, Any],
           writers: list[Callable[[Any], dict | None]] = ()) -> tuple[bool, int | None, dict | None]:
    """End the attempt with ``status`` if it still holds the job; a success also runs ``writers(db)``
    (the rows the kind produced) in the same transaction and merges what they return into the result.
    Returns (won, parent id, result)."""
    try:
        with session_scope() as db:
            stmt = update(Job).where(Job.id == job_id, Job.attempt_token == token)
            if status == "succeeded":  # a job that was asked to stop never ends succeeded
                stmt = stmt.where(Job.cancel_requested.is_(False))
            if db.execute(stmt.values(status=status, phase="", **values)).rowcount != 1:
                raise AttemptLost()
            result = values.get("result")
            if writers:
                result = dict(result or {})
                for write in writers:
                    result = {**(write(db) or {}), **result}
                db.execute(update(Job).where(Job.id == job_id).values(result=result))
            parent_id = db.scalar(select(Job.parent_id).where(Job.id == job_id))
    except AttemptLost:
        return False, None, None
    return True, parent_id, result


def requeue_after(job_id: int, token: str, phase: str, delay_s: float, message: str) -> str | None:
    """Queue the job again after a back-off under a new attempt token (None if this attempt lost it)."""
    new = uuid.uuid4().hex
    with session_scope() as db:
        res = db.execute(update(Job).where(Job.id == job_id, Job.attempt_token == token).values(
            status="queued", attempt_token=new, enqueued_at=utcnow(), heartbeat_at=None, phase=phase,
            not_before=utcnow() + dt.timedelta(seconds=delay_s), progress_message=message))
    return new if res.rowcount == 1 else None


# --- fan-out -------------------------------------------------------------------------------------

def create_child(parent_id: int, token: str, kind: str, params: dict[str, Any], user_id: int | None,
                 key: str | None) -> tuple[int, str, str, bool] | None:
    """A child job of a parent this attempt holds: (id, token, queue, made) to send, or None when
    ``key``'s cell already exists and has its message. A cell an earlier attempt made but that no worker
    has taken (that attempt may have died between the commit and the send) gets a new attempt token
    and is returned with made=False to send again: a message of the old token, if one was sent, is then
    stale and skipped, so the child runs once either way. AttemptLost if this attempt no longer holds
    the parent (or it was cancelled); IntegrityError if a concurrent attempt made the cell between the
    look and the insert."""
    from backend.services.jobs import create_job

    with session_scope() as db:
        held = db.scalar(select(Job.id).where(Job.id == parent_id, Job.attempt_token == token,
                                              Job.cancel_requested.is_(False)))
        if held is None:
            raise AttemptLost()
        if key is not None:
            old = db.execute(select(Job.id, Job.status, Job.started_at, Job.reserved_by, Job.attempt_token, Job.queue)
                             .where(Job.parent_id == parent_id, Job.child_key == key)).one_or_none()
            if old is not None:
                if old.status != "queued" or old.started_at is not None or old.reserved_by is not None:
                    return None
                new = uuid.uuid4().hex
                res = db.execute(update(Job).where(Job.id == old.id, Job.attempt_token == old.attempt_token,
                                                   Job.status == "queued").values(attempt_token=new,
                                                                                   enqueued_at=utcnow()))
                return (old.id, new, old.queue, False) if res.rowcount == 1 else None
        child = create_job(db, kind, params, user_id=user_id, parent_id=parent_id, child_key=key)
        return child.id, child.attempt_token, child.queue, True


def mark_waiting(job_id: int, token: str) -> bool:
    """The parent leaves the worker until its children end."""
    with session_scope() as db:
        res = db.execute(update(Job).where(Job.id == job_id, Job.attempt_token == token,
                                           Job.cancel_requested.is_(False))
                         .values(phase="waiting", progress_message="waiting for child jobs"))
    return res.rowcount == 1


def cancel_siblings(parent_id: int, failed_id: int) -> None:
    """A child failed: its parent will fail, so stop the other children now."""
    with session_scope() as db:
        now = utcnow()
        db.execute(update(Job).where(Job.parent_id == parent_id, Job.id != failed_id, Job.status == "queued")
                   .values(status="cancelled", cancel_requested=True, finished_at=now,
                           progress_message=f"cancelled: sibling job {failed_id} failed"))
        db.execute(update(Job).where(Job.parent_id == parent_id, Job.id != failed_id, Job.status == "running")
                   .values(cancel_requested=True))


def cancel_children(parent_id: int) -> None:
    with session_scope() as db:
        db.execute(update(Job).where(Job.parent_id == parent_id, Job.status == "queued")
                   .values(status="cancelled", cancel_requested=True, finished_at=utcnow(),
                           progress_message="cancelled with its parent"))
        db.execute(update(Job).where(Job.parent_id == parent_id, Job.status == "running")
                   .values(cancel_requested=True))


def child_order(child_key: str | None, job_id: int) -> tuple:
    """The parent's order of its children: a keyed child by its key (which starts with its cell's
    index in the parent's grid, whatever order the cells were submitted in), then unkeyed ones by id."""
    return (child_key is None, child_key or "", job_id)


def children_states(job_id: int) -> list[dict[str, Any]]:
    """The children of a parent in the parent's order (``child_order``), for its collect phase."""
    with session_scope() as db:
        rows = db.execute(select(Job.id, Job.kind, Job.status, Job.params, Job.result, Job.error_reason,
                                 Job.child_key).where(Job.parent_id == job_id)).all()
    rows = sorted(rows, key=lambda r: child_order(r.child_key, r.id))
    return [{k: v for k, v in r._mapping.items() if k != "child_key"} for r in rows]


def resume_parent_if_done(parent_id: int, send: Send) -> None:
    """When the last child of a waiting parent ends, re-queue the parent to collect results."""
    token = uuid.uuid4().hex
    with session_scope() as db:
        total = db.scalar(select(func.count()).select_from(Job).where(Job.parent_id == parent_id)) or 0
        open_children = db.scalar(select(func.count()).select_from(Job).where(
            Job.parent_id == parent_id, Job.status.not_in(TERMINAL)))
        if total:
            done = total - open_children
            db.execute(update(Job).where(Job.id == parent_id, Job.phase == "waiting").values(
                progress_fraction=0.95 * done / total, progress_message=f"{done} of {total} child jobs ended"))
        if open_children:
            return
        res = db.execute(update(Job).where(Job.id == parent_id, Job.phase == "waiting")
                         .values(phase="collect", attempt_token=token, enqueued_at=utcnow()))
        if res.rowcount != 1:
            return
        queue = db.scalar(select(Job.queue).where(Job.id == parent_id))
    send(parent_id, token, queue)


def parent_of(job_id: int) -> int | None:
    with session_scope() as db:
        return db.scalar(select(Job.parent_id).where(Job.id == job_id))


# --- the reaper ------------------------------------------------------------------------------------

def _log_line(db, job_id: int, line: str) -> None:
    job = db.execute(select(Job).where(Job.id == job_id).with_for_update()).scalar_one()
    job.log_lines += 1
    db.add(JobLog(job_id=job_id, seq=job.log_lines, line=line))


def reap(now: dt.datetime, stale_after_s: float, send: Send, log_warning: Callable[..., None],
         discard: Callable[[int, str], None] = lambda _job, _token: None) -> dict[str, int]:
    """One pass of recovery (see ``workers.reaper``): lost running jobs re-queued or failed (and what
    the lost attempt had written removed: ``discard(job_id, its token)``), messages a dead node held
    sent again, waiting parents whose children all ended resumed."""
    stale = now - dt.timedelta(seconds=stale_after_s)
    counts = {"requeued": 0, "failed": 0, "cancelled": 0, "resent": 0, "resumed": 0}
    to_send: list[tuple[int, str, str]] = []

    with session_scope() as db:
        lost = list(db.execute(select(Job.id, Job.attempt_token, Job.attempts, Job.max_attempts, Job.cancel_requested,
                                      Job.worker, Job.queue, Job.phase)
                               .where(Job.status == "running", Job.phase != "waiting",
                                      or_(Job.heartbeat_at.is_(None), Job.heartbeat_at < stale))))
    for row in lost:
        token = uuid.uuid4().hex
        with session_scope() as db:
            base = update(Job).where(Job.id == row.id, Job.attempt_token == row.attempt_token, Job.status == "running")
            if row.cancel_requested:
                res = db.execute(base.values(status="cancelled", finished_at=now, phase="",
                                             progress_message="cancelled (its worker was lost)"))
                key = "cancelled"
            elif row.attempts < row.max_attempts:
                # a parent keeps its phase: one re-queued to collect has children that ended, and one
                # lost while submitting finds the cells it made (children are keyed by their cell)
                res = db.execute(base.values(status="queued", attempt_token=token, enqueued_at=now,
                                             phase="collect" if row.phase == "collect" else "",
                                             reserved_by=None, heartbeat_at=None, worker="",
                                             progress_message=f"re-queued: worker {row.worker or '?'} was lost"))
                key = "requeued"
            else:
                res = db.execute(base.values(
                    status="failed", finished_at=now, phase="",
                    error_reason=(f"the worker running it stopped (no heartbeat for {stale_after_s:g} s) "
                                  f"on each of {row.attempts} attempts; giving up"),
                    progress_message="failed: worker lost"))
                key = "failed"
            if res.rowcount == 1:
                counts[key] += 1
                _log_line(db, row.id, f"reaper: worker {row.worker or '?'} lost the job; {key}")
                if key == "requeued":
                    to_send.append((row.id, token, row.queue))
        if res.rowcount == 1:
            try:  # the lost attempt's files: it can write no rows now (its token is gone)
                discard(row.id, row.attempt_token)
            except Exception:
                log_warning("reaper could not remove the files of job %s's lost attempt", row.id, exc_info=True)
        if key != "requeued" and res.rowcount == 1:
            parent = parent_of(row.id)
            if parent is not None:
                resume_parent_if_done(parent, send)

    # Queued jobs reserved by a dead worker, or whose delayed retry never arrived.
    with session_scope() as db:
        dead_nodes = select(WorkerNode.name).where(or_(WorkerNode.last_seen_at < stale, WorkerNode.stopped_at.is_not(None)))
        orphans = list(db.execute(select(Job.id, Job.attempt_token, Job.queue).where(
            Job.status == "queued",
            or_(and_(Job.reserved_by.is_not(None), Job.reserved_by.in_(dead_nodes)),
                and_(Job.not_before.is_not(None), Job.not_before < stale)))))
    for row in orphans:
        token = uuid.uuid4().hex
        with session_scope() as db:
            res = db.execute(update(Job).where(Job.id == row.id, Job.attempt_token == row.attempt_token,
                                               Job.status == "queued")
                             .values(attempt_token=token, enqueued_at=now, reserved_by=None, not_before=None))
            if res.rowcount == 1:
                counts["resent"] += 1
                _log_line(db, row.id, "reaper: the worker holding its message was lost; sent again")
                to_send.append((row.id, token, row.queue))

    # Parents whose children all ended but which were never resumed.
    with session_scope() as db:
        waiting = list(db.scalars(select(Job.id).where(Job.status == "running", Job.phase == "waiting")))
        ready = [pid for pid in waiting if not db.scalar(select(func.count()).select_from(Job).where(
            Job.parent_id == pid, Job.status.not_in(TERMINAL)))]
    for pid in ready:
        resume_parent_if_done(pid, send)
        counts["resumed"] += 1

    for job_id, token, queue in to_send:
        try:
            send(job_id, token, queue)
        except Exception:  # the broker is down: the next pass tries again (the job stays queued)
            log_warning("reaper could not send job %s", job_id, exc_info=True)
            with session_scope() as db:
                db.execute(update(Job).where(Job.id == job_id, Job.attempt_token == token).values(not_before=now))
    return counts


# --- worker nodes ----------------------------------------------------------------------------------

def register_node(name: str, hostname: str, pid: int, queues: str, concurrency: int) -> None:
    with session_scope() as db:
        node = db.get(WorkerNode, name)
        if node is None:
            node = WorkerNode(name=name)
            db.add(node)
        node.hostname, node.pid, node.queues = hostname, pid, queues
        node.concurrency = int(concurrency)
        node.started_at = node.last_seen_at = utcnow()
        node.stopped_at = None


def node_seen(name: str) -> None:
    with session_scope() as db:
        db.execute(update(WorkerNode).where(WorkerNode.name == name).values(last_seen_at=utcnow()))


def node_stopped(name: str) -> None:
    with session_scope() as db:
        db.execute(update(WorkerNode).where(WorkerNode.name == name).values(stopped_at=utcnow()))


def record_reservation(job_id: int, token: str, node: str) -> None:
    """This node holds the job's message (only while the job is still queued)."""
    waiting = (Job.id == job_id, Job.attempt_token == token, Job.status == "queued")
    with session_scope() as db:
        if db.scalar(select(Job.id).where(*waiting)) is None:
            return
        db.execute(update(Job).where(*waiting).values(reserved_by=node))
