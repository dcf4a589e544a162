"""Submitting, cancelling and describing jobs (used by the API, the CLI and parent jobs)."""

from __future__ import annotations

import copy
import uuid
from collections.abc import Iterable
from typing import Any

from pydantic import ValidationError
from sqlalchemy import bindparam, func, select, update
from sqlalchemy import inspect as sa_inspect
from sqlalchemy.engine import Connection
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.db.models import TERMINAL, AuditEvent, Job, JobLog, utcnow
from backend.db.session import session_scope
from backend.services.common import page
from backend.services.errors import (
    Forbidden,
    Invalid,
    NotFound,
    TooManyQueued,
    Unavailable,
    scrub_paths,
)
from backend.services.users import audit_values, record, role_at_least
from backend.settings import get_settings
from workers.registry import KINDS, get_kind

__all__ = ["TERMINAL", "validate_params", "create_job", "submit", "cancel", "cancel_by", "get_job", "list_jobs",
           "log_page", "job_exists", "event_snapshot", "children_ids", "job_documents", "job_document",
           "kinds_document"]


def validate_params(kind_name: str, params: dict[str, Any] | None):
    try:
        kind = get_kind(kind_name)
    except KeyError as exc:
        raise Invalid(str(exc.args[0]), field="kind") from None
    try:
        return kind, kind.params(**(params or {}))
    except ValidationError as exc:
        fields = [(("params", *[str(p) for p in e["loc"]]), e["msg"]) for e in exc.errors()]
        names = ", ".join(".".join(path[1:]) or "params" for path, _ in fields)
        raise Invalid(f"invalid parameters for {kind_name}: {names}", fields=fields) from None


def create_job(db: Session, kind_name: str, params: dict[str, Any] | None, *, user_id: int | None,
               parent_id: int | None = None, idempotency_key: str | None = None,
               child_key: str | None = None) -> Job:
    kind, model = validate_params(kind_name, params)
    if kind.check is not None:
        kind.check(db, model)
    job = Job(**_new_row(kind, model, user_id, parent_id=parent_id, idempotency_key=idempotency_key,
                         child_key=child_key))
    db.add(job)
    db.flush()
    return job


def _new_row(kind, model, user_id: int | None, *, parent_id: int | None = None, idempotency_key: str | None = None,
             child_key: str | None = None) -> dict[str, Any]:
    """A new job's columns (all but its id, and its result, left NULL): queued, with its first
    attempt's token already set (so sending it needs no second write)."""
    now = utcnow()
    return dict(kind=kind.name, queue=kind.queue, params=model.model_dump(mode="json"), status="queued",
                progress_fraction=0.0, progress_message="", attempts=0, max_attempts=get_settings().job_max_attempts,
                attempt_token=uuid.uuid4().hex, worker="", heartbeat_at=None, cancel_requested=False, created_at=now,
                enqueued_at=now, started_at=None, finished_at=None, error_reason=None, error_detail=None,
                parent_id=parent_id, submitted_by=user_id, idempotency_key=idempotency_key, log_lines=0, phase="",
                reserved_by=None, not_before=None, child_key=child_key)


# The submission's statements, built once: building a statement costs more than running it on
# SQLite (≈ 0.1 ms each), and a job's start waits on all of them. Core, on the session's own
# connection and transaction: the ORM's unit of work is not needed to write two rows.
_JOBS = Job.__table__
_AUDIT = AuditEvent.__table__
_BY_KEY = select(Job).where(Job.submitted_by == bindparam("user_id"), Job.idempotency_key == bindparam("key"))
_WAITING = (select(func.count()).select_from(_JOBS)
            .where(_JOBS.c.submitted_by == bindparam("user_id"), _JOBS.c.status == "queued",
                   _JOBS.c.parent_id.is_(None)))
_INSERT_JOB = _JOBS.insert()
_INSERT_AUDIT = _AUDIT.insert()


