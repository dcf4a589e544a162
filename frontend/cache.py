"""Built figures kept between page loads, for as long as what they show is unchanged.

Building the Plotly figures of a study or a comparison is most of those pages' time (plotly
validates every property), and the runs they show never change once stored. A figure set is kept
under its page's key and a *data version* (``backend.services.dashboard.data_version``: trials, ended
jobs, subjects' body masses, prosthesis names): a new trial, a finished analysis (or any job's end) or an edited subject or prosthesis makes
a new version, so the figures are built again from the new data.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Callable

from backend.services.dashboard import data_version

__all__ = ["clear", "data_version", "figures"]

MAX_ENTRIES = 64
_lock = threading.Lock()
_entries: OrderedDict[tuple, list] = OrderedDict()


def figures(version: tuple, key: tuple, build: Callable[[], list]) -> list:
    """``build()``'s figures for ``key``, built once per data version (their JSON rendered once too).

    Take ``version`` with :func:`data_version` *before* loading what ``build`` reads: then the data a
    cached entry was built from is never older than the version it is filed under.
    """
    full = (key, version)
    with _lock:
        hit = _entries.get(full)
        if hit is not None:
            _entries.move_to_end(full)
            return hit
    figs = build()
    for f in figs:
        f.json()  # render now, so a later page load only copies the text
    with _lock:
        _entries[full] = figs
        while len(_entries) > MAX_ENTRIES:
            _entries.popitem(last=False)
    return figs


def clear() -> None:
    with _lock:
        _entries.clear()
