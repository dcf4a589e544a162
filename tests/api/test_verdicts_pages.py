"""Verdicts on the pages and the comparison's figure cache, through the real app on a real database:
a simulated run with 26 % stance and 6.5 N/kg GRF peaks is called implausible on its page and in its
report (naming both, and compared with the same capture's other run); the comparison page's figures show a run stored after
the first visit (the cache is keyed on the data version a new run changes); the page warmer builds the
comparison's figures ahead of the first visit through the pages' own keys."""

from __future__ import annotations

import json
import re

import pytest
from sqlalchemy import select

from backend.db.session import session_scope
from tests.api.test_dashboard_pages import _capture, _log_in


@pytest.fixture
def lab_any(sqlite_lab):
    return sqlite_lab


def _run(db, capture, rec, subject, slug: str, *, stance: float, grf: float, rmse_m: float, controller="ann"):
    """A stored simulated run of ``slug`` replaying ``capture``, with the summary its result holds."""
    from backend.db.models import Prosthesis
    from backend.services.trials import create_trial
    from backend.storage import get_store

    pros = db.scalar(select(Prosthesis).where(Prosthesis.slug == slug))
    summary = {"stance_percent": stance, "grf": {"peak_n_per_kg": grf, "peak_n": grf * subject.mass_kg},
               "tracking": {"position_rmse_m": {"x": rmse_m, "y": rmse_m, "z": rmse_m},
                            "velocity_rmse_mps": {"x": 0.01, "y": 0.01, "z": 0.01}},
               "interface": {"mean": {"fx_n": 5.0, "fy_n": 3.0, "fz_n": 50.0, "tx_nm": 0.3, "ty_nm": 2.0, "tz_nm": 1.0},
                             "sd": {"fx_n": 1.0, "fy_n": 1.0, "fz_n": 5.0, "tx_nm": 0.1, "ty_nm": 0.5, "tz_nm": 0.2}}}
    meta = {"summary": summary, "capture_trial_id": capture.id,
            "reference": {"name": "GAITRite Normals", "stance_percent": [51.5, 76.8]}}
    t = create_trial(db, get_store(), subject_id=subject.id, recording=rec, source="simulated", speed_mps=1.0,
                     prosthesis=pros, controller=controller, extra_meta=meta)
    db.flush()
    return t.id


def _verdict(html: str) -> tuple[str, str]:
    m = re.search(r'<section class="verdict-box (\w+)" id="verdict".*?</section>', html, re.S)
    assert m, "the page has no verdict"
    return m.group(1), re.sub(r"<[^>]+>", " ", m.group(0))


def test_a_run_with_26_percent_stance_and_low_grf_is_called_implausible_on_its_page(client, users):
    with session_scope() as db:
        capture, rec, subject = _capture(db)
        bad = _run(db, capture, rec, subject, "otto-7e7", stance=26.0, grf=6.5, rmse_m=0.0009)
        _run(db, capture, rec, subject, "helix-3d", stance=61.0, grf=11.0, rmse_m=0.0004)
        capture_id = capture.id
    _log_in(client)
    page = client.get(f"/trials/{bad}")
    assert page.status_code == 200, page.text[:500]
    level, text = _verdict(page.text)
    assert level == "bad"
    assert "Not plausible as walking" in text and "stance 26 %" in text and "6.5 N/kg" in text, text
    assert "1 other run" in text and "stance 61 %" in text, text  # the same capture's other run
    assert "number 2 of 2 (smallest: Helix3D, ANN control, 0.40 mm)" in text, text
    report = client.get(f"/trials/{bad}/report.html")  # the downloadable report says the same
    assert report.status_code == 200
    assert _verdict(report.text) == (level, text)
    level, text = _verdict(client.get(f"/trials/{capture_id}").text)  # the capture, not analysed
    assert level == "unknown" and "not been analysed" in text


