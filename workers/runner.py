"""The one job runner: claims a job row, runs its kind's function, writes status, progress,
log and result back to the row.

Every write after the claim is conditional on the attempt token, so a stale attempt (one the
reaper already gave up on and re-queued) can never overwrite a newer attempt's state.
"""

from __future__ import annotations

import datetime as dt
import logging
import os
import threading
import time
import traceback
import uuid
from typing import Any

from sqlalchemy import case, func, select, update
from sqlalchemy.exc import DBAPIError, IntegrityError, OperationalError

from backend.db.models import TERMINAL, Job, JobLog, utcnow
from backend.db.session import session_scope
from backend.services.errors import DomainError, scrub_paths
from backend.settings import get_settings
from backend.storage import get_store
from gse.errors import GSEError
from workers.celery_app import TASK_NAME, app
from workers.registry import get_kind

log = logging.getLogger("gse.worker")


class JobCancelled(Exception):
    """Raised inside a runner when its job was cancelled (or superseded) while it ran."""


class JobFailed(Exception):
    """A runner's way to fail with a reason a person can act on (no retry)."""

    def __init__(self, reason: str, detail: str = ""):
        self.reason = reason
        self.detail = detail
        super().__init__(reason)


class Suspend(Exception):
    """A parent job leaves the worker while it waits for its children (see JobContext.wait_for_children)."""


def worker_name() -> str:
    """This process as ``<node>/<pid>``: the worker node's name and the pool process."""
    from workers.lifecycle import node_name

    return f"{node_name()}/{os.getpid()}"


TRANSIENT = (OperationalError,)  # database busy or unreachable: worth another attempt


def backoff_s(attempt: int) -> float:
    return min(60.0, 2.0 ** attempt)


# --- submission --------------------------------------------------------------------------------

def send(job_id: int, token: str, queue: str, countdown: float | None = None) -> None:
    for attempt in range(3):
        try:
            app.send_task(TASK_NAME, args=[job_id, token], queue=queue, countdown=countdown,
                          retry=True, retry_policy={"max_retries": 3, "interval_start": 0.2, "interval_step": 0.5})
            return
        except IntegrityError:
            # kombu's SQLite transport creates a queue's row on first use; two processes doing so at
            # once collide. The row exists now: send again.
            if attempt == 2:
                raise
            time.sleep(0.05)


def enqueue(job_id: int) -> str:
    """Send a queued job (created with its first attempt token) to its queue."""
    with session_scope() as db:
        job = db.get(Job, job_id)
        token, queue = job.attempt_token, job.queue
    send(job_id, token, queue)
    return token


# --- the context a runner sees -------------------------------------------------------------------

