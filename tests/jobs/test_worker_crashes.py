"""A worker killed at each critical point of a job (its pool process dies as under kill -9), with a real
Celery worker on the SQLite broker: the reaper gives the job to a new attempt, and in the end there is
one of everything — one trial per simulation, one child per cell — and no file of the dead attempt."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy import func, select

from backend.db.models import Job, Trial
from backend.db.session import session_scope
from tests.conftest import upload_capture, wait_job


@pytest.fixture
def lab_any(sqlite_lab):
    return sqlite_lab


def _crashing_worker(start_worker, point: str):
    return start_worker(module="tests.jobs.crashing_worker", env={"GSE_TEST_CRASH_AT": point})


def _attempt_folders(lab, job_id: int) -> set[str]:
    root = Path(lab.data_dir) / "artifacts" / "jobs" / str(job_id)
    return {p.name for p in root.iterdir()} if root.exists() else set()


SIM = {"subject": "H1", "prosthesis": "otto-7e7", "speed_mps": 1.0, "controller": "position", "duration_s": 10.0,
       "rig": "ideal"}


def test_a_worker_killed_before_the_success_is_written_leaves_one_trial_and_no_files_of_the_dead_attempt(
        lab_any, client, users, tmp_path, start_worker):
    upload_capture(client, users, tmp_path, duration_s=12.0)
    worker = _crashing_worker(start_worker, "before_success")
    r = client.post("/api/v1/jobs", json={"kind": "simulate", "params": SIM}, headers=users.h("clinician"))
    assert r.status_code == 201, r.text
    job = wait_job(client, users.h("viewer"), r.json()["id"], timeout=240)
    assert job["status"] == "succeeded", (job.get("error"), worker.log()[-3000:])
    assert job["attempts"] == 2  # the first attempt's process died; the reaper gave the job to a second
    log = [e["line"] for e in client.get(f"/api/v1/jobs/{job['id']}/log", headers=users.h("viewer")).json()["lines"]]
    assert any("reaper: worker" in line and "requeued" in line for line in log), log
    with session_scope() as db:
        trials = list(db.scalars(select(Trial).where(Trial.produced_by_job_id == job["id"])))
    assert [t.id for t in trials] == [job["result"]["trial_id"]]  # one trial, the one the result names
    folders = _attempt_folders(lab_any, job["id"])
    assert len(folders) == 1 and trials[0].store_prefix.startswith(f"jobs/{job['id']}/{next(iter(folders))}/")


def test_a_worker_killed_after_the_success_is_written_runs_nothing_again(lab_any, client, users, tmp_path,
                                                                           start_worker):
    upload_capture(client, users, tmp_path, duration_s=12.0)
    worker = _crashing_worker(start_worker, "after_success")
    r = client.post("/api/v1/jobs", json={"kind": "simulate", "params": SIM}, headers=users.h("clinician"))
    job = wait_job(client, users.h("viewer"), r.json()["id"], timeout=240)
    assert job["status"] == "succeeded" and job["attempts"] == 1, (job, worker.log()[-3000:])
    # the next job runs on the same worker (its pool process was replaced) and nothing reruns the first
    r2 = client.post("/api/v1/jobs", json={"kind": "noop", "params": {"message": "after"}}, headers=users.h("admin"))
    assert wait_job(client, users.h("viewer"), r2.json()["id"], timeout=60)["status"] == "succeeded"
    with session_scope() as db:
        assert db.scalar(select(func.count()).select_from(Trial).where(Trial.produced_by_job_id == job["id"])) == 1
        assert db.get(Job, job["id"]).attempts == 1
    assert len(_attempt_folders(lab_any, job["id"])) == 1


def test_a_parent_whose_worker_dies_while_it_submits_makes_each_child_once(lab_any, client, users, start_worker):
    worker = _crashing_worker(start_worker, "mid_submit")
    children = [{"message": f"cell {i}"} for i in range(4)]
    r = client.post("/api/v1/jobs", json={"kind": "noop", "params": {"message": "parent", "children": children}},
                    headers=users.h("admin"))
    assert r.status_code == 201, r.text
    job = wait_job(client, users.h("viewer"), r.json()["id"], timeout=120)
    assert job["status"] == "succeeded", (job.get("error"), worker.log()[-3000:])
    assert job["attempts"] == 2
    with session_scope() as db:
        kids = list(db.execute(select(Job.child_key, Job.status, Job.attempts, Job.params)
                               .where(Job.parent_id == job["id"]).order_by(Job.id)))
    assert [k.child_key for k in kids] == ["0", "1", "2", "3"]  # four cells, each made once
    assert all(k.status == "succeeded" and k.attempts == 1 for k in kids)
    assert [c["message"] for c in job["result"]["children"]] == [f"cell {i}" for i in range(4)]
