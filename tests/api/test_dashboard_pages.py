"""The dashboard renders page documents from the services: a trial's page draws the cycle curves its
analysis stored (under the trial's store prefix) without computing them again, and the subject pages
read their trials in a fixed number of queries however many trials (and subjects) there are."""

from __future__ import annotations

import json
import re

import pytest
from sqlalchemy import event, select
from sqlalchemy.engine import Engine

from backend.db.session import session_scope


@pytest.fixture
def lab_any(sqlite_lab):
    return sqlite_lab


def _log_in(client, role="viewer"):
    token = re.search(r'name="login_csrf" value="([^"]+)"', client.get("/login").text).group(1)
    r = client.post("/login", data={"email": f"{role}@test.lab", "password": f"{role}-password", "next": "/",
                                    "login_csrf": token}, follow_redirects=False)
    assert r.status_code == 303, r.text


def _capture(db, code="H1", seconds=8.0, seed=3, analysis_job_id=None):
    """A stored capture of a synthetic walk (streams in the store), not yet analysed."""
    from backend.db.models import Subject
    from backend.services.trials import create_trial
    from backend.storage import get_store
    from gse.synth import demo_subject, synth_walk

    rec = synth_walk(demo_subject(code), 1.0, seconds, seed=seed, emg=False)
    subject = db.scalar(select(Subject).where(Subject.code == code))
    t = create_trial(db, get_store(), subject_id=subject.id, recording=rec, source="capture", speed_mps=1.0)
    t.analysis_job_id = analysis_job_id
    return t, rec, subject


def _figure(html: str, fig_id: str) -> dict:
    for m in re.finditer(r"<script[^>]*>(\{\"data\":.*?)</script>", html, re.S):
        doc = json.loads(m.group(1))
        if fig_id in html[max(0, m.start() - 3000):m.start()]:
            return doc
    raise AssertionError(f"no figure {fig_id}")


def test_the_trial_page_draws_the_stored_cycle_curves_and_does_not_compute_them(client, users, monkeypatch):
    import gse.gait
    from backend.storage import get_store
    from gse.gait import analyze

    with session_scope() as db:
        t, rec, subject = _capture(db)
        result = analyze(rec, subject_mass_kg=subject.mass_kg)
        doc = result.to_dict()
        bands = {q: {side: b.to_dict() for side, b in sides.items()} for q, sides in result.cycles.items()}
        # what the analysis stored, marked so that a recomputed curve could not equal it
        stored = {q: {side: {**b, "mean": [None if v is None else v + 100.0 for v in b["mean"]]}
                      for side, b in sides.items()} for q, sides in bands.items()}
        get_store().put_bytes(f"{t.store_prefix}/cycles.json", json.dumps(stored).encode())
        t.analysis = doc
        trial_id, mass = t.id, subject.mass_kg
    assert "grf_vertical" in stored and {"left", "right"} <= set(stored["grf_vertical"])

    computed = []
    real = gse.gait.cycle_band
    monkeypatch.setattr(gse.gait, "cycle_band", lambda rec, ev, q, side: computed.append((q, side)) or real(rec, ev, q, side))
    _log_in(client)
    page = client.get(f"/trials/{trial_id}")
    assert page.status_code == 200, page.text[:500]
    assert not [c for c in computed if c[0] in stored and c[1] in stored[c[0]]], computed
    grf = _figure(page.text, "gait-grf")
    for side in ("left", "right"):
        trace = next(d for d in grf["data"] if d["name"].startswith(f"{side} side") and not d["name"].endswith("SD")
                     and d.get("xaxis") == "x3")  # the vertical component's panel
        want = [None if v is None else v / mass for v in stored["grf_vertical"][side]["mean"]]
        assert trace["y"] == pytest.approx(want, rel=1e-4), side  # figures carry 5 significant digits


def test_the_subject_pages_read_their_trials_in_a_fixed_number_of_queries(client, users):
    from backend.db.models import Subject

    statements: list[str] = []

    def count(_conn, _cursor, statement, *_a):
        statements.append(statement)

    _log_in(client)
    with session_scope() as db:
        sid = db.scalar(select(Subject.id).where(Subject.code == "H1"))
    queries = []
    for added in (1, 3):  # one analysed capture, then four (and three more subjects)
        with session_scope() as db:
            if queries:
                db.add_all([Subject(code=f"X{i}", group="able-bodied", mass_kg=70.0) for i in range(3)])
            for i in range(added):
                seed = len(queries) * 10 + i
                t, _rec, _s = _capture(db, seconds=4.0, seed=seed, analysis_job_id=10_000 + seed)
                t.analysis = {"symmetry": [{"parameter": "hip_angle", "si_percent_mean": 5.0 + i,
                                            "si_percent_abs_mean": 5.0 + i}]}
        event.listen(Engine, "before_cursor_execute", count)
        try:
            statements.clear()
            assert client.get(f"/subjects/{sid}").status_code == 200
            one = len(statements)
            statements.clear()
            assert client.get("/subjects").status_code == 200
            queries.append((one, len(statements)))
        finally:
            event.remove(Engine, "before_cursor_execute", count)
    assert queries[0] == queries[1], queries
