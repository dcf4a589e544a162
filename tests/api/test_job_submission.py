"""POST /jobs writes its two rows with prebuilt Core statements and reads a bearer token's user in
one Core statement (the job's start waits on both). These tests hold those paths to the ORM ones
every other route uses: the same job row as ``create_job`` writes, the same audit row as
``record``, the same refusals of bad tokens, the token's last use noted the same way."""

from __future__ import annotations

import datetime as dt

import pytest
from sqlalchemy import select, text, update

NOOP = {"kind": "noop", "params": {}}


def _row(db, job_id: int) -> dict:
    from backend.db.models import Job

    return db.execute(select(*Job.__table__.columns).where(Job.id == job_id)).one()._asdict()


def test_a_submitted_job_s_row_is_the_one_create_job_writes(client, users):
    from backend.db.models import Job
    from backend.db.session import session_scope
    from backend.services.jobs import create_job

    r = client.post("/api/v1/jobs", json=NOOP, headers=users.h("admin"))
    assert r.status_code == 201, r.text
    answer = r.json()
    with session_scope() as db:
        orm_id = create_job(db, "noop", {}, user_id=users.ids["admin"]).id
    with session_scope() as db:
        ours, orm = _row(db, answer["id"]), _row(db, orm_id)
        # NULL, not JSON null, where the ORM leaves a column out (a query on IS NULL sees both alike)
        nulls = dict(db.execute(text("SELECT id, result IS NULL FROM jobs WHERE id IN (:a, :b)"),
                                {"a": answer["id"], "b": orm_id}).all())
        assert db.get(Job, answer["id"]).status == "queued"
    differ = {k for k in ours if ours[k] != orm[k]}
    assert differ <= {"id", "attempt_token", "created_at", "enqueued_at"}, {k: (ours[k], orm[k]) for k in differ}
    assert nulls == {answer["id"]: True, orm_id: True} or nulls == {answer["id"]: 1, orm_id: 1}
    assert len(ours["attempt_token"]) == 32 and ours["attempt_token"] != orm["attempt_token"]
    # the answer is the row as committed
    assert answer["status"] == "queued" and answer["attempts"] == 0 and answer["children"] == []
    assert answer["params"] == ours["params"] and answer["queue"] == ours["queue"] == "short"
    assert answer["submitted_by"] == users.ids["admin"] and answer["parent_id"] is None
    assert dt.datetime.fromisoformat(answer["created_at"].replace("Z", "+00:00")) == ours["created_at"]
    assert client.get(f"/api/v1/jobs/{answer['id']}", headers=users.h("admin")).json() == answer


def test_a_submission_is_audited_like_any_other_change(client, users):
    from backend.db.models import AuditEvent
    from backend.db.session import session_scope

    job_id = client.post("/api/v1/jobs", json=NOOP, headers=users.h("admin")).json()["id"]
    with session_scope() as db:
        rows = db.scalars(select(AuditEvent).where(AuditEvent.entity == "job",
                                                   AuditEvent.entity_id == str(job_id))).all()
        assert [(a.action, a.actor, a.user_id, a.detail, a.ip) for a in rows] == [
            ("create", "admin@test.lab", users.ids["admin"], {"kind": "noop"}, "testclient")]
        assert abs((rows[0].at - dt.datetime.now(dt.timezone.utc)).total_seconds()) < 60


def test_a_refused_submission_leaves_no_rows(client, users):
    from backend.db.models import AuditEvent, Job
    from backend.db.session import session_scope

    h = users.h("admin")
    bad = client.post("/api/v1/jobs", json={"kind": "noop", "params": {"nope": 1}}, headers=h)
    unknown = client.post("/api/v1/jobs", json={"kind": "no-such-kind", "params": {}}, headers=h)
    assert bad.status_code == 422 and "nope" in bad.json()["detail"], bad.text
    assert unknown.status_code == 422, unknown.text
    with session_scope() as db:
        assert db.scalar(select(Job.id)) is None
        assert db.scalar(select(AuditEvent.id).where(AuditEvent.entity == "job")) is None


