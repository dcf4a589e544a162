"""The minimal job path with a real worker: submit → worker runs it → status and result."""

from tests.conftest import wait_job


def test_kinds_are_listed_with_schemas(client, users):
    kinds = {k["kind"]: k for k in client.get("/api/v1/jobs/kinds", headers=users.h("viewer")).json()}
    assert {"noop", "analyze"} <= set(kinds)
    assert kinds["noop"]["queue"] == "short"
    assert "steps" in kinds["noop"]["params_schema"]["properties"]


def test_bad_parameters_are_refused_before_enqueueing(client, users):
    h = users.h("admin")
    r = client.post("/api/v1/jobs", json={"kind": "noop", "params": {"steps": 0}}, headers=h)
    assert r.status_code == 422
    assert r.json()["errors"][0]["loc"] == ["body", "params", "steps"]
    r = client.post("/api/v1/jobs", json={"kind": "noop", "params": {"stepz": 3}}, headers=h)
    assert r.status_code == 422 and "stepz" in r.json()["detail"]
    r = client.post("/api/v1/jobs", json={"kind": "nope", "params": {}}, headers=h)
    assert r.status_code == 422 and "unknown job kind" in r.json()["detail"]
    r = client.post("/api/v1/jobs", json={"kind": "analyze", "params": {"trial": 4242}}, headers=h)
    assert r.status_code == 422 and "4242" in r.json()["detail"]
    assert client.get("/api/v1/jobs", headers=h).json()["total"] == 0


def test_a_worker_runs_the_trivial_job(client, users, worker):
    h = users.h("admin")
    r = client.post("/api/v1/jobs", json={"kind": "noop", "params": {"message": "hi", "steps": 4, "sleep_s": 0.4}},
                    headers=h)
    assert r.status_code == 201
    job = r.json()
    assert job["status"] == "queued" and job["result"] is None
    done = wait_job(client, h, job["id"])
    assert done["status"] == "succeeded"
    assert done["result"] == {"message": "hi", "steps": 4}
    assert done["progress"]["fraction"] == 1.0 and done["attempts"] == 1
    assert done["started_at"] >= done["created_at"] and done["finished_at"] >= done["started_at"]
    log = client.get(f"/api/v1/jobs/{job['id']}/log", headers=h).json()
    assert any("echo: hi" in ln["line"] for ln in log["lines"])
    later = client.get(f"/api/v1/jobs/{job['id']}/log?since={log['next']}", headers=h).json()
    assert later["lines"] == []


def test_a_failing_job_ends_failed_with_its_reason(client, users, worker):
    h = users.h("admin")
    job = client.post("/api/v1/jobs", json={"kind": "noop", "params": {"fail": True}}, headers=h).json()
    done = wait_job(client, h, job["id"])
    assert done["status"] == "failed"
    assert "fail=true" in done["error"]["reason"]