class JobContext:
    def __init__(self, job_id: int, token: str, kind: str, user_id: int | None, phase: str = ""):
        self.job_id = job_id
        self.token = token
        self.kind = kind
        self.user_id = user_id
        self.phase = phase
        self.store = get_store()
        self._written: list[str] = []
        self._on_success: list[tuple[Any, str | None, Any]] = []
        self._last_progress = 0.0
        self._last_stop_check = 0.0
        self._stop = False

    # Writes guarded by the attempt token
    def _guarded(self, **values: Any) -> bool:
        with session_scope() as db:
            res = db.execute(update(Job).where(Job.id == self.job_id, Job.attempt_token == self.token)
                             .values(**values))
            return res.rowcount == 1

    def progress(self, fraction: float, message: str = "") -> None:
        now = time.monotonic()
        if fraction < 1.0 and now - self._last_progress < 0.25:
            return
        self._last_progress = now
        fraction = float(min(max(fraction, 0.0), 1.0))
        if not self._guarded(progress_fraction=fraction, progress_message=message[:500], heartbeat_at=utcnow()):
            raise JobCancelled("superseded by a newer attempt")

    def log(self, line: str) -> None:
        with session_scope() as db:
            job = db.execute(select(Job).where(Job.id == self.job_id).with_for_update()).scalar_one()
            if job.attempt_token != self.token:
                return
            for part in str(line).splitlines() or [""]:
                job.log_lines += 1
                db.add(JobLog(job_id=self.job_id, seq=job.log_lines, line=part[:4000]))

    def should_stop(self) -> bool:
        """True once the job was cancelled or superseded; polled by long runners between steps."""
        if self._stop:
            return True
        now = time.monotonic()
        if now - self._last_stop_check < 0.5:
            return False
        self._last_stop_check = now
        with session_scope() as db:
            row = db.execute(select(Job.cancel_requested, Job.attempt_token, Job.status)
                             .where(Job.id == self.job_id)).one()
        self._stop = bool(row.cancel_requested) or row.attempt_token != self.token or row.status != "running"
        return self._stop

    def check_cancel(self) -> None:
        if self.should_stop():
            raise JobCancelled("cancelled")

    def track(self, key: str) -> str:
        """Note an artifact key this attempt wrote; it is deleted unless the job succeeds."""
        self._written.append(key)
        return key

    def discard_written(self) -> None:
        for key in reversed(self._written):
            self.store.delete(key)
            self.store.delete_prefix(key)  # a trial's whole folder is tracked by its prefix
        self._written.clear()

    def keep_written(self) -> None:
        self._written.clear()

    def on_success(self, write, message: str | None = None, after=None) -> None:
        """Rows this attempt produced, written only with its ``succeeded``: ``write(db)`` runs in the
        transaction that marks the job succeeded under this attempt's token, so a superseded, failed
        or cancelled attempt leaves no rows (its files go with ``discard_written``). It may return a
        dict merged into the job's result (the new rows' ids); ``message`` is logged after the commit,
        formatted with that result, and ``after(result)`` called then (work to start once the rows
        exist, such as queueing their analyses)."""
        self._on_success.append((write, message, after))

    # Fan-out
    def submit_child(self, kind: str, params: dict[str, Any], key: str | None = None) -> int | None:
        """Create and send one child job. With ``key`` (its cell in the fan-out) the child is created
        at most once per parent: when an earlier or a concurrent attempt of this parent already made
        that cell, nothing is created or sent and None is returned. Only the attempt that holds the
        job may submit."""
        from backend.services.jobs import create_job

        try:
            with session_scope() as db:
                held = db.scalar(select(Job.id).where(Job.id == self.job_id, Job.attempt_token == self.token,
                                                      Job.cancel_requested.is_(False)))
                if held is None:
                    raise JobCancelled("superseded or cancelled while submitting children")
                if key is not None and db.scalar(select(Job.id).where(Job.parent_id == self.job_id,
                                                                       Job.child_key == key)) is not None:
                    return None
                child = create_job(db, kind, params, user_id=self.user_id, parent_id=self.job_id, child_key=key)
                child_id, token, queue = child.id, child.attempt_token, child.queue
        except IntegrityError:
            if key is None:
                raise
            return None  # a concurrent attempt made this cell between the look and the insert
        send(child_id, token, queue)  # the row as committed: no second session to read it back
        return child_id

    def wait_for_children(self) -> None:
        """Release the worker until every child has ended; the job is re-queued in phase "collect"."""
        with session_scope() as db:
            res = db.execute(update(Job).where(Job.id == self.job_id, Job.attempt_token == self.token,
                                               Job.cancel_requested.is_(False))
                             .values(phase="waiting", progress_message="waiting for child jobs"))
        if res.rowcount != 1:
            raise JobCancelled("cancelled while submitting children")
        resume_parent_if_done(self.job_id)  # children that already ended would never resume it
        raise Suspend()


# --- heartbeat ---------------------------------------------------------------------------------

