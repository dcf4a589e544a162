"""Job outcomes are atomic: an attempt that loses its job (the reaper gave it to another, or it was
cancelled) at the critical point leaves no rows and no files; a fan-out never submits one cell twice,
whatever attempt of the parent runs its submit phase; only the attempt that holds a job may cancel
its children. Each test runs the kind's real code in-process against a real database and store (the
same `execute` a worker runs) and moves the attempt token at the point named, as the reaper does."""

from __future__ import annotations

import threading
import time
import uuid
from pathlib import Path

import pytest
from sqlalchemy import func, select, update

from backend.db.models import Job, JobLog, Trial, TrialFile, TrialStream
from backend.db.session import session_scope
from tests.conftest import upload_capture


def _queued(kind: str, params: dict, user_id: int | None = None, parent_id: int | None = None) -> tuple[int, str]:
    from backend.services.jobs import create_job

    with session_scope() as db:
        job = create_job(db, kind, params, user_id=user_id, parent_id=parent_id)
        return job.id, job.attempt_token


def _supersede(job_id: int) -> str:
    """What the reaper does to a job whose worker it believes lost: a new attempt token, queued again."""
    token = uuid.uuid4().hex
    with session_scope() as db:
        db.execute(update(Job).where(Job.id == job_id).values(status="queued", attempt_token=token, heartbeat_at=None))
    return token


def _store_files(lab) -> set[str]:
    root = Path(lab.data_dir) / "artifacts"
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}


def _trial_rows(job_id: int) -> tuple[int, int, int]:
    with session_scope() as db:
        ids = list(db.scalars(select(Trial.id).where(Trial.produced_by_job_id == job_id)))
        files = db.scalar(select(func.count()).select_from(TrialFile).where(TrialFile.trial_id.in_(ids))) if ids else 0
        streams = db.scalar(select(func.count()).select_from(TrialStream).where(TrialStream.trial_id.in_(ids))) if ids else 0
    return len(ids), files, streams


@pytest.fixture
def h1_capture(client, users, tmp_path):
    return upload_capture(client, users, tmp_path, duration_s=12.0)


SIM = {"subject": "H1", "prosthesis": "otto-7e7", "speed_mps": 1.0, "controller": "position", "duration_s": 10.0,
       "rig": "ideal"}


def test_a_simulation_superseded_as_it_succeeds_leaves_no_trial_and_the_new_attempt_stores_one(
        lab_any, client, users, h1_capture, monkeypatch):
    import workers.runner as runner

    job_id, token = _queued("simulate", SIM, users.ids["clinician"])
    before = _store_files(lab_any)
    real_finish = runner._finish
    moved: list[str] = []

    def finish_after_the_reaper_moved_the_job(ctx, status, **values):
        if status == "succeeded" and not moved:  # the kind has stored its files and returned
            moved.append(_supersede(ctx.job_id))
        return real_finish(ctx, status, **values)

    monkeypatch.setattr(runner, "_finish", finish_after_the_reaper_moved_the_job)
    outcome = runner.execute(job_id, token)
    with session_scope() as db:
        assert outcome == "superseded", (db.get(Job, job_id).error_reason, db.get(Job, job_id).error_detail)
    assert _trial_rows(job_id) == (0, 0, 0)  # no rows: they were to be written with the success
    assert _store_files(lab_any) == before  # and the attempt's files were removed
    with session_scope() as db:
        assert db.get(Job, job_id).status == "queued"  # the job belongs to the new attempt

    assert runner.execute(job_id, moved[0]) == "succeeded"
    n_trials, n_files, n_streams = _trial_rows(job_id)
    assert n_trials == 1 and n_streams > 0
    with session_scope() as db:
        job = db.get(Job, job_id)
        trial = db.get(Trial, job.result["trial_id"])
        assert job.status == "succeeded" and trial.produced_by_job_id == job_id
        log = list(db.scalars(select(JobLog.line).where(JobLog.job_id == job_id)))
        prefix = trial.store_prefix
    assert f"stored simulated trial {trial.id}" in log, log
    assert any(prefix in f for f in _store_files(lab_any) - before)  # its files are kept


def test_a_failed_success_write_leaves_the_job_failed_with_no_rows_and_no_files(lab_any, client, users, h1_capture,
                                                                                  monkeypatch):
    """The rows and the status go in one transaction: a write that fails there rolls both back."""
    import workers.runner as runner
    from backend.services import trials as trial_service

    job_id, token = _queued("simulate", SIM, users.ids["clinician"])
    before = _store_files(lab_any)

    def broken_insert(self, db):
        db.add(Trial(store_prefix=self.prefix, **self.fields))
        db.flush()
        raise ValueError("the trial's row could not be written")

    monkeypatch.setattr(trial_service.TrialDraft, "insert", broken_insert)
    assert runner.execute(job_id, token) == "failed"
    assert _trial_rows(job_id) == (0, 0, 0)
    assert _store_files(lab_any) == before
    with session_scope() as db:
        job = db.get(Job, job_id)
        assert job.status == "failed" and "could not be written" in job.error_reason and job.result is None


