"""The one job runner: claims a job row, runs its kind's function, writes status, progress,
log and result back to the row (through ``backend.services.job_engine``, which holds every
statement on the job rows).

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
from typing import Any

from sqlalchemy.exc import DBAPIError, IntegrityError, OperationalError

from backend.services import job_engine
from backend.services.job_engine import utcnow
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


def attempt_root(job_id: int, token: str) -> str:
    """The store folder every file of one attempt goes under: removed with the attempt when it does not
    succeed, by the runner (it failed, was cancelled or superseded) or by the reaper (its worker died)."""
    return f"jobs/{job_id}/{token[:12]}"


# --- submission --------------------------------------------------------------------------------

_RETRY = {"max_retries": 3, "interval_start": 0.2, "interval_step": 0.5}


def send(job_id: int, token: str, queue: str, countdown: float | None = None) -> None:
    for attempt in range(3):
        try:
            # The queues are declared when the lab and each worker start (declare_queues), so a send
            # does not declare its queue again; and the message's shown arguments are the job and
            # its attempt, written here rather than by Celery's generic repr of every argument.
            app.send_task(TASK_NAME, args=[job_id, token], queue=queue, countdown=countdown,
                          retry=True, retry_policy=_RETRY, declare=[], argsrepr=f"(job {job_id}, attempt {token[:8]})",
                          kwargsrepr="{}")
            return
        except IntegrityError:
            # kombu's SQLite transport creates a queue's row on first use; two processes doing so at
            # once collide. The row exists now: send again.
            if attempt == 2:
                raise
            time.sleep(0.05)


def enqueue(job_id: int) -> str:
    """Send a queued job (created with its first attempt token) to its queue."""
    token, queue = job_engine.queued_message(job_id)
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
        self.root = attempt_root(job_id, token)
        self._folders = 0
        self._on_success: list[tuple[Any, str | None, Any]] = []
        self._last_progress = 0.0
        self._last_stop_check = 0.0
        self._stop = False

    # Writes guarded by the attempt token
    def _guarded(self, **values: Any) -> bool:
        return job_engine.guarded_update(self.job_id, self.token, **values)

    def progress(self, fraction: float, message: str = "") -> None:
        now = time.monotonic()
        if fraction < 1.0 and now - self._last_progress < 0.25:
            return
        self._last_progress = now
        fraction = float(min(max(fraction, 0.0), 1.0))
        if not self._guarded(progress_fraction=fraction, progress_message=message[:500], heartbeat_at=utcnow()):
            raise JobCancelled("superseded by a newer attempt")

    def log(self, line: str) -> None:
        job_engine.append_log(self.job_id, self.token, str(line).splitlines() or [""])

    def should_stop(self) -> bool:
        """True once the job was cancelled or superseded; polled by long runners between steps."""
        if self._stop:
            return True
        now = time.monotonic()
        if now - self._last_stop_check < 0.5:
            return False
        self._last_stop_check = now
        self._stop = job_engine.asked_to_stop(self.job_id, self.token)
        return self._stop

    def check_cancel(self) -> None:
        if self.should_stop():
            raise JobCancelled("cancelled")

    def track(self, key: str) -> str:
        """Note an artifact key this attempt wrote; it is deleted unless the job succeeds."""
        self._written.append(key)
        return key

    def new_folder(self, name: str) -> str:
        """A fresh store folder of this attempt (under ``root``) for one trial's or model's files."""
        self._folders += 1
        return f"{self.root}/{name}-{self._folders}"

    def discard_written(self) -> None:
        for key in reversed(self._written):
            self.store.delete(key)
            self.store.delete_prefix(key)  # a trial's whole folder is tracked by its prefix
        self.store.delete_prefix(self.root)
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
        try:
            made = job_engine.create_child(self.job_id, self.token, kind, params, self.user_id, key)
        except job_engine.AttemptLost:
            raise JobCancelled("superseded or cancelled while submitting children") from None
        except IntegrityError:
            if key is None:
                raise
            return None  # a concurrent attempt made this cell between the look and the insert
        if made is None:
            return None
        child_id, token, queue, new = made
        if not new:  # an earlier attempt's cell that no worker took: its message again, then as existing
            send(child_id, token, queue)
            return None
        send(child_id, token, queue)  # the row as committed: no second session to read it back
        return child_id

    def wait_for_children(self) -> None:
        """Release the worker until every child has ended; the job is re-queued in phase "collect"."""
        if not job_engine.mark_waiting(self.job_id, self.token):
            raise JobCancelled("cancelled while submitting children")
        resume_parent_if_done(self.job_id)  # children that already ended would never resume it
        raise Suspend()


# --- the watch on a running attempt ---------------------------------------------------------------

class JobWatch(threading.Thread):
    """One thread beside a running attempt: it writes the attempt's heartbeat every ``beat_s`` (the
    reaper takes a job without one for lost), and every ``poll_s`` looks whether the job was
    cancelled or superseded. Every kind honours cancel within 2 s: a kind that checks
    ``ctx.check_cancel()`` stops by itself (it polls every 0.5 s); one that does not is interrupted
    ``grace_s`` after the request by ``JobCancelled`` raised in the job's thread (between two Python
    bytecodes, so also inside numpy/torch loops, though not inside one long C call)."""

    def __init__(self, job_id: int, token: str, beat_s: float | None = None, grace_s: float = 1.0,
                 poll_s: float = 0.25):
        super().__init__(daemon=True, name=f"job-watch-{job_id}")
        self.job_id, self.token, self.grace_s, self.poll_s = job_id, token, grace_s, poll_s
        self.beat_s = get_settings().job_heartbeat_s if beat_s is None else beat_s
        self.target = threading.get_ident()
        self.stopped = threading.Event()
        self.lock = threading.Lock()
        self.armed = True
        self.fired = False

    def run(self) -> None:
        asked_at = None
        next_beat = time.monotonic() + self.beat_s
        while not self.stopped.wait(self.poll_s):
            now = time.monotonic()
            if now >= next_beat:
                next_beat = now + self.beat_s
                try:
                    job_engine.beat(self.job_id, self.token)
                except Exception:  # a missed beat is tolerated; the reaper allows several
                    log.warning("heartbeat for job %s failed", self.job_id, exc_info=True)
            with self.lock:
                if not self.armed:
                    continue  # the kind has returned: only the heartbeat goes on until the attempt ends
            try:
                if not job_engine.asked_to_stop(self.job_id, self.token):
                    continue
            except Exception:  # the database is busy: look again at the next poll
                continue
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
        """The kind returned or raised: interrupt nothing from now on (a pending interruption is
        withdrawn); the heartbeat goes on until ``stop``."""
        with self.lock:
            self.armed = False
            if self.fired:
                import ctypes

                ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(self.target), None)

    def stop(self) -> None:
        self.disarm()
        self.stopped.set()


# --- the task ----------------------------------------------------------------------------------

def _claim(job_id: int, token: str):
    return job_engine.claim(job_id, token, worker_name())


def _finish(ctx: JobContext, status: str, **values: Any) -> bool:
    """End this attempt with ``status`` if it still holds the job. A success writes the rows the kind
    gave to ``ctx.on_success`` in the same transaction: both land, or neither does."""
    values.setdefault("finished_at", utcnow())
    hooks = ctx._on_success if status == "succeeded" else []
    ctx._on_success = []
    ok, parent_id, result = job_engine.finish(ctx.job_id, ctx.token, status, values, [w for w, _m, _a in hooks])
    if not ok:
        return False
    for _write, message, after in hooks:
        if message:
            ctx.log(message.format(**(result or {})))
        if after is not None:
            try:
                after(result or {})
            except Exception:  # the job has succeeded; what follows it is not part of its outcome
                log.warning("job %s: a follow-up after its success failed", ctx.job_id, exc_info=True)
    if parent_id is not None:
        if status == "failed":
            cancel_siblings(parent_id, ctx.job_id)
        resume_parent_if_done(parent_id)
    return True


cancel_siblings = job_engine.cancel_siblings  # a child failed: its parent will fail, so stop the others
cancel_children = job_engine.cancel_children
children_states = job_engine.children_states  # the children of a parent, in the parent's (grid) order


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
    job_engine.resume_parent_if_done(parent_id, send)


def execute(job_id: int, token: str) -> str:
    """Run one attempt of a job; returns the status it ended with (or "skipped")."""
    job = _claim(job_id, token)
    if job is None:
        log.info("job %s: message for attempt %s is stale or cancelled; skipped", job_id, token[:8])
        return "skipped"
    kind = get_kind(job.kind)
    ctx = JobContext(job_id, token, job.kind, job.submitted_by, phase=job.phase)
    watch = JobWatch(job_id, token)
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
        watch.stop()


_cancel_requested = job_engine.cancel_requested


def _retry_later(ctx: JobContext, job, exc: Exception) -> str:
    """A transient error: queue the job again after a back-off, within its attempt limit."""
    reason = f"transient error: {getattr(exc, 'orig', exc)}"
    if job.attempts >= job.max_attempts:
        _fail(ctx, f"{reason} (on each of {job.attempts} attempts; giving up)", traceback.format_exc(limit=8))
        return "failed"
    delay = backoff_s(job.attempts)
    for _ in range(5):  # the database itself may be what is failing: wait for it a little
        try:
            token = job_engine.requeue_after(ctx.job_id, ctx.token, job.phase, delay,
                                             f"retrying in {delay:.0f} s after a {reason}")
            if token is None:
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