def submit(db: Session, kind_name: str, params: dict[str, Any] | None, *, user_id: int | None,
           idempotency_key: str | None = None, audit_by: Any = None, ip: str = "") -> tuple[Job, bool]:
    """Validate, store and enqueue a job. Returns (job, created); a repeated key returns the old job.

    The job row, and with ``audit_by`` (the submitting user) its audit row, are written in one
    commit before the message is sent. The job returned is the row as committed."""
    from workers.runner import send

    if idempotency_key:
        existing = db.scalars(_BY_KEY, {"user_id": user_id, "key": idempotency_key}).first()
        if existing is not None:
            return _same_request(existing, kind_name, params), False
    kind, model = validate_params(kind_name, params)
    if kind.check is not None:
        kind.check(db, model)
    conn = db.connection()
    if user_id is not None:
        _within_queue_limit(conn, user_id)
    row = _new_row(kind, model, user_id, idempotency_key=idempotency_key)
    try:
        row["id"] = conn.execute(_INSERT_JOB, row).inserted_primary_key[0]
        if audit_by is not None:
            conn.execute(_INSERT_AUDIT, audit_values(audit_by, "create", "job", row["id"], {"kind": kind.name}, ip))
        db.commit()
    except IntegrityError:
        db.rollback()
        if not idempotency_key:
            raise
        existing = db.scalars(_BY_KEY, {"user_id": user_id, "key": idempotency_key}).first()
        if existing is None:
            raise
        return _same_request(existing, kind_name, params), False
    try:
        send(row["id"], row["attempt_token"], row["queue"])
    except Exception as exc:  # broker unreachable: the job must not look accepted
        db.execute(update(Job).where(Job.id == row["id"]).values(
            status="failed", finished_at=utcnow(), error_reason=f"the job broker is unreachable: {exc}"))
        db.commit()
        raise Unavailable(f"the job broker is unreachable; job {row['id']} was not queued ({exc})",
                          retry_after_s=10, job_id=row["id"]) from exc
    # The row as committed, not in the session: queued, no children yet (a worker may already be
    # running it; the answer describes the submission, and GET /jobs/{id} the moment after).
    return Job(**row), True


def _same_request(existing: Job, kind_name: str, params: dict[str, Any] | None) -> Job:
    """A repeated Idempotency-Key returns its job only for the same request (the IETF
    Idempotency-Key draft: a different body under a used key is a client error)."""
    _kind, model = validate_params(kind_name, params)
    if existing.kind != kind_name or existing.params != model.model_dump(mode="json"):
        raise Invalid(f"this Idempotency-Key was already used for job {existing.id} with a different "
                      "kind or parameters; use a new key for a new request",
                      fields=[(("header", "Idempotency-Key"), "reused with a different request")])
    return existing


def _within_queue_limit(conn: Connection, user_id: int) -> None:
    """Each user may have at most ``GSE_MAX_QUEUED_JOBS_PER_USER`` jobs waiting (429 past it)."""
    limit = get_settings().max_queued_jobs_per_user
    waiting = conn.execute(_WAITING, {"user_id": user_id}).scalar() or 0
    if waiting >= limit:
        raise TooManyQueued(f"you already have {waiting} jobs waiting (at most {limit}); wait for some to start "
                            "or cancel some", retry_after_s=30)


def cancel(db: Session, job: Job) -> Job:
    """Cancel a job: a queued one at once, a running one at its next check; children with it."""
    if job.status in TERMINAL:
        return job
    ids = [job.id] + _descendants(db, job.id)
    now = utcnow()
    db.execute(update(Job).where(Job.id.in_(ids), Job.status == "queued")
               .values(status="cancelled", cancel_requested=True, finished_at=now, progress_message="cancelled"))
    db.execute(update(Job).where(Job.id.in_(ids), Job.status == "running", Job.phase == "waiting")
               .values(status="cancelled", cancel_requested=True, finished_at=now, phase="",
                       progress_message="cancelled"))
    db.execute(update(Job).where(Job.id.in_(ids), Job.status == "running").values(cancel_requested=True))
    db.commit()
    db.refresh(job)
    return job


def _descendants(db: Session, job_id: int) -> list[int]:
    out: list[int] = []
    frontier = [job_id]
    while frontier:
        kids = list(db.scalars(select(Job.id).where(Job.parent_id.in_(frontier))))
        out.extend(kids)
        frontier = kids
    return out


def children_ids(db: Session, jobs: Iterable[Job]) -> dict[int, list[int]]:
    """Each job's children's ids, in order: from ``Job.children`` where that was loaded (``selectinload``),
    else all the others' in one query."""
    out: dict[int, list[int]] = {}
    ask: list[int] = []
    for job in jobs:
        if "children" in sa_inspect(job).unloaded:
            ask.append(job.id)
            out[job.id] = []
        else:
            out[job.id] = [c.id for c in job.children]
    if ask:
        for parent_id, child_id in db.execute(select(Job.parent_id, Job.id).where(Job.parent_id.in_(ask))
                                              .order_by(Job.id)):
            out[parent_id].append(child_id)
    return out


def job_documents(db: Session, jobs: Iterable[Job], *, with_result: bool = True,
                  show_detail: bool = False) -> list[dict[str, Any]]:
    """``job_document`` of each job, their children looked up in one query."""
    jobs = list(jobs)
    kids = children_ids(db, jobs)
    return [job_document(db, j, with_result=with_result, show_detail=show_detail, children=kids[j.id]) for j in jobs]