class Heartbeat(threading.Thread):
    def __init__(self, job_id: int, token: str, interval_s: float):
        super().__init__(daemon=True, name=f"heartbeat-{job_id}")
        self.job_id, self.token, self.interval_s = job_id, token, interval_s
        self.stopped = threading.Event()

    def run(self) -> None:
        while not self.stopped.wait(self.interval_s):
            try:
                with session_scope() as db:
                    db.execute(update(Job).where(Job.id == self.job_id, Job.attempt_token == self.token,
                                                 Job.status == "running").values(heartbeat_at=utcnow()))
            except Exception:  # a missed beat is tolerated; the reaper allows several
                log.warning("heartbeat for job %s failed", self.job_id, exc_info=True)

    def stop(self) -> None:
        self.stopped.set()


class CancelWatch(threading.Thread):
    """Every kind honours cancel within 2 s: a kind that checks ``ctx.check_cancel()`` stops by
    itself (it polls every 0.5 s); one that does not is interrupted ``grace_s`` after the request
    by ``JobCancelled`` raised in the job's thread (between two Python bytecodes, so also inside
    numpy/torch loops, though not inside one long C call)."""

    def __init__(self, job_id: int, token: str, grace_s: float = 1.0, poll_s: float = 0.25):
        super().__init__(daemon=True, name=f"cancel-watch-{job_id}")
        self.job_id, self.token, self.grace_s, self.poll_s = job_id, token, grace_s, poll_s
        self.target = threading.get_ident()
        self.stopped = threading.Event()
        self.lock = threading.Lock()
        self.armed = True
        self.fired = False

    def _asked_to_stop(self) -> bool:
        with session_scope() as db:
            row = db.execute(select(Job.cancel_requested, Job.attempt_token, Job.status)
                             .where(Job.id == self.job_id)).one_or_none()
        return row is None or bool(row.cancel_requested) or row.attempt_token != self.token or row.status != "running"

    def run(self) -> None:
        asked_at = None
        while not self.stopped.wait(self.poll_s):
            try:
                if not self._asked_to_stop():
                    continue
            except Exception:  # the database is busy: look again at the next poll
                continue
            now = time.monotonic()
            asked_at = asked_at if asked_at is not None else now
            if now - asked_at < self.grace_s:
                continue
            with self.lock:
                if self.armed:
                    import ctypes

                    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self.target),
                                                               ctypes.py_object(JobCancelled))
                    self.fired = True
            asked_at = now  # again after another grace period if the first did not land

    def disarm(self) -> None:
        """The runner returned or raised: interrupt nothing from now on (a pending interruption
        is withdrawn)."""
        with self.lock:
            self.armed = False
            if self.fired:
                import ctypes

                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self.target), None)
        self.stopped.set()


# --- the task ----------------------------------------------------------------------------------

def _claim(job_id: int, token: str) -> Job | None:
    with session_scope() as db:
        res = db.execute(
            update(Job)
            .where(Job.id == job_id, Job.attempt_token == token, Job.status.in_(("queued", "running")),
                   Job.cancel_requested.is_(False))
            .where((Job.status == "queued") | (Job.phase == "collect"))
            .values(status="running", started_at=func.coalesce(Job.started_at, utcnow()), heartbeat_at=utcnow(),
                    attempts=Job.attempts + case((Job.phase == "collect", 0), else_=1), worker=worker_name(), error_reason=None, error_detail=None,
                    reserved_by=None, not_before=None)
        )
        if res.rowcount != 1:
            return None
        job = db.get(Job, job_id)
        db.expunge(job)
        return job


class _Lost(Exception):
    """The guarded status write found another attempt's token: roll the transaction back."""


