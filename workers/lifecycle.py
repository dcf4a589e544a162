"""A worker node's life: register its row, run the reaper (which heartbeats the row), note which job
messages it has reserved (so the reaper can re-send them if the node dies), and restart the node in
place when its pool can no longer take work (``PoolWatch``)."""

from __future__ import annotations

import logging
import os
import queue
import signal
import socket
import sys
import threading
import time

from celery.signals import task_received, worker_init, worker_ready, worker_shutdown

from backend.services import job_engine
from backend.settings import get_settings
from workers import forkgate

log = logging.getLogger("gse.worker")

NODE_ENV = "GSE_WORKER_NODE"
_state: dict = {}


def node_name() -> str:
    return os.environ.get(NODE_ENV) or f"{socket.gethostname()}:{os.getpid()}"


@worker_init.connect
def _on_init(**_kw) -> None:
    # Before the pool forks, so every pool process reports the same node name.
    os.environ.setdefault(NODE_ENV, f"{socket.gethostname()}:{os.getpid()}")


@worker_ready.connect
def _on_ready(sender=None, **_kw) -> None:
    from workers.reaper import ReaperThread

    name = node_name()
    queues = ",".join(sorted(q.name for q in sender.app.amqp.queues.consume_from.values())) if sender else ""
    concurrency = getattr(getattr(sender, "pool", None), "limit", None) or getattr(sender, "concurrency", 1) or 1
    with forkgate.inside():
        job_engine.register_node(name, socket.gethostname(), os.getpid(), queues, int(concurrency))
    after_s = get_settings().worker_wedged_s
    watch = PoolWatch(name, int(concurrency), after_s, pool=getattr(sender, "pool", None)) if after_s > 0 else None
    # the reaper's passes, the node's heartbeat and the pool watch: one thread
    reaper = ReaperThread(node=name, watch=watch)
    reaper.start()
    _state.update(reaper=reaper, name=name)
    log.info("worker node %s registered (queues %s)", name, queues)


@worker_shutdown.connect
def _on_shutdown(**_kw) -> None:
    for key in ("reaper",):
        t = _state.get(key)
        if t is not None:
            t.stopped.set()
    name = _state.get("name")
    if name:
        try:
            with forkgate.inside():
                job_engine.node_stopped(name)
        except Exception:
            log.warning("could not mark worker %s stopped", name, exc_info=True)


class ReservationRecorder(threading.Thread):
    """Writes "this node holds job N's message" off the consumer's path, so a reservation does
    not delay the job's start.

    The note matters only for a message that waits in this node (every pool process busy), so it
    is written ``delay_s`` after the message arrived, and only if the job is still queued then: a
    job that starts at once costs one read here, and no write competes with its claim for the
    database (SQLite has one writer at a time)."""

    def __init__(self, delay_s: float = 0.25):
        super().__init__(daemon=True, name="gse-reservations")
        self.delay_s = delay_s
        self.pending: queue.SimpleQueue = queue.SimpleQueue()

    def run(self) -> None:
        while True:
            job_id, token, received = self.pending.get()
            wait = received + self.delay_s - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            try:
                with forkgate.inside():
                    job_engine.record_reservation(job_id, token, _state.get("name") or node_name())
            except Exception:
                log.warning("could not record the reservation of job %s", job_id, exc_info=True)


@task_received.connect
def _on_received(request=None, **_kw) -> None:
    """The consumer reserved a job message: record (soon) which node holds it."""
    recorder = _state.get("reservations")
    if recorder is None:
        recorder = _state["reservations"] = ReservationRecorder()
        recorder.start()
    try:
        recorder.pending.put((request.args[0], request.args[1], time.monotonic()))
    except (AttributeError, IndexError):
        pass


def _requests(weak) -> list:
    for _ in range(5):  # the consumer's thread changes these sets while this one reads them
        try:
            return list(weak)
        except RuntimeError:
            time.sleep(0.001)
    return []


class PoolWatch:
    """Restarts this worker node in place when its pool has stopped taking work: a job message has
    waited in the node ``after_s`` while a pool process was free for it.

    A healthy pool hands a message to a free process within milliseconds. One that does not is
    wedged, and nothing else would notice: the node's heartbeat goes on, and its jobs wait for
    ever. Seen here: with the embedded broker Celery runs the classic pool, whose idle process
    waits for work holding a lock shared with the others; killed there (kill -9, the kernel out of
    memory), it takes the lock with it and no process of the node can take a job again. The
    restart marks the node stopped, lets the reaper send its waiting jobs again (under new
    attempt tokens), kills its pool processes (the jobs they ran are re-queued by the reaper when
    their heartbeat stops, as for any lost worker) and executes the same command afresh, under
    the same process id and node name."""

    def __init__(self, node: str, limit: int, after_s: float, pool=None, restart=None):
        self.node, self.limit, self.after_s, self.pool = node, max(1, limit), after_s, pool
        self.restart = restart or self._restart_in_place
        self.waiting_since: dict[str, float] = {}  # request id → first seen waiting with a process free

    def check(self, now: float, reserved=None, active=None) -> bool:
        """One look (``reserved``/``active``: the consumer's request sets; Celery's by default).
        Returns whether the node was found wedged (and the restart called)."""
        if reserved is None or active is None:
            from celery.worker import state

            reserved, active = state.reserved_requests, state.active_requests
        busy = _requests(active)
        waiting = [r for r in _requests(reserved) if r not in busy]
        if not waiting or len(busy) >= self.limit:
            self.waiting_since.clear()
            return False
        ids = {getattr(r, "id", id(r)) for r in waiting}
        self.waiting_since = {k: t for k, t in self.waiting_since.items() if k in ids}
        for k in ids:
            self.waiting_since.setdefault(k, now)
        oldest = min(self.waiting_since.values())
        if now - oldest < self.after_s:
            return False
        self.restart(f"{len(waiting)} job message(s) waited {now - oldest:.0f} s with {self.limit - len(busy)} of "
                     f"{self.limit} pool process(es) free")
        return True

    __call__ = check

    def _pool_pids(self) -> list[int]:
        try:
            return [p.pid for p in self.pool._pool._pool if p.pid]
        except AttributeError:
            return []

    def _restart_in_place(self, reason: str) -> None:
        from workers.reaper import reap_once

        log.error("worker node %s: its pool takes no work (%s); restarting in place", self.node, reason)
        try:
            with forkgate.inside():
                job_engine.node_stopped(self.node)
                reap_once()  # its waiting jobs are reserved by a stopped node now: sent again
        except Exception:  # the reaper of another node or the API does it later
            log.warning("could not hand back the waiting jobs of %s", self.node, exc_info=True)
        for pid in self._pool_pids():
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        for h in logging.getLogger().handlers:
            h.flush()
        sys.stdout.flush()
        sys.stderr.flush()
        os.execv(sys.executable, [sys.executable, *sys.orig_argv[1:]])
