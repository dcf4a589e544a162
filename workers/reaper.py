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
from collections.abc import Callable

from backend.services import job_engine
from backend.settings import get_settings
from workers import forkgate

log = logging.getLogger("gse.reaper")


def reap_once(now: dt.datetime | None = None) -> dict[str, int]:
    from backend.storage import get_store
    from workers.runner import attempt_root, send

    def discard(job_id: int, token: str) -> None:
        get_store().delete_prefix(attempt_root(job_id, token))

    counts = job_engine.reap(now or job_engine.utcnow(), get_settings().job_stale_after_s, send, log.warning, discard)
    if any(counts.values()):
        log.info("reaper: %s", counts)
    return counts


class ReaperThread(threading.Thread):
    """The reaper's passes, every ``interval_s``; in a worker node it also writes the node's heartbeat
    (``node``: its name) every ``job_heartbeat_s``, so a node has one housekeeping thread."""

    def __init__(self, interval_s: float | None = None, node: str | None = None,
                 watch: Callable[[float], None] | None = None):
        super().__init__(daemon=True, name="gse-reaper")
        s = get_settings()
        self.interval_s = interval_s or s.reaper_interval_s
        self.node, self.beat_s = node, s.job_heartbeat_s
        self.watch = watch  # called each step with the monotonic time (a node's pool watch)
        self.stopped = threading.Event()

    def run(self) -> None:
        import time

        next_reap = next_beat = time.monotonic()
        step = min(self.interval_s, self.beat_s) if self.node else self.interval_s
        while not self.stopped.wait(step):
            now = time.monotonic()
            if self.node and now >= next_beat:
                next_beat = now + self.beat_s
                try:
                    with forkgate.inside():
                        job_engine.node_seen(self.node)
                except Exception:  # a missed beat is tolerated; the reaper allows several
                    log.warning("node heartbeat failed", exc_info=True)
            if now >= next_reap:
                next_reap = now + self.interval_s
                try:
                    with forkgate.inside():
                        reap_once()
                except Exception:  # the database may be down; try again next time
                    log.warning("reaper pass failed", exc_info=True)
            if self.watch is not None:
                try:
                    self.watch(now)
                except Exception:
                    log.warning("pool watch failed", exc_info=True)

    def stop(self) -> None:
        self.stopped.set()
