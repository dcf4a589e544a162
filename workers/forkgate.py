"""No fork while another thread of this process is inside SQLite.

A worker's main process has threads besides the one that forks its pool processes: the broker's
polls (the embedded broker is a SQLite file), the reaper and the node's heartbeat, the
reservation notes. SQLite keeps its own mutexes (per database file, and one for the whole
library); a fork copies them as they are, so a pool process forked while another thread was inside
SQLite starts with a mutex held by a thread it does not have, and hangs for ever at its first
statement on that file — a worker whose pool process was replaced (killed, out of memory) would
then take no more jobs. The threads that use the database here hold ``inside()`` while they do,
and a fork waits (at most ``WAIT_S``) until none does.
"""

from __future__ import annotations

import contextlib
import logging
import os
import threading
import time
from collections import Counter
from collections.abc import Iterator

log = logging.getLogger("gse.worker")

WAIT_S = 10.0


class ForkGate:
    def __init__(self) -> None:
        self._reset()

    def _reset(self) -> None:
        self._cond = threading.Condition()
        self._inside: Counter[int] = Counter()  # thread id → depth
        self._forking = False
        self.waited_s = 0.0  # how long the last fork waited (for tests and logs)

    @contextlib.contextmanager
    def inside(self) -> Iterator[None]:
        me = threading.get_ident()
        with self._cond:
            while self._forking and not self._inside[me]:  # a thread already inside may go deeper
                self._cond.wait()
            self._inside[me] += 1
        try:
            yield
        finally:
            with self._cond:
                self._inside[me] -= 1
                if self._inside[me] <= 0:
                    del self._inside[me]
                self._cond.notify_all()

    def before_fork(self) -> None:
        me = threading.get_ident()
        start = time.monotonic()
        with self._cond:
            self._forking = True
            while any(t != me for t in self._inside):
                left = start + WAIT_S - time.monotonic()
                if left <= 0:
                    log.warning("forking while another thread is inside the database (waited %.0f s)", WAIT_S)
                    break
                self._cond.wait(left)
        self.waited_s = time.monotonic() - start

    def after_fork_in_parent(self) -> None:
        with self._cond:
            self._forking = False
            self._cond.notify_all()

    def after_fork_in_child(self) -> None:
        self._reset()  # the child has one thread, and none of the parent's is inside anything here


gate = ForkGate()
if hasattr(os, "register_at_fork"):
    os.register_at_fork(before=gate.before_fork, after_in_parent=gate.after_fork_in_parent,
                        after_in_child=gate.after_fork_in_child)

inside = gate.inside