def _finish(ctx: JobContext, status: str, **values: Any) -> bool:
    """End this attempt with ``status`` if it still holds the job. A success writes the rows the kind
    gave to ``ctx.on_success`` in the same transaction: both land, or neither does."""
    values.setdefault("finished_at", utcnow())
    writers = ctx._on_success if status == "succeeded" else []
    ctx._on_success = []
    messages: list[str] = []
    afters: list[Any] = []
    try:
        with session_scope() as db:
            stmt = update(Job).where(Job.id == ctx.job_id, Job.attempt_token == ctx.token)
            if status == "succeeded":  # a job that was asked to stop never ends succeeded
                stmt = stmt.where(Job.cancel_requested.is_(False))
            if db.execute(stmt.values(status=status, phase="", **values)).rowcount != 1:
                raise _Lost()
            if writers:
                result = dict(values.get("result") or {})
                for write, message, after in writers:
                    result = {**(write(db) or {}), **result}
                    if message:
                        messages.append(message)
                    if after is not None:
                        afters.append(after)
                db.execute(update(Job).where(Job.id == ctx.job_id).values(result=result))
                values["result"] = result
            parent_id = db.scalar(select(Job.parent_id).where(Job.id == ctx.job_id))
    except _Lost:
        return False
    for message in messages:
        ctx.log(message.format(**values["result"]))
    for after in afters:
        try:
            after(values["result"])
        except Exception:  # the job has succeeded; what follows it is not part of its outcome
            log.warning("job %s: a follow-up after its success failed", ctx.job_id, exc_info=True)
    if parent_id is not None:
        if status == "failed":
            cancel_siblings(parent_id, ctx.job_id)
        resume_parent_if_done(parent_id)
    return True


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


def children_states(job_id: int) -> list[dict[str, Any]]:
    """The ended children of a parent, in submission order (for its collect phase)."""
    with session_scope() as db:
        rows = db.execute(select(Job.id, Job.kind, Job.status, Job.params, Job.result, Job.error_reason)
                          .where(Job.parent_id == job_id).order_by(Job.id)).all()
    return [dict(r._mapping) for r in rows]


def succeeded_children(job_id: int, name=lambda k: f"child job {k['id']}") -> list[dict[str, Any]]:
    """The children of a parent in its collect phase; JobFailed naming the first one that did not
    succeed (a failed one before a cancelled one), as ``name(child)`` describes it."""
    kids = children_states(job_id)
    bad = [k for k in kids if k["status"] != "succeeded"]
    if bad:
        first = next((k for k in bad if k["status"] == "failed"), bad[0])
        raise JobFailed(f"{name(first)} {first['status']}" + (f": {first['error_reason']}" if first["error_reason"] else ""))
    return kids


def resume_parent_if_done(parent_id: int) -> None:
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


def execute(job_id: int, token: str) -> str:
    """Run one attempt of a job; returns the status it ended with (or "skipped")."""
    job = _claim(job_id, token)
    if job is None:
        log.info("job %s: message for attempt %s is stale or cancelled; skipped", job_id, token[:8])
        return "skipped"
    kind = get_kind(job.kind)
    ctx = JobContext(job_id, token, job.kind, job.submitted_by, phase=job.phase)
    beat = Heartbeat(job_id, token, get_settings().job_heartbeat_s)
    beat.start()
    watch = CancelWatch(job_id, token)
    watch.start()
    started = time.monotonic()
    try:
        try:
            params = kind.params(**job.params)
            ctx.log(f"{job.kind} started on {worker_name()} (attempt {job.attempts})")
            result = kind.load_runner()(ctx, params)
        finally:
            watch.disarm()
        if result is None:
            result = {}
        if not _finish(ctx, "succeeded", result=result, progress_fraction=1.0,
                       progress_message="done"):
            ctx.discard_written()
            if _cancel_requested(job_id, token):  # cancelled after its last check: not a success
                if _finish(ctx, "cancelled", progress_message="cancelled"):
                    cancel_children(job_id)
                return "cancelled"
            return "superseded"
        ctx.keep_written()
        took = time.monotonic() - started
        first = job.started_at
        if ctx.phase == "collect" and first is not None:
            # a parent's last attempt only collects: say how long the whole job took, children included
            total = (utcnow() - (first if first.tzinfo else first.replace(tzinfo=dt.timezone.utc))).total_seconds()
            ctx.log(f"succeeded in {total:.1f} s, its child jobs included ({took:.1f} s collecting their results)")
        else:
            ctx.log(f"succeeded in {took:.1f} s")
        return "succeeded"
    except Suspend:
        ctx.keep_written()
        return "waiting"
    except JobCancelled:
        ctx.discard_written()
        # only the attempt that still holds the job may stop its children: a stale one (superseded
        # by the reaper) raising JobCancelled here must leave the live attempt's children alone
        if not _finish(ctx, "cancelled", progress_message="cancelled"):
            return "superseded"
        cancel_children(job_id)
        return "cancelled"
    except JobFailed as exc:
        ctx.discard_written()
        _fail(ctx, exc.reason, exc.detail)
        return "failed"
    except DomainError as exc:  # a service-layer refusal (bad reference, store failure) raised in a job
        ctx.discard_written()
        _fail(ctx, exc.detail, traceback.format_exc(limit=8))
        return "failed"
    except (GSEError, ValueError, KeyError, FileNotFoundError) as exc:
        # Bad parameters or data: fail at once with the reason, no retry.
        ctx.discard_written()
        reason = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        _fail(ctx, str(reason), traceback.format_exc(limit=8))
        return "failed"
    except TRANSIENT as exc:
        ctx.discard_written()
        return _retry_later(ctx, job, exc)
    except DBAPIError as exc:
        ctx.discard_written()
        _fail(ctx, f"database error: {getattr(exc, 'orig', exc)}", traceback.format_exc(limit=8))
        return "failed"
    except Exception as exc:  # a bug: keep the traceback for whoever reads the job
        ctx.discard_written()
        log.exception("job %s crashed", job_id)
        _fail(ctx, f"internal error: {type(exc).__name__}: {exc}", traceback.format_exc())
        return "failed"
    finally:
        watch.disarm()
        beat.stop()