def job_document(db: Session, job: Job, *, with_result: bool = True, new: bool = False,
                 show_detail: bool = False, children: list[int] | None = None) -> dict[str, Any]:
    """The job as the API shows it; ``new``: just submitted (no children to look up); ``children``:
    its children's ids where the caller has them (``job_documents`` for a list). A failure's
    ``detail`` (its traceback) is shown only with ``show_detail`` (admins); the reason to all."""
    if children is None:
        children = [] if new else children_ids(db, [job])[job.id]
    doc = {
        "id": job.id,
        "kind": job.kind,
        "queue": job.queue,
        "params": job.params,
        "status": job.status,
        "progress": {"fraction": round(job.progress_fraction or 0.0, 4), "message": job.progress_message or ""},
        "attempts": job.attempts,
        "created_at": job.created_at,
        "started_at": job.started_at,
        "finished_at": job.finished_at,
        "error": ({"reason": scrub_paths(job.error_reason), "detail": (job.error_detail or "") if show_detail else ""}
                  if job.status == "failed" and job.error_reason else None),
        "result": job.result if with_result else None,
        "parent_id": job.parent_id,
        "children": children,
        "submitted_by": job.submitted_by,
        "cancel_requested": job.cancel_requested,
        "worker": job.worker or None,
    }
    return doc


_kinds_built: tuple[tuple, list[dict[str, Any]]] | None = None


def kinds_document() -> list[dict[str, Any]]:
    """Every kind with its parameters' JSON schema: built once per set of registered kinds
    (building the schemas takes ≈ 4.5 ms, and the job form asks twice per page); a copy each call."""
    global _kinds_built
    key = tuple((name, id(k)) for name, k in KINDS.items())
    if _kinds_built is None or _kinds_built[0] != key:
        _kinds_built = (key, [{"kind": k.name, "queue": k.queue, "min_role": k.min_role, "description": k.description,
                               "params_schema": k.params.model_json_schema()} for k in KINDS.values()])
    return copy.deepcopy(_kinds_built[1])


# --- reading and cancelling, for the API and the CLI -------------------------------------------------

def get_job(db: Session, job_id: int) -> Job:
    job = db.get(Job, job_id)
    if job is None:
        raise NotFound("job", job_id)
    return job


def list_jobs(db: Session, limit: int, offset: int, *, status: str | None = None, kind: str | None = None,
              parent_id: int | None = None, top_level: bool = False) -> dict[str, Any]:
    """Jobs, newest first, filtered, as a page of documents without results."""
    stmt = select(Job).order_by(Job.id.desc())
    if status:
        stmt = stmt.where(Job.status == status)
    if kind:
        stmt = stmt.where(Job.kind == kind)
    if parent_id is not None:
        stmt = stmt.where(Job.parent_id == parent_id)
    if top_level:
        stmt = stmt.where(Job.parent_id.is_(None))
    return page(db, stmt, limit, offset, lambda items: job_documents(db, items, with_result=False))


def cancel_by(db: Session, job_id: int, user, *, ip: str = "") -> Job:
    """``user`` cancels a job: its submitter, a researcher or an admin may (``Forbidden`` otherwise). Audited."""
    job = get_job(db, job_id)
    if job.submitted_by != user.id and not role_at_least(user.role, "researcher"):
        raise Forbidden("only the submitter, a researcher or an admin may cancel this job")
    job = cancel(db, job)
    record(db, user, "cancel", "job", job.id, {}, ip)
    db.commit()
    return job


def _log_lines(db: Session, job_id: int, since: int, limit: int) -> list[JobLog]:
    return list(db.scalars(select(JobLog).where(JobLog.job_id == job_id, JobLog.seq > since)
                           .order_by(JobLog.seq).limit(limit)))


def log_page(db: Session, job_id: int, since: int = 0, limit: int = 1000) -> dict[str, Any]:
    """A job's log lines after line number ``since`` (``NotFound`` for no such job)."""
    get_job(db, job_id)
    rows = _log_lines(db, job_id, since, limit)
    nxt = rows[-1].seq if rows else since
    return {"job_id": job_id, "since": since, "next": nxt,
            "lines": [{"seq": r.seq, "at": r.at, "line": r.line} for r in rows]}


def job_exists(job_id: int) -> None:
    """``NotFound`` unless the job exists (in a session of its own: for a live event stream)."""
    with session_scope() as s:
        get_job(s, job_id)


def event_snapshot(job_id: int, since: int, limit: int = 500) -> tuple[dict[str, Any], list[tuple[int, str]]]:
    """The job's document (without its result) and its log lines after ``since``, read in a session
    of its own (an event stream holds no connection between its polls)."""
    with session_scope() as s:
        job = get_job(s, job_id)
        doc = job_document(s, job, with_result=False)
        return doc, [(r.seq, r.line) for r in _log_lines(s, job_id, since, limit)]