@pytest.mark.parametrize("case", ["unknown", "revoked", "expired", "user disabled", "other scheme"])
def test_post_jobs_refuses_a_bad_token_as_every_other_route_does(client, users, case):
    from backend.db.models import ApiToken, Job, User
    from backend.db.session import session_scope
    from backend.services.users import _sha256

    raw = users.tokens["researcher"]
    with session_scope() as db:
        if case == "revoked":
            db.execute(update(ApiToken).where(ApiToken.token_hash == _sha256(raw))
                       .values(revoked_at=dt.datetime.now(dt.timezone.utc)))
        elif case == "expired":
            db.execute(update(ApiToken).where(ApiToken.token_hash == _sha256(raw))
                       .values(expires_at=dt.datetime.now(dt.timezone.utc) - dt.timedelta(seconds=5)))
        elif case == "user disabled":
            db.execute(update(User).where(User.id == users.ids["researcher"]).values(active=False))
    header = {"unknown": f"Bearer {raw}x", "other scheme": f"Basic {raw}"}.get(case, f"Bearer {raw}")
    me = client.get("/api/v1/auth/me", headers={"Authorization": header})
    job = client.post("/api/v1/jobs", json=NOOP, headers={"Authorization": header})
    assert me.status_code == job.status_code == 401
    assert job.json()["detail"] == me.json()["detail"]
    assert job.headers.get("www-authenticate") == "Bearer"
    with session_scope() as db:
        assert db.scalar(select(Job.id)) is None


def test_a_submission_notes_the_token_s_last_use_once_a_minute(client, users):
    from backend.db.models import ApiToken
    from backend.db.session import session_scope
    from backend.services.users import _sha256

    by_hash = ApiToken.token_hash == _sha256(users.tokens["admin"])
    long_ago = dt.datetime.now(dt.timezone.utc) - dt.timedelta(minutes=5)
    with session_scope() as db:
        db.execute(update(ApiToken).where(by_hash).values(last_used_at=long_ago))
    assert client.post("/api/v1/jobs", json=NOOP, headers=users.h("admin")).status_code == 201
    with session_scope() as db:
        noted = db.scalar(select(ApiToken.last_used_at).where(by_hash))
    assert abs((noted - dt.datetime.now(dt.timezone.utc)).total_seconds()) < 30
    # within the minute a second submission writes nothing
    assert client.post("/api/v1/jobs", json=NOOP, headers=users.h("admin")).status_code == 201
    with session_scope() as db:
        assert db.scalar(select(ApiToken.last_used_at).where(by_hash)) == noted


def test_the_kinds_document_follows_the_registry_and_is_a_copy(client, users):
    from pydantic import BaseModel

    from backend.services.jobs import kinds_document
    from workers.registry import KINDS, JobKind, register

    listed = client.get("/api/v1/jobs/kinds", headers=users.h("viewer")).json()
    assert [k["kind"] for k in listed] == list(KINDS)
    assert listed[0]["params_schema"] == KINDS[listed[0]["kind"]].params.model_json_schema()
    first = kinds_document()
    first[0]["params_schema"]["title"] = "changed by a caller"
    assert kinds_document()[0]["params_schema"] == KINDS[first[0]["kind"]].params.model_json_schema()

    class Extra(BaseModel):
        depth_mm: float = 1.0

    register(JobKind(name="extra-test-kind", params=Extra, runner="workers.kinds.noop:run", queue="short",
                     min_role="admin", description="registered by a test"))
    try:
        again = client.get("/api/v1/jobs/kinds", headers=users.h("viewer")).json()
        assert again[-1]["kind"] == "extra-test-kind"
        assert again[-1]["params_schema"]["properties"]["depth_mm"]["default"] == 1.0
    finally:
        KINDS.pop("extra-test-kind")
    assert [k["kind"] for k in kinds_document()] == [k["kind"] for k in listed]
