"""Built figures kept between page loads, for as long as what they show is unchanged.

Building the Plotly figures of a study or a comparison is most of those pages' time (plotly
validates every property), and the runs they show never change once stored. A figure set is kept
under its page's key and a *data version* (trials, ended jobs, subjects' body masses, prosthesis
names): a new trial, a finished analysis (or any job's end) or an edited subject or prosthesis makes
a new version, so the figures are built again from the new data.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Callable

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.db.models import TERMINAL, Job, Prosthesis, Subject, Trial

MAX_ENTRIES = 64
_lock = threading.Lock()
_entries: OrderedDict[tuple, list] = OrderedDict()


def data_version(db: Session) -> tuple:
    """A cheap fingerprint of everything the dashboard's derived curves depend on."""
    trials = db.execute(select(func.count(Trial.id), func.max(Trial.id), func.sum(Trial.analysis_job_id))).one()
    # every analysis (and anything else that stores results) ends as a job; the trial's JSON
    # columns are not compared here
    ended = db.execute(select(func.count(Job.id), func.max(Job.finished_at))
                       .where(Job.status.in_(TERMINAL))).one()
    subjects = tuple(db.execute(select(Subject.id, Subject.mass_kg, Subject.group).order_by(Subject.id)).all())
    names = tuple(db.execute(select(Prosthesis.slug, Prosthesis.name).order_by(Prosthesis.id)).all())
    return tuple(trials), tuple(ended), hash(subjects), hash(names)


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
