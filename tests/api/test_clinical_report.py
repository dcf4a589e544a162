"""The clinical gait report, on the trial page and in the downloaded report, for a real Vicon Plug-in Gait
capture (BTKData's btk_PiG_Motion-FlatFoot-Full.c3d, not made here) and a simulated run: pelvis, hip, knee
and ankle angles in three planes against the named published band with each side's toe-off line, the
three GRF components, no moment panel where the trial has no moments, the spatiotemporal table against
published ranges, and a report under 2 MB."""

from __future__ import annotations

import html as htmllib
import json
import re
from pathlib import Path

import pytest
from sqlalchemy import select

from backend.db.session import session_scope
from tests.conftest import need, upload_capture, wait_job

PIG = Path(__file__).resolve().parents[3] / "shared" / "data" / "c3d" / "btk_PiG_Motion-FlatFoot-Full.c3d"
if not PIG.exists():
    PIG = Path("/work/shared/data/c3d/btk_PiG_Motion-FlatFoot-Full.c3d")
MAX_REPORT_BYTES = 2_000_000

from tests.api.test_dashboard_pages import _log_in  # noqa: E402


@pytest.fixture
def lab_any(sqlite_lab):
    return sqlite_lab




def _figures(html: str) -> dict[str, dict]:
    out = {}
    for m in re.finditer(r'<script type="application/json" data-figure="([^"]+)">(.*?)</script>', html, re.S):
        out[m.group(1)] = json.loads(htmllib.unescape(m.group(2)) if m.group(2).startswith("&") else m.group(2))
    return out


def _caption(html: str, fig_id: str) -> str:
    m = re.search(rf'id="{fig_id}-figure".*?<figcaption[^>]*>(.*?)</figcaption>', html, re.S)
    assert m, fig_id
    return htmllib.unescape(m.group(1))


def _pig_trial() -> tuple[int, dict]:
    """The real capture stored and analysed as the analyze job does (streams in the store, cycles.json)."""
    from backend.db.models import Subject
    from backend.services.streams import cycles_key
    from backend.services.trials import create_trial
    from backend.storage import get_store
    from gse.gait import analyze
    from gse.io import read

    rec = read(PIG)
    with session_scope() as db:
        subject = db.scalar(select(Subject).where(Subject.code == "H2"))
        subject.mass_kg = rec.meta["subject_mass_kg"]  # the file's subject (PROCESSING:Bodymass, 47.5 kg)
        t = create_trial(db, get_store(), subject_id=subject.id, recording=rec, source="capture")
        result = analyze(rec, subject_mass_kg=subject.mass_kg)
        bands = {q: {side: b.to_dict() for side, b in sides.items()} for q, sides in result.cycles.items()}
        get_store().put_bytes(cycles_key(t.store_prefix), json.dumps(bands).encode())
        t.analysis = result.to_dict()
        return t.id, t.analysis


def _trace(fig: dict, name_start: str, axis: str) -> dict:
    return next(d for d in fig["data"] if d.get("name", "").startswith(name_start) and d.get("xaxis", "x") == axis
                and not d["name"].endswith("SD"))