def test_a_study_resubmitted_by_a_second_attempt_makes_each_cell_once(lab_any, client, users, h1_capture):
    """The submit phase dies after two of its children (its worker was lost); the reaper re-queues the
    study; the new attempt's submit phase makes only the missing cells, and the stale attempt, if it
    wakes up and goes on submitting, makes none."""
    from workers.kinds import study
    from workers.registry import get_kind
    from workers.runner import JobCancelled, JobContext, _claim

    params = {"subject": "H1", "prostheses": ["otto-7e7", "rcm-hdp"], "speeds_mps": [1.0],
              "controllers": ["position", "ann"], "duration_s": 8.0, "rig": "ideal"}
    job_id, token_a = _queued("study", params, users.ids["clinician"])
    assert _claim(job_id, token_a) is not None
    p = get_kind("study").params(**params)
    ctx_a = JobContext(job_id, token_a, "study", users.ids["clinician"])
    specs = study.child_specs(ctx_a, p)
    assert len(specs) == 4
    for i, (kind, child) in enumerate(specs[:2]):  # attempt A made two cells, then its worker died
        assert ctx_a.submit_child(kind, child, key=study.cell_key(i, kind, child)) is not None

    token_b = _supersede(job_id)
    assert _claim(job_id, token_b) is not None
    study.submit(JobContext(job_id, token_b, "study", users.ids["clinician"]), p)
    with pytest.raises(JobCancelled):  # the stale attempt goes on where it stopped: refused
        kind, child = specs[2]
        ctx_a.submit_child(kind, child, key=study.cell_key(2, kind, child))
    with session_scope() as db:
        kids = list(db.execute(select(Job.child_key, Job.params).where(Job.parent_id == job_id).order_by(Job.id)))
    assert len(kids) == 4 and len({k.child_key for k in kids}) == 4
    assert [k.params["prosthesis"] for k in kids] == [c["prosthesis"] for _, c in specs]

    # the same cell asked for twice by the holding attempt (two threads, say) is made once
    ctx_b = JobContext(job_id, token_b, "study", users.ids["clinician"])
    assert ctx_b.submit_child(*specs[0], key=study.cell_key(0, *specs[0])) is None
    with session_scope() as db:
        assert db.scalar(select(func.count()).select_from(Job).where(Job.parent_id == job_id)) == 4


def test_the_database_refuses_a_second_child_for_one_cell(lab_any):
    from sqlalchemy.exc import IntegrityError

    from backend.services.jobs import create_job

    parent, _ = _queued("noop", {})
    with session_scope() as db:
        create_job(db, "noop", {}, user_id=None, parent_id=parent, child_key="cell-0")
    with pytest.raises(IntegrityError):
        with session_scope() as db:
            create_job(db, "noop", {}, user_id=None, parent_id=parent, child_key="cell-0")
    with session_scope() as db:  # another parent may use the same key, and keyless children are many
        other, _ = _queued("noop", {})
        create_job(db, "noop", {}, user_id=None, parent_id=other, child_key="cell-0")
        create_job(db, "noop", {}, user_id=None, parent_id=parent)
        create_job(db, "noop", {}, user_id=None, parent_id=parent)


def test_a_stale_attempt_that_stops_leaves_the_live_attempt_s_children_alone(lab_any):
    """The reaper gave a parent to a new attempt, which submitted a child; the old attempt then notices
    it lost the job and stops. It must not cancel the child the live attempt is waiting for."""
    from workers.runner import execute

    job_id, token = _queued("noop", {"sleep_s": 30, "steps": 1})
    out: list[str] = []
    t = threading.Thread(target=lambda: out.append(execute(job_id, token)), daemon=True)
    t.start()
    deadline = time.monotonic() + 20
    while True:
        with session_scope() as db:
            if db.get(Job, job_id).status == "running":
                break
        assert time.monotonic() < deadline
        time.sleep(0.05)
    _supersede(job_id)
    child, _ = _queued("noop", {}, parent_id=job_id)  # the live attempt's child
    t.join(timeout=20)
    assert out == ["superseded"]
    with session_scope() as db:
        kid = db.get(Job, child)
        assert kid.status == "queued" and not kid.cancel_requested
        assert db.get(Job, job_id).status == "queued"  # still the new attempt's
