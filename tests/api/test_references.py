"""Named references: the published sets listed, a lab's frozen set made from chosen captures, an analysis
that names its reference, a subject never in their own band, and a frozen band that later uploads leave
alone. Real worker, real database."""

from __future__ import annotations

import pytest

from tests.conftest import wait_job


@pytest.fixture(scope="module")
def walks(tmp_path_factory) -> dict[str, bytes]:
    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    out = {}
    for code, seed in (("H1", 3), ("H2", 4), ("H2b", 5)):
        path = tmp_path_factory.mktemp("c3d") / f"{code}.c3d"
        write_c3d(synth_walk(demo_subject(code[:2]), 1.0, 10.0, seed=seed), path)
        out[code] = path.read_bytes()
    return out


def _sid(client, users, code):
    return client.get(f"/api/v1/subjects?code={code}", headers=users.h("viewer")).json()["items"][0]["id"]


def _upload(client, users, code, data):
    r = client.post("/api/v1/trials", data={"subject_id": str(_sid(client, users, code)), "speed_mps": "1.0"},
                    files=[("file", (f"{code}.c3d", data, "application/octet-stream"))], headers=users.h("clinician"))
    assert r.status_code == 201, r.text
    t = r.json()
    assert wait_job(client, users.h("viewer"), t["analysis_job_id"], timeout=120)["status"] == "succeeded"
    return t


def test_published_references_are_listed(client, users):
    r = client.get("/api/v1/references", headers=users.h("viewer"))
    assert r.status_code == 200
    refs = {x["id"]: x for x in r.json()}
    assert {"schwartz2008-free", "cgm23-adult", "schwartz2008-slow"} <= set(refs)
    for x in refs.values():
        assert set(x) >= {"id", "name", "source", "population", "speed_class", "quantities"}
    assert "knee_angle" in refs["schwartz2008-free"]["quantities"]
    one = client.get("/api/v1/references/cgm23-adult", headers=users.h("viewer")).json()
    assert len(one["bands"]["hip_angle"]["mean"]) == 101
    assert client.get("/api/v1/references/nope-1", headers=users.h("viewer")).status_code == 404


def test_a_frozen_lab_reference_leaves_out_the_subject_and_does_not_move(client, users, lab, worker, walks):
    h = users.h("viewer")
    t1 = _upload(client, users, "H1", walks["H1"])
    t2 = _upload(client, users, "H2", walks["H2"])
    # the default: the published class of the trial's speed (1.0 m/s, H1's leg from the height)
    a1 = client.get(f"/api/v1/trials/{t1['id']}/analysis", headers=h).json()
    assert a1["reference"]["id"].startswith("schwartz2008-")
    assert a1["reference_comparison"]["curves"]

    body = {"name": "treadmill healthy", "trial_ids": [t1["id"], t2["id"]]}
    assert client.post("/api/v1/references", json=body, headers=users.h("clinician")).status_code == 403
    r = client.post("/api/v1/references", json=body, headers=users.h("researcher"))
    assert r.status_code == 201, r.text
    ref = r.json()
    assert ref["id"].startswith("lab-") and ref["version"] == 1 and ref["n_subjects"] == 2
    n_cycles = ref["n_cycles"]
    assert n_cycles > 0
    again = client.post("/api/v1/references", json=body, headers=users.h("admin")).json()
    assert again["version"] == 2 and again["id"] != ref["id"]
    listed = [x["id"] for x in client.get("/api/v1/references", headers=h).json()]
    assert ref["id"] in listed and again["id"] in listed

    # H1 analysed against it: H1's own capture is not in the band it is compared with
    r = client.post(f"/api/v1/trials/{t1['id']}/analyze?reference={ref['id']}", headers=users.h("clinician"))
    assert r.status_code == 202, r.text
    assert wait_job(client, h, r.json()["job_id"], timeout=120)["status"] == "succeeded"
    doc = client.get(f"/api/v1/trials/{t1['id']}/analysis", headers=h).json()
    assert doc["reference"]["id"] == ref["id"] and doc["reference"]["n_subjects"] == 1
    assert doc["reference"]["n_cycles"] < n_cycles
    assert "without the subject's own captures" in doc["reference"]["name"]

    # another upload later: the frozen set is the same to the number
    _upload(client, users, "H2", walks["H2b"])
    after = client.get(f"/api/v1/references/{ref['id']}", headers=h).json()
    assert after["bands"] == ref["bands"] and after["n_cycles"] == n_cycles and after["trial_ids"] == ref["trial_ids"]


def test_bad_reference_requests_are_refused(client, users, lab):
    h = users.h("researcher")
    r = client.post("/api/v1/references", json={"name": "x", "trial_ids": [999]}, headers=h)
    assert r.status_code == 422 and "trial 999 does not exist" in r.text
    r = client.post("/api/v1/jobs", json={"kind": "analyze", "params": {"trial": 1, "reference": "nope"}}, headers=h)
    assert r.status_code == 422 and "unknown reference 'nope'" in r.text
