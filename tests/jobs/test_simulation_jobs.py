"""simulate and study jobs through a real worker: results as INTERFACE.md shows them, the
simulated trial and its streams, reproducibility, and bad input refused or failed at once."""

from __future__ import annotations

import re

import pytest

from tests.conftest import upload_capture, wait_job


@pytest.fixture
def lab_any(sqlite_lab):
    return sqlite_lab


@pytest.fixture
def h1_capture(client, users, tmp_path):
    return upload_capture(client, users, tmp_path, duration_s=20.0)


def _submit(client, users, kind, params, role="clinician"):
    return client.post("/api/v1/jobs", json={"kind": kind, "params": params}, headers=users.h(role))


def test_simulate_stores_a_simulated_trial_and_reports_tracking(client, users, h1_capture, worker):
    r = _submit(client, users, "simulate", {"subject": "H1", "prosthesis": "otto-7e7", "speed_mps": 1.0,
                                            "controller": "ann", "duration_s": 10, "seed": 3})
    assert r.status_code == 201, r.text
    assert r.json()["queue"] == "long"
    done = wait_job(client, users.h("viewer"), r.json()["id"], timeout=240)
    assert done["status"] == "succeeded", done["error"]
    res = done["result"]
    assert res["capture_trial_id"] == h1_capture["id"]
    for key in ("position_rmse_m", "velocity_rmse_mps"):
        assert set(res["tracking"][key]) == {"x", "y", "z"}
        assert all(0 < v < 0.05 for v in res["tracking"][key].values())
    assert set(res["interface"]["mean"]) == {"fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm"}
    assert res["interface"]["frame"] == "sensor"
    assert {"angle_range_deg", "moment_peak_nm_per_kg", "stance_work_j_per_kg"} <= set(res["hip"])
    assert {"peak_n", "peak_n_per_kg"} <= set(res["grf"]) and 0 < res["stance_percent"] < 100
    assert res["seed"] == 3 and res["code_version"] and res["simulated_time_s"] == pytest.approx(10, abs=0.01)
    assert {s["parameter"] for s in res["symmetry"]} >= {"hip_angle", "grf_vertical"}
    # the realistic rig by default, its assumptions with sources, the paper's plausibility figures
    assert res["rig"] == "realistic" and all(a["source"] and a["enabled"] for a in res["assumptions"])
    assert {"stance_percent", "swing_initiation_percent", "max_extension_percent"} <= set(res["gait"])
    assert res["grf"]["peak_pressure_n_per_cm2"] > 0

    trial = client.get(f"/api/v1/trials/{res['trial_id']}", headers=users.h("viewer")).json()
    assert (trial["source"], trial["prosthesis"], trial["controller"], trial["speed_mps"]) == \
        ("simulated", "otto-7e7", "ann", 1.0)
    names = {s["name"] for s in trial["streams"]}
    assert {"pelvis_position", "pelvis_position_reference", "robot_joint_positions", "grf_left",
            "interface_force", "interface_torque"} <= names
    listed = client.get("/api/v1/trials?source=simulated&controller=ann", headers=users.h("viewer")).json()
    assert [t["id"] for t in listed["items"]] == [res["trial_id"]]


def test_the_same_seed_gives_the_same_result(client, users, h1_capture, worker):
    params = {"subject": "H1", "prosthesis": "rcm-hdp", "speed_mps": 1.0, "controller": "position",
              "duration_s": 10, "seed": 5}
    a = wait_job(client, users.h("viewer"), _submit(client, users, "simulate", params).json()["id"], timeout=240)
    b = wait_job(client, users.h("viewer"), _submit(client, users, "simulate", params).json()["id"], timeout=240)
    assert a["status"] == b["status"] == "succeeded"
    assert a["result"]["tracking"] == b["result"]["tracking"]
    assert a["result"]["interface"] == b["result"]["interface"]
    assert a["result"]["trial_id"] != b["result"]["trial_id"]


