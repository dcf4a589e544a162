"""simulate and study jobs through a real worker: results as INTERFACE.md shows them, the
simulated trial and its streams, reproducibility, and bad input refused or failed at once."""

from __future__ import annotations

import pytest

from tests.conftest import wait_job


@pytest.fixture
def lab_any(sqlite_lab):
    return sqlite_lab


@pytest.fixture
def h1_capture(client, users, tmp_path):
    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    path = tmp_path / "H1_1.0mps.c3d"
    write_c3d(synth_walk(demo_subject("H1"), 1.0, 20.0, seed=11), path)
    sid = client.get("/api/v1/subjects?code=H1", headers=users.h("viewer")).json()["items"][0]["id"]
    r = client.post("/api/v1/trials", data={"subject_id": str(sid), "speed_mps": "1.0"},
                    files=[("file", (path.name, path.read_bytes(), "application/octet-stream"))],
                    headers=users.h("clinician"))
    assert r.status_code == 201, r.text
    return r.json()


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
