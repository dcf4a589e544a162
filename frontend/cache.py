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
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Callable

from backend.services.dashboard import data_version

__all__ = ["clear", "data_version", "figures", "has", "stats"]

MAX_ENTRIES = 64
_lock = threading.Lock()
_entries: OrderedDict[tuple, list] = OrderedDict()
_building: dict[tuple, threading.Event] = {}
_stats = {"hits": 0, "builds": 0, "waits": 0}


def figures(version: tuple, key: tuple, build: Callable[[], list]) -> list:
    """``build()``'s figures for ``key``, built once per data version (their JSON rendered once too).

    Take ``version`` (:func:`data_version`, ``grid_version``) *before* loading what ``build`` reads: then
    the data a cached entry was built from is never older than the version it is filed under.
    """
    full = (key, version)
    while True:
        with _lock:
            hit = _entries.get(full)
            if hit is not None:
                _entries.move_to_end(full)
                _stats["hits"] += 1
                return hit
            pending = _building.get(full)
            if pending is None:
                mine = _building[full] = threading.Event()
                break
            _stats["waits"] += 1
        pending.wait(120)  # another thread builds it; take its result (or build if it failed)
    try:
        figs = build()
        for f in figs:
            f.json()  # render now, so a later page load only copies the text
        with _lock:
            _entries[full] = figs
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