def test_a_study_fans_out_and_tabulates(client, users, h1_capture, worker):
    r = _submit(client, users, "study", {"subject": "H1", "prostheses": ["otto-7e7"], "speeds_mps": [1.0],
                                         "controllers": ["position", "ann"], "duration_s": 10, "seed": 1,
                                         "rig": "ideal"})
    assert r.status_code == 201, r.text
    done = wait_job(client, users.h("viewer"), r.json()["id"], timeout=400)
    assert done["status"] == "succeeded", done["error"]
    res = done["result"]
    assert len(done["children"]) == 2 and len(res["runs"]) == 2, worker.log()[-6000:]
    assert res["rig"] == "ideal"
    child = client.get(f"/api/v1/jobs/{done['children'][0]}", headers=users.h("viewer")).json()
    assert child["params"]["rig"] == "ideal"
    assert {(x["prosthesis"], x["speed_mps"], x["controller"]) for x in res["runs"]} == \
        {("otto-7e7", 1.0, "position"), ("otto-7e7", 1.0, "ann")}
    (red,) = res["reductions"]
    assert red["prosthesis"] == "otto-7e7" and red["speed_mps"] == 1.0
    assert set(red["position_percent"]) == {"x", "y", "z"} and "p_value" in red
    assert len(res["interface_table"]) == 2
    # the paper's evaluations with paired statistics (issue 13)
    assert "Wilcoxon" in res["statistics"]["test"] and "Holm" in res["statistics"]["correction"]
    rows = {r["parameter"]: r for r in res["symmetry_change"]}
    assert {"hip_angle", "grf_vertical"} <= set(rows)
    for r in rows.values():
        assert {"prosthesis", "speed_mps", "parameter", "position_si_percent", "ann_si_percent", "p_value"} <= set(r)
        assert r["n_strides"] >= 3 and (r["p_value"] is None or 0 <= r["p_value"] <= 1)
    phases = res["gait_phases"]["runs"]
    # the ideal rig's stance is short (10–20 % here: a rigid leg on a rigid belt touches briefly; see
    # docs/results.md), so only that it was formed from the run's strides is checked
    assert len(phases) == 2 and all(0 < p["stance_percent"]["mean"] < 100 and p["stance_percent"]["n"] >= 3
                                    for p in phases)
    assert all(p["swing_initiation_percent"]["n"] >= 3 for p in phases)
    kin = res["hip_kinematics"]["runs"]
    assert len(kin) == 2 and all(0 <= k["max_extension_percent"]["mean"] <= 100 for k in kin)
    assert res["hip_kinematics"]["paper"]["mean_angle_rcm_minus_7e7_deg"] == 21.5
    assert "unsuitable_capture" not in res
    # the study page and its report show them with the stated test
    assert client.post("/api/v1/auth/login", json={"email": "viewer@test.lab", "password": "viewer-password"}
                       ).status_code == 200
    verdicts = []
    for url in (f"/studies/{done['id']}", f"/studies/{done['id']}/report.html"):
        html = client.get(url)
        assert html.status_code == 200, url
        verdicts.append(re.search(r'<section class="verdict-box (\w+)" id="verdict".*?</section>', html.text, re.S))
        assert "Wilcoxon signed-rank" in html.text and "Holm" in html.text and "(paper Fig. 10)" in html.text
        assert "55.0 % (RCM HDP)" in html.text and "(paper Fig. 8)" in html.text  # the paper's figure beside ours
    # the report carries the page's verdict: the gap from the paper's reductions, judged
    assert all(verdicts) and verdicts[0].group(1) != "unknown", verdicts
    assert verdicts[0].group(0) == verdicts[1].group(0)
    assert "paper" in verdicts[1].group(0)