def test_a_real_plug_in_gait_capture_gets_the_clinical_gait_report(client, users):
    need(PIG.exists(), f"{PIG} is absent (shared/data/c3d)")
    trial_id, analysis = _pig_trial()
    _log_in(client)
    page = client.get(f"/trials/{trial_id}").text
    report = client.get(f"/trials/{trial_id}/report.html")
    assert report.status_code == 200
    assert len(report.content) < MAX_REPORT_BYTES, len(report.content)
    stance = analysis["spatiotemporal"]["stance_percent"]
    for html in (page, report.text):
        figs = _figures(html)
        # three planes, four segments each, from the file's own Plug-in Gait outputs
        for plane in ("sagittal", "frontal", "transverse"):
            fig = figs[f"gait-angles-{plane}"]
            titles = [a["text"] for a in fig["layout"]["annotations"] if a.get("xref") == "paper"]
            assert [t.split(":")[0] for t in titles[:4]] == ["Pelvis", "Hip", "Knee", "Ankle"], titles
            for axis in ("x", "x2", "x3", "x4"):  # left and right curves on every panel
                assert _trace(fig, "left side", axis)["line"]["color"] != _trace(fig, "right side", axis)["line"]["color"]
            caption = _caption(html, f"gait-angles-{plane}")
            assert "the file's own model outputs" in caption
            assert "Schwartz et al. 2008" in caption  # the named reference band
            # the toe-off line of each side, at its mean stance share
            lines = sorted(s["x0"] for s in fig["layout"]["shapes"] if s.get("xref") == "x")
            assert lines == pytest.approx(sorted(stance.values()), abs=0.01)
        assert "(paper Fig. 8)" in re.search(r'id="gait-angles-sagittal-title">(.*?)</h3>', html).group(1)
        sag = figs["gait-angles-sagittal"]
        ref = [d for d in sag["data"] if d.get("name", "").startswith("reference: Schwartz et al. 2008")]
        assert {d.get("xaxis", "x") for d in ref} == {"x", "x2", "x3", "x4"}  # pelvis, hip, knee, ankle bands
        front = figs["gait-angles-frontal"]
        knee_front = _trace(front, "left side", "x3")["y"]
        assert max(abs(v) for v in knee_front if v is not None) < 30  # varus/valgus, degrees
        # Schwartz 2008 has no ankle frontal band (zeros in the file): none drawn, the caption says so
        assert not [d for d in front["data"] if d.get("name", "").startswith("reference") and d.get("xaxis") == "x4"]
        assert "No reference band for ankle inversion" in _caption(html, "gait-angles-frontal")
        # three GRF components over the two strides the plates measured (one per foot), per kg
        grf = figs["gait-grf"]
        for axis in ("x", "x2", "x3"):
            for side in ("left", "right"):
                assert _trace(grf, f"{side} side", axis)
        assert "(cycles: left side 1; right side 1)" in _caption(html, "gait-grf")
        vertical = max(v for v in _trace(grf, "left side", "x3")["y"] if v is not None)
        assert 9.0 < vertical < 12.0, vertical  # N/kg: about body weight at the loading peak
        assert 0.5 < max(v for v in _trace(grf, "left side", "x")["y"] if v is not None) < 4.0  # propulsion
        # no moments in the file: no moment figure
        assert "gait-moment" not in figs and "moments — sagittal plane" not in html
        # the spatiotemporal table, with the new parameters and published ranges
        table = re.search(r'<table id="spatiotemporal-table">(.*?)</table>', html, re.S).group(1)
        rows = {}
        for r in re.findall(r"<tr><th scope=\"row\">(.*?)</th><td>(.*?)</td><td class=\"num\">(.*?)</td>.*?"
                            r"<td class=\"num\">(.*?)</td>", table, re.S):
            rows[(r[0], r[1])] = (htmllib.unescape(r[2]).strip(), htmllib.unescape(r[3]).strip())
        names = {k[0] for k in rows}
        assert {"Cadence", "Walking speed", "Stride time", "Step length", "Step width", "Stance",
                "Double support"} <= names
        width, width_range = rows[("Step width", "both sides")]
        assert 0.03 < float(width) < 0.25 and "–" in width_range
        assert rows[("Double support", "left side")][0] != "–"
        assert "Gouelle" in table
    assert len(report.content) < MAX_REPORT_BYTES


def test_the_report_carries_the_pages_plotly_version_once(client, users):
    from frontend.reports import PLOTLY_BASIC_JS
    from frontend.web import PLOTLY_JS

    version = lambda text: re.search(r"plotly\.js.*?v(\d+\.\d+\.\d+)", text[:300]).group(1)  # noqa: E731
    assert version(PLOTLY_BASIC_JS.read_text()) == version(PLOTLY_JS.read_text())


def test_a_simulated_run_report_is_under_2_mb_and_has_no_plane_it_lacks(client, users, tmp_path, worker):
    h = users.h("clinician")
    cap = upload_capture(client, users, tmp_path, duration_s=12.0)
    assert wait_job(client, h, cap["analysis_job_id"], timeout=240)["status"] == "succeeded"
    r = client.post("/api/v1/jobs", json={"kind": "simulate", "params": {
        "subject": "H1", "trial": cap["id"], "prosthesis": "helix-3d", "speed_mps": 1.0, "controller": "ann",
        "duration_s": 10.0, "rig": "ideal", "seed": 1}}, headers=h)
    assert r.status_code == 201, r.text
    job = wait_job(client, h, r.json()["id"], timeout=600)
    assert job["status"] == "succeeded", job.get("error")
    _log_in(client)
    report = client.get(f"/trials/{job['result']['trial_id']}/report.html")
    assert report.status_code == 200
    assert len(report.content) < MAX_REPORT_BYTES, len(report.content)
    figs = _figures(report.text)
    assert "gait-grf" in figs and "gait-angles-sagittal" in figs
    assert "gait-moment" in figs  # a simulated run carries its joint moments
