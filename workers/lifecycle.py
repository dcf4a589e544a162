"""A worker node's life: register its row, run the reaper (which heartbeats the row), and note which job
messages it has reserved (so the reaper can re-send them if the node dies)."""

from __future__ import annotations

import logging
import os
import queue
import socket
import threading
import time

from celery.signals import task_received, worker_init, worker_ready, worker_shutdown

from backend.services import job_engine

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
    job_engine.register_node(name, socket.gethostname(), os.getpid(), queues, int(concurrency))
    reaper = ReaperThread(node=name)  # the reaper's passes and the node's heartbeat, one thread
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
