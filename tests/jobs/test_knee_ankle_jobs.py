"""Knee and knee–ankle prostheses through a real worker (issue 14): the 3R60 and the OSL's
finite-state baseline from a capture, the OSL driven by two registry models on the rig, the model
page listing its rig runs, and a model of the wrong kind refused before anything is queued."""

from __future__ import annotations

import pytest

from tests.conftest import upload_capture, wait_job


@pytest.fixture
def lab_any(sqlite_lab):
    return sqlite_lab


@pytest.fixture
def h1_capture(client, users, tmp_path):
    return upload_capture(client, users, tmp_path, duration_s=20.0)


def _run(client, users, kind, params, timeout=300, role="researcher"):
    r = client.post("/api/v1/jobs", json={"kind": kind, "params": params}, headers=users.h(role))
    assert r.status_code == 201, r.text
    done = wait_job(client, users.h("viewer"), r.json()["id"], timeout=timeout)
    assert done["status"] == "succeeded", done["error"]
    return done


def test_knee_prostheses_on_the_rig_and_the_osl_with_registry_models(client, users, h1_capture, worker, tmp_path):
    from gse.synth import write_benchmark

    h = users.h("viewer")
    res = _run(client, users, "simulate", {"subject": "H1", "prosthesis": "ottobock-3r60", "speed_mps": 1.0,
                                           "controller": "position", "duration_s": 10, "seed": 1})["result"]
    for j in ("knee", "ankle"):
        assert {"angle_range_deg", "peak_flexion_swing_deg", "rmsd_vs_reference_deg"} <= set(res[j])
        assert res[j]["rmsd_vs_reference_deg"] > 0
    assert {"knee_angle", "ankle_angle"} <= {s["parameter"] for s in res["symmetry"]}
    assert res["leg_layout"] == "knee" and res["trial_id"]

    fsm = _run(client, users, "simulate", {"subject": "H1", "prosthesis": "osl-knee-ankle", "speed_mps": 1.0,
                                           "controller": "position", "duration_s": 10, "seed": 1})["result"]
    assert fsm["leg_controller"] == "osl-fsm" and "models" not in fsm

    root = tmp_path / "camargo"
    write_benchmark(root, n_subjects=4, speeds_mps=(0.8, 1.2), duration_s=10.0, seed=2)
    _run(client, users, "import", {"kind": "camargo", "path": str(root)})
    quick = {"epochs": 1, "max_windows": 1500, "seed": 1, "holdout_subjects": ["AB09"]}
    eq = _run(client, users, "train", {"network": "equilibrium", **quick})["result"]["model_id"]
    im = _run(client, users, "train", {"network": "impedance", **quick})["result"]["model_id"]

    # the wrong kind, or models on a knee that has no motors: 422 before anything is queued
    n_jobs = client.get("/api/v1/jobs", headers=users.h("admin")).json()["total"]
    r = client.post("/api/v1/jobs", json={"kind": "simulate", "params": {
        "subject": "H1", "prosthesis": "osl-knee-ankle", "model_equilibrium": im, "model_impedance": im}},
        headers=users.h("researcher"))
    assert r.status_code == 422 and "equilibrium" in r.json()["detail"]
    r = client.post("/api/v1/jobs", json={"kind": "simulate", "params": {
        "subject": "H1", "prosthesis": "ottobock-3r60", "model_equilibrium": eq, "model_impedance": im}},
        headers=users.h("researcher"))
    assert r.status_code == 422 and "OSL" in r.json()["detail"]
    r = client.post("/api/v1/jobs", json={"kind": "simulate", "params": {
        "subject": "H1", "prosthesis": "osl-knee-ankle", "model_equilibrium": eq}}, headers=users.h("researcher"))
    assert r.status_code == 422
    # too short to hold three strides after the warm-up: refused with the figure to give instead
    r = client.post("/api/v1/jobs", json={"kind": "simulate", "params": {
        "subject": "H1", "prosthesis": "ottobock-3r60", "duration_s": 6}}, headers=users.h("researcher"))
    assert r.status_code == 422 and r.json()["errors"][0]["loc"] == ["body", "params", "duration_s"], r.text
    assert "3 complete strides" in r.json()["detail"] and "at least 7." in r.json()["detail"], r.text
    assert client.get("/api/v1/jobs", headers=users.h("admin")).json()["total"] == n_jobs

    done = _run(client, users, "simulate", {"subject": "H1", "prosthesis": "osl-knee-ankle", "speed_mps": 1.0,
                                            "controller": "position", "duration_s": 10, "seed": 1,
                                            "model_equilibrium": eq, "model_impedance": im})
    dnn = done["result"]
    assert dnn["leg_controller"] == "osl-dnn" and dnn["models"] == {"equilibrium": eq, "impedance": im}
    assert dnn["osl_commands"]["n"] > 300   # one command per 25 ms over 10 s
    trial = client.get(f"/api/v1/trials/{dnn['trial_id']}", headers=h).json()
    assert trial["prosthesis"] == "osl-knee-ankle"

    r = client.post("/api/v1/auth/login", json={"email": "viewer@test.lab", "password": "viewer-password"})
    assert r.status_code == 200
    page = client.get(f"/models/{eq}")
    assert page.status_code == 200
    section = page.text[page.text.find('id="rig"'):]
    section = section[:section.find("Downloads")]
    assert f'href="/jobs/{done["id"]}"' in section, section
    assert f"{dnn['knee']['rmsd_vs_reference_deg']:.2f}" in section

    # a model whose stored channels are not what the OSL's sensors give: 422 naming them
    from backend.db.models import TrainedModel
    from backend.db.session import session_scope

    with session_scope() as db:
        m = db.get(TrainedModel, im)
        saved = dict(m.architecture)
        m.architecture = {**saved, "inputs": ["fz", "thigh", "knee", "ankle", "emg_vl"]}
    r = client.post("/api/v1/jobs", json={"kind": "simulate", "params": {
        "subject": "H1", "prosthesis": "osl-knee-ankle", "model_equilibrium": eq, "model_impedance": im}},
        headers=users.h("researcher"))
    assert r.status_code == 422 and "emg_vl" in r.json()["detail"], r.text
    assert r.json()["errors"][0]["loc"] == ["body", "params", "model_impedance"]
    with session_scope() as db:
        db.get(TrainedModel, im).architecture = saved

    # one study: the 3R60, the OSL's finite-state baseline and the OSL driven by the two models
    bad = client.post("/api/v1/jobs", json={"kind": "study", "params": {
        "subject": "H1", "prostheses": ["ottobock-3r60"], "osl_models": [{"equilibrium": im, "impedance": im}]}},
        headers=users.h("researcher"))
    assert bad.status_code == 422 and "osl_models.0.equilibrium" in bad.json()["detail"], bad.text
    bad = client.post("/api/v1/jobs", json={"kind": "study", "params": {
        "subject": "H1", "prostheses": ["otto-7e7", "ottobock-3r60"], "ablation": True}}, headers=users.h("researcher"))
    assert bad.status_code == 422 and "ottobock-3r60" in bad.json()["detail"], bad.text
    assert client.get("/api/v1/jobs", headers=users.h("admin")).json()["total"] == n_jobs + 1

    sj = _run(client, users, "study", {
        "subject": "H1", "prostheses": ["ottobock-3r60", "osl-knee-ankle"], "speeds_mps": [1.0],
        "controllers": ["position"], "duration_s": 10, "seed": 1,
        "osl_models": [{"equilibrium": eq, "impedance": im}]}, timeout=600)
    study = sj["result"]
    legs = study["leg_table"]
    assert [(r["prosthesis"], r["leg_controller"], r.get("models")) for r in legs] == [
        ("osl-knee-ankle", "osl-fsm", None), ("osl-knee-ankle", "osl-dnn", {"equilibrium": eq, "impedance": im}),
        ("ottobock-3r60", "passive-3r60", None)]
    assert len({r["knee"]["rmsd_vs_reference_deg"] for r in legs}) == 3   # three different legs, three results
    # the learned arm is the same run as the stand-alone one: same capture, seed and models
    assert legs[1]["knee"]["rmsd_vs_reference_deg"] == pytest.approx(dnn["knee"]["rmsd_vs_reference_deg"], rel=1e-6)
    assert len(study["runs"]) == 3 and sum("models" in r for r in study["runs"]) == 1
    assert study["paper"]["osl_bypass_rmsd_deg"]["knee"] == [9.59, 15.33, 6.44]

    page = client.get(f"/studies/{sj['id']}")
    assert page.status_code == 200
    section = page.text[page.text.find('id="legs"'):]
    section = section[:section.find("</section>")]
    assert f"with models {eq} &amp; {im}" in section and "finite-state impedance" in section
    assert f"{legs[2]['knee']['rmsd_vs_reference_deg']:.2f}" in section and "9.59, 15.33, 6.44" in section
    report = client.get(f"/studies/{sj['id']}/report.html")
    assert report.status_code == 200 and 'id="legs"' in report.text
    assert f"{legs[1]['ankle']['rmsd_vs_reference_deg']:.2f}" in report.text

    # the comparison page: the newest run of each leg (and of the OSL with each model pair) side by side
    cmp = client.get("/prostheses/compare?subject=H1")
    assert cmp.status_code == 200
    section = cmp.text[cmp.text.find('id="cmp-legs"'):]
    section = section[:section.find("</section>")]
    assert "Ottobock 3R60" in section or "3R60" in section
    assert f"with models {eq} &amp; {im}" in section and "finite-state impedance" in section
    assert section.count("<tr") == 1 + 3   # header + the 3R60, the OSL finite-state, the OSL with models
    # its log gives the whole job's duration, not only the last attempt's collecting
    log = client.get(f"/api/v1/jobs/{sj['id']}/log", headers=h).json()
    ended = [x for x in log["lines"] if "succeeded in" in (x if isinstance(x, str) else x.get("line", ""))]
    assert ended and "child jobs included" in str(ended[-1]), ended
    # the study's page lists its child jobs by their grid cell, not 3 identical "simulate" rows
    jp = client.get(f"/jobs/{sj['id']}")
    assert jp.status_code == 200
    assert "Test run: 3R60 · 1.0 m/s · position control · subject H1" in jp.text
    assert f"Test run: Open-Source Leg · 1.0 m/s · position control · models {eq} &amp; {im}" in jp.text