def _cancel_requested(job_id: int, token: str) -> bool:
    with session_scope() as db:
        return bool(db.scalar(select(Job.cancel_requested).where(Job.id == job_id, Job.attempt_token == token)))


def _retry_later(ctx: JobContext, job: Job, exc: Exception) -> str:
    """A transient error: queue the job again after a back-off, within its attempt limit."""
    reason = f"transient error: {getattr(exc, 'orig', exc)}"
    if job.attempts >= job.max_attempts:
        _fail(ctx, f"{reason} (on each of {job.attempts} attempts; giving up)", traceback.format_exc(limit=8))
        return "failed"
    delay = backoff_s(job.attempts)
    token = uuid.uuid4().hex
    for _ in range(5):  # the database itself may be what is failing: wait for it a little
        try:
            with session_scope() as db:
                res = db.execute(update(Job).where(Job.id == ctx.job_id, Job.attempt_token == ctx.token).values(
                    status="queued", attempt_token=token, enqueued_at=utcnow(), heartbeat_at=None, phase=job.phase,
                    not_before=utcnow() + dt.timedelta(seconds=delay),
                    progress_message=f"retrying in {delay:.0f} s after a {reason}"))
            if res.rowcount != 1:
                return "superseded"
            break
        except TRANSIENT:
            time.sleep(1.0)
    else:
        return "failed"  # the job row is unreachable; the reaper will find it by its stale heartbeat
    send(ctx.job_id, token, job.queue, countdown=delay)
    return "retrying"


def _fail(ctx: JobContext, reason: str, detail: str = "") -> None:
    # The reason is for every reader (and the job log): no server paths. The traceback
    # (detail) stays with the row, shown to admins only, and goes to the worker's log.
    reason = scrub_paths(str(reason)) or "failed"
    if detail:
        log.info("job %s failed: %s\n%s", ctx.job_id, reason, detail)
    try:
        ctx.log(f"failed: {reason}")
    except Exception:
        pass
    _finish(ctx, "failed", error_reason=reason[:2000], error_detail=detail[-20000:])


@app.task(name=TASK_NAME, bind=True, acks_late=True, ignore_result=True, max_retries=None)
def run_job(self, job_id: int, token: str) -> str:
    try:
        return execute(job_id, token)
    except TRANSIENT as exc:
        # The database was unreachable before the job could even be claimed: keep the message.
        raise self.retry(exc=exc, countdown=backoff_s(min(self.request.retries, 5)))