@pytest.mark.parametrize("params,field", [
    ({"subject": "H1", "prosthesis": "nope"}, "prosthesis"),
    # a knee is simulated on the replayed thigh (issue 14); models drive only the OSL, and go in pairs
    ({"subject": "H1", "prosthesis": "ottobock-3r60", "model_equilibrium": 1, "model_impedance": 2}, "model_equilibrium"),
    ({"subject": "H1", "prosthesis": "osl-knee-ankle", "model_equilibrium": 1}, "model_impedance"),
    ({"subject": "H1", "prosthesis": "osl-knee-ankle", "model_equilibrium": 998, "model_impedance": 999},
     "model_equilibrium"),
    ({"subject": "NOBODY", "prosthesis": "otto-7e7"}, "subject"),
    ({"subject": "H1", "speed_mps": 3.0}, "speed_mps"),
    ({"subject": "H1", "speed_mps": 0.05}, "speed_mps"),
    ({"subject": "H1", "controller": "pid"}, "controller"),
    ({"subject": "H1", "trial": 9999}, "trial"),
    ({"subject": "H1", "rig": "wobbly"}, "rig"),
])
def test_bad_simulate_parameters_are_refused(client, users, params, field):
    r = _submit(client, users, "simulate", params)
    assert r.status_code == 422
    assert field in r.json()["detail"]
    assert client.get("/api/v1/jobs", headers=users.h("viewer")).json()["total"] == 0


def test_a_subject_heavier_than_the_prosthesis_supports_is_refused(client, users):
    client.post("/api/v1/subjects", json={"code": "BIG", "group": "able-bodied", "mass_kg": 110},
                headers=users.h("clinician"))
    r = _submit(client, users, "simulate", {"subject": "BIG", "prosthesis": "otto-7e7"})
    assert r.status_code == 422 and "heavier" in r.json()["detail"] and "100" in r.json()["detail"]
    ok = _submit(client, users, "simulate", {"subject": "BIG", "prosthesis": "rcm-hdp"})
    assert ok.status_code == 201  # the RCM HDP supports 120 kg


def test_a_subject_without_a_capture_fails_at_once_with_the_reason(client, users, worker):
    r = _submit(client, users, "simulate", {"subject": "H2", "prosthesis": "otto-7e7"})
    done = wait_job(client, users.h("viewer"), r.json()["id"], timeout=60)
    assert done["status"] == "failed"
    assert "no capture trial" in done["error"]["reason"]
    assert client.get("/api/v1/trials?source=simulated", headers=users.h("viewer")).json()["total"] == 0


def test_cancelling_a_simulation_stores_nothing(client, users, h1_capture, worker):
    from tests.conftest import wait_job as wj

    r = _submit(client, users, "simulate", {"subject": "H1", "duration_s": 19})
    job_id = r.json()["id"]
    wj(client, users.h("viewer"), job_id, timeout=120, until=("running",))
    import time

    time.sleep(0.3)
    client.post(f"/api/v1/jobs/{job_id}/cancel", headers=users.h("clinician"))
    done = wj(client, users.h("viewer"), job_id, timeout=60)
    assert done["status"] == "cancelled", done["error"]
    assert done["result"] is None
    assert client.get("/api/v1/trials?source=simulated", headers=users.h("viewer")).json()["total"] == 0