def test_a_knee_on_a_capture_without_thigh_data_is_refused_before_queueing(client, users, worker, tmp_path):
    """A capture with the pelvis markers only (no joint angles, no thigh or shank markers) can drive a hip
    prosthesis but not a knee: 422 naming the trial and what is missing, and nothing queued."""
    import numpy as np

    from gse.io import write_c3d
    from gse.recording import Recording, Stream
    from gse.synth import demo_subject, synth_walk

    full = synth_walk(demo_subject("H1"), 1.0, 20.0, seed=11)
    m = full.stream("markers")
    keep = [i for i, c in enumerate(m.channels) if c.split("_")[0] in ("RASI", "LASI", "RPSI", "LPSI")]
    streams = {k: v for k, v in full.streams.items() if k not in ("markers", "joint_angles", "joint_moments")}
    streams["markers"] = Stream("markers", np.asarray(m.data)[:, keep], [m.channels[i] for i in keep], m.rate_hz,
                                m.units, m.frame, m.t0_s)
    path = tmp_path / "pelvis_only.c3d"
    write_c3d(Recording(streams, full.events, dict(full.meta), list(full.notes)), path)
    h = users.h("clinician")
    r = client.post("/api/v1/subjects", json={"code": "PO1", "group": "able-bodied", "mass_kg": 72.5}, headers=h)
    assert r.status_code == 201, r.text
    r = client.post("/api/v1/trials", data={"subject_id": str(r.json()["id"]), "speed_mps": "1.0"},
                    files=[("file", (path.name, path.read_bytes(), "application/octet-stream"))], headers=h)
    assert r.status_code == 201, r.text
    trial = r.json()["id"]
    assert wait_job(client, users.h("viewer"), r.json()["analysis_job_id"], timeout=120)["status"] == "succeeded"
    a = client.get(f"/api/v1/trials/{trial}/analysis", headers=users.h("viewer"))
    assert a.status_code == 200 and a.json()["joint_angles"]["left"] == [], a.text

    n_jobs = client.get("/api/v1/jobs", headers=users.h("admin")).json()["total"]
    for slug in ("ottobock-3r60", "ottobock-1c10", "osl-knee-ankle"):
        r = client.post("/api/v1/jobs", json={"kind": "simulate", "params": {
            "subject": "PO1", "prosthesis": slug, "allow_unsuitable": True}}, headers=h)
        assert r.status_code == 422, r.text
        assert f"trial {trial}" in r.json()["detail"] and "left hip flexion" in r.json()["detail"], r.text
    r = client.post("/api/v1/jobs", json={"kind": "study", "params": {
        "subject": "PO1", "prostheses": ["otto-7e7", "ottobock-3r60"], "speeds_mps": [1.0],
        "allow_unsuitable": True}}, headers=h)
    assert r.status_code == 422 and "ottobock-3r60" in r.json()["detail"], r.text
    assert client.get("/api/v1/jobs", headers=users.h("admin")).json()["total"] == n_jobs
    # the same capture still drives a hip prosthesis (its pelvis is all a hip needs)
    r = client.post("/api/v1/jobs", json={"kind": "simulate", "params": {
        "subject": "PO1", "prosthesis": "otto-7e7", "duration_s": 10, "allow_unsuitable": True}}, headers=h)
    assert r.status_code == 201, r.text