def test_the_comparison_shows_a_run_stored_after_the_first_visit(client, users):
    from frontend import cache

    cache.clear()
    with session_scope() as db:
        capture, rec, subject = _capture(db)
        _run(db, capture, rec, subject, "otto-7e7", stance=55.0, grf=10.5, rmse_m=0.0009)
        ids = (capture, rec, subject)
        capture_id, subject_id = capture.id, subject.id
    _log_in(client)

    def interface_figure(html):
        m = re.search(r'data-figure="grid-interface">(.*?)</script>', html, re.S)
        assert m, "no interface figure"
        return json.dumps(json.loads(m.group(1)))

    first = interface_figure(client.get("/prostheses/compare").text)
    assert "Otto 7E7" in first and "Helix3D" not in first
    assert "Helix3D" not in interface_figure(client.get("/prostheses/compare").text)  # the cached figures

    with session_scope() as db:
        from backend.db.models import Subject, Trial

        capture, subject = db.get(Trial, capture_id), db.get(Subject, subject_id)
        _run(db, capture, ids[1], subject, "helix-3d", stance=60.0, grf=11.0, rmse_m=0.0004)
    # a new run: answered at once with the figures of the earlier runs, said so, while they are rebuilt
    page = client.get("/prostheses/compare").text
    assert 'data-figures="stale"' in page and "Helix3D" not in interface_figure(page)
    assert "Helix3D" in page  # the tables are read fresh
    from frontend import cache

    assert cache.settle(60)
    page = client.get("/prostheses/compare").text
    after = interface_figure(page)
    assert "Helix3D" in after and "Otto 7E7" in after and 'data-figures="stale"' not in page


def test_the_warmer_builds_the_comparison_before_its_first_visit(client, users):
    from frontend import cache
    from frontend.warm import warm_once

    cache.clear()
    with session_scope() as db:
        capture, rec, subject = _capture(db)
        _run(db, capture, rec, subject, "otto-7e7", stance=55.0, grf=10.5, rmse_m=0.0009)
        _run(db, capture, rec, subject, "otto-7e7", stance=55.0, grf=10.5, rmse_m=0.002, controller="position")
    with session_scope() as db:
        assert warm_once(db) == 2  # the comparison under each controller (no study yet)
    built = cache.stats()["builds"]
    _log_in(client)
    for controller in ("ann", "position"):
        page = client.get(f"/prostheses/compare?controller={controller}")
        assert page.status_code == 200 and 'data-figure="grid-interface"' in page.text
    assert cache.stats()["builds"] == built  # both visits found their figures built


def test_the_comparison_is_built_again_for_a_renamed_prosthesis_but_not_for_an_unrelated_capture(client, users):
    from backend.db.models import Prosthesis
    from frontend import cache

    cache.clear()
    with session_scope() as db:
        capture, rec, subject = _capture(db)
        _run(db, capture, rec, subject, "otto-7e7", stance=55.0, grf=10.5, rmse_m=0.0009)
    _log_in(client)
    assert 'data-figure="grid-interface"' in client.get("/prostheses/compare").text
    built = cache.stats()["builds"]
    with session_scope() as db:
        _capture(db, seed=5)  # another capture: the lab's data changed, the comparison's runs did not
    client.get("/prostheses/compare")
    assert cache.stats()["builds"] == built
    with session_scope() as db:
        db.scalar(select(Prosthesis).where(Prosthesis.slug == "otto-7e7")).name = "Otto 7E7 Mark II"
    page = client.get("/prostheses/compare").text
    assert cache.stats()["builds"] == built + 1
    m = re.search(r'data-figure="grid-interface">(.*?)</script>', page, re.S)
    assert "Otto 7E7 Mark II" in json.dumps(json.loads(m.group(1)))


def test_the_warmer_builds_once_the_data_has_settled_or_after_its_longest_wait():
    from frontend.warm import PageWarmer

    w = PageWarmer(interval_s=3.0, max_wait_s=30.0)
    assert w.due(("v1",), 0.0) is False  # a first change: look again once before building
    assert w.due(("v1",), 3.0) is True  # unchanged for an interval: settled
    w.last_version, w._seen, w._changed_at = ("v1",), None, None  # what run() does after a build
    assert w.due(("v1",), 6.0) is False  # built: nothing to do
    # a study storing runs: the version moves at every look, built only after the longest wait
    built_at = [t for t in range(9, 60, 3) if w.due((f"run {t}",), float(t))]
    assert built_at and built_at[0] - 9 >= 30 and built_at[0] - 9 < 33


def test_the_figures_remembered_per_view_are_bounded():
    from frontend import cache

    cache.clear()
    for i in range(cache.MAX_ENTRIES + 20):  # views named by URL filters: as many as a visitor types
        cache.figures(("v",), ("k", i), lambda: [], view=("compare", str(i)))
    assert len(cache._latest) == cache.MAX_ENTRIES and ("compare", "0") not in cache._latest
    cache.clear()