def test_a_study_with_ablation_and_sensitivity_ranks_the_prostheses(client, users, h1_capture, worker):
    """Two HDPs at 1 m/s: the ablation's runs (each ANN part alone and in pairs) and three draws of the
    uncertain rig, batched four runs per child job; the page and the report show both tables."""
    r = _submit(client, users, "study", {"subject": "H1", "prostheses": ["otto-7e7", "rcm-hdp"], "speeds_mps": [1.0],
                                         "duration_s": 10, "seed": 1, "ablation": True,
                                         "sensitivity": {"samples": 3, "batch_size": 4}})
    assert r.status_code == 201, r.text
    done = wait_job(client, users.h("viewer"), r.json()["id"], timeout=600)
    assert done["status"] == "succeeded", done["error"]
    res = done["result"]
    kinds = [client.get(f"/api/v1/jobs/{c}", headers=users.h("viewer")).json() for c in done["children"]]
    batches = [k for k in kinds if k["kind"] == "simulate_batch"]
    # 4 grid runs; ablation: one batch per prosthesis (6 runs); sensitivity: 3 draws × 2 controllers = 6 runs
    # per prosthesis in batches of ≤ 4
    log = client.get(f"/api/v1/jobs/{done['id']}/log", headers=users.h("viewer")).json()
    assert sum(k["kind"] == "simulate" for k in kinds) == 4 and len(batches) == 2 + 4, log
    assert all(len(b["params"]["variants"]) <= 6 for b in batches)
    assert res["rig"] == "realistic" and all(k["params"]["rig"] == "realistic" for k in kinds)
    drawn = [v["rig_overrides"] for b in batches for v in b["params"]["variants"] if v.get("draw") is not None]
    assert drawn and all({"deck_stiffness_n_per_m", "control_latency_ms", "sole_friction_static"} <= set(d)
                         for d in drawn)  # the realistic rig's RIG_PARTS ranges are drawn with part B's
    assert len(res["runs"]) == 4 and len(res["reductions"]) == 2  # the grid's tables stay as they were
    abl = res["ablation"]
    assert {tuple(a["parts"]) for a in abl if a["prosthesis"] == "otto-7e7"} == {
        ("network",), ("observer",), ("force_feedforward",), ("network", "observer"), ("network", "force_feedforward"),
        ("observer", "force_feedforward"), ("network", "observer", "force_feedforward")}
    full = next(a for a in abl if a["prosthesis"] == "otto-7e7" and len(a["parts"]) == 3)
    red = next(x for x in res["reductions"] if x["prosthesis"] == "otto-7e7")
    assert full["position_percent"] == pytest.approx(red["position_percent"])  # the grid's own ANN run
    assert set(full["position_percent"]) == {"x", "y", "z"}
    assert res["sensitivity"]["samples"] == 3 and res["sensitivity"]["runs"] == 12
    assert {p["name"] for p in res["sensitivity"]["parameters"]} >= {"foot_contact_stiffness_scale", "plant_mass_scale",
                                                                     "deck_stiffness_n_per_m", "encoder_bits"}
    assert next(p for p in res["sensitivity"]["parameters"] if p["name"] == "encoder_bits")["part"] == "encoders"
    rank = {(x["measure"], x["speed_mps"]): x for x in res["ranking"]}
    assert {m for m, _ in rank} == {"hip_angle_si_percent", "grf_si_percent", "interface_fz_n", "tracking_error_mm"}
    fz = rank[("interface_fz_n", 1.0)]
    assert sorted(fz["order"]) == ["otto-7e7", "rcm-hdp"]
    assert fz["draws"] + len(res["sensitivity"]["failed_draws"]) == 3
    assert 0.0 <= fz["robust_fraction"] <= 1.0
    # no trials for the batched runs: only the grid's four simulated trials exist
    assert client.get("/api/v1/trials?source=simulated", headers=users.h("viewer")).json()["total"] == 4

    assert client.post("/api/v1/auth/login", json={"email": "viewer@test.lab", "password": "viewer-password"}).status_code == 200
    page = client.get(f"/studies/{done['id']}")
    assert page.status_code == 200
    assert "What the ANN" in page.text and "τ_HDP feed-forward" in page.text and "Robust ranking" in page.text
    assert "mean interface |fz|" in page.text
    report = client.get(f"/studies/{done['id']}/report.html")
    assert report.status_code == 200 and "Robust ranking" in report.text and "RBF network + observer" in report.text


@pytest.mark.parametrize("kind,params,field", [
    ("study", {"subject": "H1", "sensitivity": {"samples": 0}}, "samples"),
    ("study", {"subject": "H1", "sensitivity": {"draws": 5}}, "draws"),
    ("study", {"subject": "H1", "ann_parts": ["rbf"]}, "ann_parts"),
    ("simulate", {"subject": "H1", "controller": "position", "ann_parts": ["observer"]}, "ann_parts"),
    ("simulate", {"subject": "H1", "ann_parts": ["observer", "observer"]}, "ann_parts"),
])
def test_bad_attribution_and_sensitivity_options_are_refused(client, users, kind, params, field):
    r = _submit(client, users, kind, params)
    assert r.status_code == 422, r.text
    assert field in r.text


def test_an_out_of_range_rig_override_fails_at_once_naming_it(client, users, h1_capture, worker):
    r = _submit(client, users, "simulate", {"subject": "H1", "duration_s": 10,
                                            "rig_overrides": {"sole_friction_static": 3.0}})
    done = wait_job(client, users.h("viewer"), r.json()["id"], timeout=120)
    assert done["status"] == "failed"
    assert "sole_friction_static" in done["error"]["reason"] and "range" in done["error"]["reason"]
