"""Builds the expensive pages' figures ahead of their first visit: whenever the lab's data version
changes (a run stored, a study or an analysis ended, a subject or prosthesis edited), the comparison
page's default views (every hip prosthesis, all speeds, each controller) and the newest studies' pages
are looked up in ``frontend.cache`` through the same functions the pages use (so their keys match) and
built where they are missing: a new run or study builds them; an analysis or any other job's end only
costs the look-up. It builds when the data has settled (see ``PageWarmer``), not on every run a study
stores.

One daemon thread in the web process, at a lower CPU priority (nice +10 on Linux) than the threads
that answer requests; `gse serve` starts it (``GSE_PAGE_WARM_INTERVAL_S``, 0: off).
"""

from __future__ import annotations

import logging
import os
import threading
import time

log = logging.getLogger("gse.warm")

NEWEST_STUDIES = 3


def warm_once(db) -> int:
    """Build what is not yet built for the current data version; returns the number of views visited."""
    from backend.services.dashboard import newest_studies
    from frontend import cache, pages

    with cache.inline():  # build here: never answered with a view's earlier figures
        return _warm(db, newest_studies, pages)


def _warm(db, newest_studies, pages) -> int:
    n = 0
    for controller in ("ann", "position"):
        pages.compare_figures(db, [], None, "", controller)
        n += 1
    for job in newest_studies(db, NEWEST_STUDIES):
        pages.study_context(db, job)
        n += 1
    return n


class PageWarmer(threading.Thread):
    """Builds once the data has settled: a new data version is built when it is still the version at
    the next look (nothing changed for one interval), or at the latest ``max_wait_s`` after the first
    unbuilt change. A running study changes the version with every run it stores (several a second);
    rebuilding the comparison each time would take the web process's time (the GIL) from the requests
    and a core from the workers for views nobody is looking at yet."""

    def __init__(self, interval_s: float = 3.0, max_wait_s: float = 30.0):
        super().__init__(name="page-warmer", daemon=True)
        self.interval_s, self.max_wait_s = interval_s, max_wait_s
        self._stop_event = threading.Event()
        self.last_version: tuple | None = None
        self._seen: tuple | None = None  # the unbuilt version of the previous look
        self._changed_at: float | None = None  # when the built version was first left behind
        self.rounds = 0

    def due(self, version: tuple, now: float) -> bool:
        """Whether to build ``version`` now (and remember what was seen for the next look)."""
        if version == self.last_version:
            self._seen, self._changed_at = None, None
            return False
        if self._changed_at is None:
            self._changed_at = now
        settled = version == self._seen
        self._seen = version
        return settled or now - self._changed_at >= self.max_wait_s

    def run(self) -> None:
        try:
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 10)  # this thread only (Linux)
        except (AttributeError, OSError):
            pass
        from backend.services.common import session_scope
        from backend.services.dashboard import data_version

        while not self._stop_event.is_set():
            built = None
            try:
                with session_scope() as db:
                    version = data_version(db)
                    if self.due(version, time.monotonic()):
                        built = version
                        t0 = time.monotonic()
                        n = warm_once(db)
                        log.info("built the figures of %d dashboard views in %.1f s", n, time.monotonic() - t0)
                        self.rounds += 1
            except Exception:  # a page that cannot be built now is built by its visit, not tried again here
                log.exception("warming the dashboard's pages failed")
            if built is not None:
                self.last_version, self._seen, self._changed_at = built, None, None  # until the data changes again
            self._stop_event.wait(self.interval_s)

    def stop(self) -> None:
        self._stop_event.set()
