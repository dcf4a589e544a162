"""Jobs that survive, with real workers on the SQLite broker and on Redis: cancellation,
crash recovery, idempotency, two workers sharing a queue, fan-out with a failing child."""

from __future__ import annotations

import time

import pytest
from sqlalchemy import select, update

from backend.db.models import Job, WorkerNode
from backend.db.session import session_scope
from tests.conftest import wait_job


@pytest.fixture(params=["sqlite", "redis"])
def broker_lab(request, tmp_path, monkeypatch):
    from tests.conftest import _lab

    yield from _lab("sqlite", request.param, tmp_path, monkeypatch)


@pytest.fixture
def lab_any(broker_lab):  # every fixture below uses the broker-parametrised lab
    return broker_lab


def _submit(client, h, params, key=None):
    headers = dict(h)
    if key:
        headers["Idempotency-Key"] = key
    r = client.post("/api/v1/jobs", json={"kind": "noop", "params": params}, headers=headers)
    assert r.status_code in (200, 201), r.text
    return r.json()


def _wait_running(client, h, job_id, timeout=30):
    return wait_job(client, h, job_id, timeout, until=("running", "succeeded", "failed", "cancelled"))


def test_submit_and_finish(client, users, worker):
    h = users.h("admin")
    done = wait_job(client, h, _submit(client, h, {"message": "via broker"})["id"])
    assert done["status"] == "succeeded" and done["result"]["message"] == "via broker"


def test_cancel_a_queued_job_before_any_worker_takes_it(client, users, start_worker):
    h = users.h("admin")
    job = _submit(client, h, {"sleep_s": 0.5})
    r = client.post(f"/api/v1/jobs/{job['id']}/cancel", headers=h).json()
    assert r["status"] == "cancelled"
    marker = _submit(client, h, {"message": "after"})  # proves the worker consumed the queue
    start_worker()
    assert wait_job(client, h, marker["id"])["status"] == "succeeded"
    again = client.get(f"/api/v1/jobs/{job['id']}", headers=h).json()
    assert again["status"] == "cancelled" and again["started_at"] is None and again["result"] is None


def test_cancel_a_running_job(client, users, worker):
    h = users.h("admin")
    job = _submit(client, h, {"sleep_s": 30, "steps": 300})
    assert _wait_running(client, h, job["id"])["status"] == "running"
    t0 = time.monotonic()
    assert client.post(f"/api/v1/jobs/{job['id']}/cancel", headers=h).json()["cancel_requested"] is True
    done = wait_job(client, h, job["id"], timeout=15)
    assert done["status"] == "cancelled"
    assert done["result"] is None
    assert time.monotonic() - t0 < 5


def test_only_the_submitter_or_a_researcher_may_cancel(client, users, worker):
    job = _submit(client, users.h("admin"), {"sleep_s": 5, "steps": 50})
    assert client.post(f"/api/v1/jobs/{job['id']}/cancel", headers=users.h("clinician")).status_code == 403
    assert client.post(f"/api/v1/jobs/{job['id']}/cancel", headers=users.h("researcher")).status_code == 200


def test_a_killed_worker_s_job_is_rerun_by_another(client, users, start_worker):
    h = users.h("admin")
    first = start_worker()
    job = _submit(client, h, {"sleep_s": 4, "steps": 40, "message": "survivor"})
    assert _wait_running(client, h, job["id"])["status"] == "running"
    first.kill()  # SIGKILL: no clean-up, no acknowledgement
    start_worker()
    done = wait_job(client, h, job["id"], timeout=60)
    assert done["status"] == "succeeded", done
    assert done["attempts"] == 2
    log = [ln["line"] for ln in client.get(f"/api/v1/jobs/{job['id']}/log", headers=h).json()["lines"]]
    assert any("reaper" in ln and "requeued" in ln for ln in log)


def test_a_job_that_keeps_losing_its_worker_fails_with_a_reason(client, users, start_worker):
    h = users.h("admin")
    first = start_worker()
    job = _submit(client, h, {"sleep_s": 30, "steps": 300})
    with session_scope() as db:
        db.execute(update(Job).where(Job.id == job["id"]).values(max_attempts=1))
    assert _wait_running(client, h, job["id"])["status"] == "running"
    first.kill()
    start_worker()
    done = wait_job(client, h, job["id"], timeout=60)
    assert done["status"] == "failed"
    assert "heartbeat" in done["error"]["reason"] and "1 attempts" in done["error"]["reason"]


def test_no_job_stays_running_without_a_live_worker(client, users, start_worker):
    """Heartbeat timeout (3 s) + reaper interval (0.5 s) bound how long a lost job looks alive."""
    from workers.reaper import reap_once

    h = users.h("admin")
    w = start_worker()
    job = _submit(client, h, {"sleep_s": 30, "steps": 300})
    assert _wait_running(client, h, job["id"])["status"] == "running"
    w.kill()
    killed = time.monotonic()
    while client.get(f"/api/v1/jobs/{job['id']}", headers=h).json()["status"] == "running":
        reap_once()  # the API process's reaper, run by hand: no worker is alive to run one
        assert time.monotonic() - killed < 3 + 0.5 + 2, "job left running past the reaper's bound"
        time.sleep(0.2)
    assert client.get(f"/api/v1/jobs/{job['id']}", headers=h).json()["status"] == "queued"


