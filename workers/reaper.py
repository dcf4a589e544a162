"""The reaper: finds jobs whose worker is gone and re-queues them (within their retry limit)
or fails them with a reason. Every live worker and the API process run one; they may run
at once, since every change is conditional on the attempt token it read.

What it looks for, each pass:

* a running job whose heartbeat is older than ``job_stale_after_s`` (its worker died or hung):
  re-queued while ``attempts < max_attempts``, else failed; cancelled if cancel was asked;
* a queued job whose message a dead worker had reserved (the SQLite transport never
  re-delivers such a message; Redis would, but only after its visibility timeout): re-sent;
* a queued job whose back-off has passed but whose message never came (sent with a countdown
  a dead worker held): re-sent;
* a waiting parent whose children all ended without resuming it: resumed.
"""

from __future__ import annotations

import datetime as dt
import logging
import threading
import uuid

from sqlalchemy import and_, func, or_, select, update

from backend.db.models import TERMINAL, Job, JobLog, WorkerNode, utcnow
from backend.db.session import session_scope
from backend.settings import get_settings

log = logging.getLogger("gse.reaper")


def _log_line(db, job_id: int, line: str) -> None:
    job = db.execute(select(Job).where(Job.id == job_id).with_for_update()).scalar_one()
    job.log_lines += 1
    db.add(JobLog(job_id=job_id, seq=job.log_lines, line=line))


def reap_once(now: dt.datetime | None = None) -> dict[str, int]:
    from workers.runner import resume_parent_if_done, send

    s = get_settings()
    now = now or utcnow()
    stale = now - dt.timedelta(seconds=s.job_stale_after_s)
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
                # a parent re-queued to collect keeps that phase: its children have ended, and running
                # its first phase again would submit them a second time
                res = db.execute(base.values(status="queued", attempt_token=token, enqueued_at=now,
                                             phase="collect" if row.phase == "collect" else "",
                                             reserved_by=None, heartbeat_at=None, worker="",
                                             progress_message=f"re-queued: worker {row.worker or '?'} was lost"))
                key = "requeued"
            else:
                res = db.execute(base.values(
                    status="failed", finished_at=now, phase="",
                    error_reason=(f"the worker running it stopped (no heartbeat for {s.job_stale_after_s:g} s) "
                                  f"on each of {row.attempts} attempts; giving up"),
                    progress_message="failed: worker lost"))
                key = "failed"
            if res.rowcount == 1:
                counts[key] += 1
                _log_line(db, row.id, f"reaper: worker {row.worker or '?'} lost the job; {key}")
                if key == "requeued":
                    to_send.append((row.id, token, row.queue))
        if key != "requeued" and res.rowcount == 1:
            _resume_parent_of(row.id)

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
        ready = []
        for pid in waiting:
            n_open = db.scalar(select(func.count()).select_from(Job).where(
                Job.parent_id == pid, Job.status.not_in(TERMINAL)))
            if not n_open:
                ready.append(pid)
    for pid in ready:
        resume_parent_if_done(pid)
        counts["resumed"] += 1

    for job_id, token, queue in to_send:
        try:
            send(job_id, token, queue)
        except Exception:  # the broker is down: the next pass tries again (the job stays queued)
            log.warning("reaper could not send job %s", job_id, exc_info=True)
            with session_scope() as db:
                db.execute(update(Job).where(Job.id == job_id, Job.attempt_token == token)
                           .values(not_before=now))
    if any(counts.values()):
        log.info("reaper: %s", counts)
    return counts


def _resume_parent_of(job_id: int) -> None:
    from workers.runner import resume_parent_if_done

    with session_scope() as db:
        parent_id = db.scalar(select(Job.parent_id).where(Job.id == job_id))
    if parent_id is not None:
        resume_parent_if_done(parent_id)


class ReaperThread(threading.Thread):
    def __init__(self, interval_s: float | None = None):
        super().__init__(daemon=True, name="gse-reaper")
        self.interval_s = interval_s or get_settings().reaper_interval_s
        self.stopped = threading.Event()

    def run(self) -> None:
        while not self.stopped.wait(self.interval_s):
            try:
                reap_once()
            except Exception:  # the database may be down; try again next time
                log.warning("reaper pass failed", exc_info=True)

    def stop(self) -> None:
        self.stopped.set()
