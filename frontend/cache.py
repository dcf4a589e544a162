"""Built figures kept between page loads, for as long as what they show is unchanged.

Building the Plotly figures of a study or a comparison is most of those pages' time (plotly
validates every property; the curves are read from the artifact store). A figure set is kept under its
page's key and a *version* of what else it depends on: a trial's page under
``backend.services.dashboard.data_version`` (trials, ended jobs, subjects' body masses, prosthesis
names); a grid of runs (the comparison, a study) under its runs' trials and their analyses (the key)
and ``grid_version`` (subjects' body size and side, prosthesis names, the lab's references). A new run
changes the comparison's key, an edited subject or prosthesis the version, so the figures are built
again from the new data; a finished analysis of a capture leaves a grid's figures as they are.
``frontend.warm`` builds the comparison's and the newest studies' figures as soon as the lab's data
changes, so a clinician's first visit after a study finds them built.

One build per key at a time: a page asking for figures another thread is building waits for that
build instead of doing the same work again (the warmer and a first visit, or two visitors).

While the lab computes, a grid's runs change every few seconds (each run a study stores), and under
load a grid's build takes seconds. A page that names its *view* (the comparison under its filters, a
study) and a ``rebuild`` is then answered at once with the view's figures of its previous runs, marked
``stale``, while one background thread builds the new ones (``rebuild`` opens its own session; at most
one rebuild of a view per ``max(MIN_REBUILD_S, 4 × its last build time)``, a rebuild due sooner
waits for its turn); the page says so. Only new runs are answered that way: when the version changes (a renamed prosthesis,
an edited subject) the page waits for figures built from the edit.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Callable

from backend.services.dashboard import data_version

__all__ = ["Figures", "clear", "data_version", "figures", "has", "inline", "settle", "stats"]

MAX_ENTRIES = 64
_lock = threading.Lock()
_entries: OrderedDict[tuple, list] = OrderedDict()
_building: dict[tuple, threading.Event] = {}
_stats = {"hits": 0, "builds": 0, "waits": 0, "stale": 0}
# view -> (key, version, figures) last built; as bounded as the entries (a view's filters come from the URL)
_latest: OrderedDict[tuple, tuple[tuple, tuple, "Figures"]] = OrderedDict()
_refreshing: dict[tuple, threading.Thread] = {}
_local = threading.local()  # .inline: build here, never answer stale (the rebuild thread, the warmer)


MIN_REBUILD_S = 5.0


class Figures(list):
    """A page's figures; ``stale`` when they are the view's previous runs' (newer ones are being built)."""
    stale = False
    built_at: float = 0.0
    build_s: float = 0.0

    @property
    def built_clock(self) -> str:
        import datetime as dt

        return dt.datetime.fromtimestamp(self.built_at, dt.timezone.utc).strftime("%H:%M:%S UTC")


def inline():
    """``with cache.inline():`` figures asked for in this thread are built here, never answered stale."""
    return _Inline()


class _Inline:
    def __enter__(self):
        self.before = getattr(_local, "inline", False)
        _local.inline = True

    def __exit__(self, *exc):
        _local.inline = self.before


def _refresh(view: tuple, rebuild: Callable[[], object], delay_s: float = 0.0) -> None:
    try:
        if delay_s > 0:
            import time

            time.sleep(delay_s)  # the view was built moments ago: the runs that arrive meanwhile join this build
        with inline():
            rebuild()
    except Exception:  # the next visit builds (or shows) what it can; nothing is left half-cached
        import logging

        logging.getLogger("gse.cache").exception("rebuilding the figures of %s failed", view[:1])
    finally:
        with _lock:
            _refreshing.pop(view, None)


def settle(timeout: float = 60.0) -> bool:
    """Wait until no background rebuild is running (tests, shutdown); whether none is left."""
    import time

    end = time.monotonic() + timeout
    while True:
        with _lock:
            threads = list(_refreshing.values())
        if not threads:
            return True
        for t in threads:
            t.join(max(0.0, end - time.monotonic()))
        if time.monotonic() >= end:
            with _lock:
                return not _refreshing


def _remember(view: tuple, key: tuple, version: tuple, figs: "Figures") -> None:
    """Under ``_lock``: the view's newest figures, the least recently used views dropped past MAX_ENTRIES."""
    _latest[view] = (key, version, figs)
    _latest.move_to_end(view)
    while len(_latest) > MAX_ENTRIES:
        _latest.popitem(last=False)


def figures(version: tuple, key: tuple, build: Callable[[], list], *, view: tuple | None = None,
            rebuild: Callable[[], object] | None = None) -> Figures:
    """``build()``'s figures for ``key``, built once per data version (their JSON rendered once too).

    Take ``version`` (:func:`data_version`, ``grid_version``) *before* loading what ``build`` reads: then
    the data a cached entry was built from is never older than the version it is filed under.
    With ``view`` and ``rebuild``: when the view has figures of other runs under this same version,
    those are answered (``stale``) and ``rebuild()`` runs once in the background to build these.
    """
    full = (key, version)
    if view is not None and rebuild is not None and not getattr(_local, "inline", False):
        with _lock:
            hit = _entries.get(full)
            last = _latest.get(view)
            if hit is None and last is not None and last[1] == version and last[0] != key:
                import time

                # at most one rebuild of a view per max(MIN_REBUILD_S, 4 × its last build): while runs
                # keep arriving the web process spends at most about a fifth of its time on them
                spacing = max(MIN_REBUILD_S, 4.0 * last[2].build_s)
                if view not in _refreshing:
                    delay = max(0.0, last[2].built_at + spacing - time.time())
                    t = threading.Thread(target=_refresh, args=(view, rebuild, delay), daemon=True,
                                         name="figure-rebuild")
                    _refreshing[view] = t
                    t.start()
                _stats["stale"] += 1
                out = Figures(last[2])
                out.stale, out.built_at, out.build_s = True, last[2].built_at, last[2].build_s
                return out
    while True:
        with _lock:
            hit = _entries.get(full)
            if hit is not None:
                _entries.move_to_end(full)
                _stats["hits"] += 1
                if view is not None:
                    _remember(view, key, version, hit)
                return hit
            pending = _building.get(full)
            if pending is None:
                mine = _building[full] = threading.Event()
                break
            _stats["waits"] += 1
        pending.wait(120)  # another thread builds it; take its result (or build if it failed)
    try:
        import time

        t0 = time.time()
        figs = Figures(build())
        for f in figs:
            f.json()  # render now, so a later page load only copies the text
        figs.built_at = time.time()
        figs.build_s = figs.built_at - t0
        with _lock:
            _entries[full] = figs
            if view is not None:
                _remember(view, key, version, figs)
            _stats["builds"] += 1
            while len(_entries) > MAX_ENTRIES:
                _entries.popitem(last=False)
        return figs
    finally:
        with _lock:
            _building.pop(full, None)
        mine.set()


def has(version: tuple, key: tuple) -> bool:
    with _lock:
        return (key, version) in _entries


def stats() -> dict[str, int]:
    with _lock:
        return {**_stats, "entries": len(_entries)}


def clear() -> None:
    with _lock:
        _entries.clear()
        _latest.clear()