def test_idempotent_resubmission_returns_the_same_job(client, users, worker):
    h = users.h("admin")
    a = client.post("/api/v1/jobs", json={"kind": "noop", "params": {}}, headers={**h, "Idempotency-Key": "k-1"})
    b = client.post("/api/v1/jobs", json={"kind": "noop", "params": {}}, headers={**h, "Idempotency-Key": "k-1"})
    assert (a.status_code, b.status_code) == (201, 200)
    assert a.json()["id"] == b.json()["id"]
    from backend.auth import create_user, issue_token

    with session_scope() as db:
        second = issue_token(db, create_user(db, "admin2@test.lab", "admin", "admin2-password"), name="t")[1]
    other_user = _submit(client, {"Authorization": f"Bearer {second}"}, {}, key="k-1")
    assert other_user["id"] != a.json()["id"]
    assert client.get("/api/v1/jobs?kind=noop", headers=h).json()["total"] == 2


def test_two_workers_share_a_queue(client, users, start_worker):
    h = users.h("admin")
    start_worker()
    start_worker()
    t0 = time.monotonic()
    ids = [_submit(client, h, {"sleep_s": 1.5, "steps": 3})["id"] for _ in range(4)]
    done = [wait_job(client, h, i, timeout=60) for i in ids]
    wall = time.monotonic() - t0
    assert all(d["status"] == "succeeded" for d in done)
    nodes = {d["worker"].rsplit("/", 1)[0] for d in done}
    assert len(nodes) == 2, nodes
    assert wall < 4 * 1.5, f"4 × 1.5 s jobs took {wall:.1f} s on two workers"


def test_a_parent_fails_with_its_failing_child_and_stops_the_others(client, users, start_worker):
    h = users.h("admin")
    start_worker(concurrency=2)
    parent = _submit(client, h, {"children": [{"sleep_s": 30, "steps": 300}, {"fail": True, "sleep_s": 0.5},
                                              {"sleep_s": 30, "steps": 300}]})
    done = wait_job(client, h, parent["id"], timeout=60)
    assert done["status"] == "failed"
    kids = [client.get(f"/api/v1/jobs/{c}", headers=h).json() for c in done["children"]]
    assert [k["status"] for k in kids] == ["cancelled", "failed", "cancelled"]
    assert kids[0]["started_at"] is not None and kids[2]["started_at"] is None  # running and queued both stop
    assert f"child job {kids[1]['id']} failed" in done["error"]["reason"]


def test_a_parent_collects_its_children(client, users, start_worker):
    h = users.h("admin")
    start_worker(concurrency=1)  # one slot: the waiting parent must not hold it
    parent = _submit(client, h, {"message": "p", "children": [{"message": "a"}, {"message": "b"}]})
    done = wait_job(client, h, parent["id"], timeout=60)
    assert done["status"] == "succeeded"
    assert [c["message"] for c in done["result"]["children"]] == ["a", "b"]


def test_cancelling_a_parent_cancels_its_children(client, users, start_worker):
    h = users.h("admin")
    start_worker(concurrency=1)
    parent = _submit(client, h, {"children": [{"sleep_s": 30, "steps": 300}, {"sleep_s": 30, "steps": 300}]})
    deadline = time.monotonic() + 30
    while not client.get(f"/api/v1/jobs/{parent['id']}", headers=h).json()["children"]:
        assert time.monotonic() < deadline
        time.sleep(0.1)
    client.post(f"/api/v1/jobs/{parent['id']}/cancel", headers=h)
    done = wait_job(client, h, parent["id"], timeout=30)
    assert done["status"] == "cancelled"
    for c in done["children"]:
        assert wait_job(client, h, c, timeout=30)["status"] == "cancelled"


def test_workers_register_and_heartbeat(client, users, start_worker):
    start_worker(queues="short")
    with session_scope() as db:
        nodes = list(db.scalars(select(WorkerNode)))
    assert len(nodes) == 1 and nodes[0].queues == "short" and nodes[0].stopped_at is None


def test_a_parent_lost_while_collecting_is_requeued_to_collect_not_to_resubmit(client, users):
    """A parent re-queued to collect (its children ended) whose heartbeat is stale keeps its phase when
    the reaper re-queues it: running its first phase again would submit its children a second time."""
    import datetime as dt

    from backend.db.models import utcnow
    from workers.reaper import reap_once

    h = users.h("admin")  # noop jobs are an operator's check
    job = _submit(client, h, {})
    with session_scope() as db:
        db.execute(update(Job).where(Job.id == job["id"]).values(
            status="running", phase="collect", heartbeat_at=utcnow() - dt.timedelta(seconds=60)))
    reap_once()
    with session_scope() as db:
        row = db.get(Job, job["id"])
        assert (row.status, row.phase) == ("queued", "collect")
