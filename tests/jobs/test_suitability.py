"""The paper's suitability rule enforced: an amputee's capture (hip |SI| far above 20 %) is refused by
simulate and study with its SI values and the limits, accepted with allow_unsuitable=true and marked so
in the run's result and trial. Real worker, real database."""

from __future__ import annotations

import pytest

from tests.conftest import wait_job


@pytest.fixture
def lab_any(sqlite_lab):
    return sqlite_lab


@pytest.fixture
def hd_capture(client, users, tmp_path, worker):
    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    path = tmp_path / "HD_1.0mps.c3d"
    write_c3d(synth_walk(demo_subject("HD"), 1.0, 14.0, seed=5), path)
    sid = client.get("/api/v1/subjects?code=HD", headers=users.h("viewer")).json()["items"][0]["id"]
    r = client.post("/api/v1/trials", data={"subject_id": str(sid), "speed_mps": "1.0"},
                    files=[("file", (path.name, path.read_bytes(), "application/octet-stream"))],
                    headers=users.h("clinician"))
    assert r.status_code == 201, r.text
    t = r.json()
    assert wait_job(client, users.h("viewer"), t["analysis_job_id"], timeout=120)["status"] == "succeeded"
    a = client.get(f"/api/v1/trials/{t['id']}/analysis", headers=users.h("viewer")).json()
    assert a["suitable"] is False
    return t, a


def _submit(client, users, kind, params):
    return client.post("/api/v1/jobs", json={"kind": kind, "params": params}, headers=users.h("clinician"))


def test_an_unsuitable_capture_is_refused_with_its_si_and_the_limits(client, users, hd_capture):
    trial, analysis = hd_capture
    hip = analysis["suitability"]["hip_angle_si_percent"]
    for kind, params in (("simulate", {"subject": "HD", "prosthesis": "otto-7e7", "speed_mps": 1.0}),
                         ("study", {"subject": "HD", "prostheses": ["otto-7e7"], "speeds_mps": [1.0]})):
        r = _submit(client, users, kind, params)
        assert r.status_code == 422, r.text
        body = r.json()
        assert "not suitable" in body["detail"] and "allow_unsuitable" in body["detail"]
        assert f"{hip:.1f} %" in body["detail"] and "20 %" in body["detail"] and "15 %" in body["detail"]
        (err,) = body["errors"]
        assert err["trial"] == trial["id"] and err["hip_angle_si_percent"] == pytest.approx(hip)
        assert err["limits"] == {"hip_angle_si_percent_below": 20.0, "knee_angle_si_percent_at_most": 15.0}
    assert client.get("/api/v1/jobs?kind=simulate", headers=users.h("viewer")).json()["total"] == 0
    # accepted when asked for, and the study hands the permission to its runs
    r = _submit(client, users, "study", {"subject": "HD", "prostheses": ["otto-7e7"], "speeds_mps": [1.0],
                                         "allow_unsuitable": True})
    assert r.status_code == 201, r.text
    client.post(f"/api/v1/jobs/{r.json()['id']}/cancel", headers=users.h("clinician"))


def test_allow_unsuitable_replays_it_and_the_run_is_marked(client, users, hd_capture):
    trial, analysis = hd_capture
    r = _submit(client, users, "simulate", {"subject": "HD", "prosthesis": "otto-7e7", "speed_mps": 1.0,
                                            "duration_s": 10, "allow_unsuitable": True})
    assert r.status_code == 201, r.text
    done = wait_job(client, users.h("viewer"), r.json()["id"], timeout=300)
    assert done["status"] == "succeeded", done["error"]
    res = done["result"]
    assert res["unsuitable_capture"] is True
    assert res["capture_suitability"]["suitable"] is False
    assert res["reference"]["id"].startswith("schwartz2008-")
    assert any(row["parameter"] == "hip_angle" for row in res["reference_symmetry"])
    # the page and the report say so, and name the reference
    assert client.post("/api/v1/auth/login", json={"email": "viewer@test.lab", "password": "viewer-password"}
                       ).status_code == 200
    for url in (f"/trials/{res['trial_id']}", f"/trials/{res['trial_id']}/report.html"):
        html = client.get(url).text
        assert 'id="unsuitable-capture"' in html and "allow_unsuitable" in html, url
        assert "Normative reference: Schwartz et al. 2008" in html and "CC BY-SA 4.0" in html
    # the capture's own page carries its reference and the comparison with it
    html = client.get(f"/trials/{trial['id']}").text
    assert "Normative reference: Schwartz et al. 2008" in html and "within its mean ± 1 SD" in html
