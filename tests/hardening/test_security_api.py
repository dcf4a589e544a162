"""Issue 15's API findings, each as it was seen by the probe: who may queue work and how much, job
errors without tracebacks, reused Idempotency-Keys, 5xx as problem documents, and the login."""

from __future__ import annotations

import json

import pytest
from sqlalchemy import func, select

from backend.db.models import Job
from backend.db.session import session_scope


def _jobs() -> int:
    with session_scope() as db:
        return db.scalar(select(func.count()).select_from(Job))


def _post_job(client, h, params, kind="noop", **headers):
    return client.post("/api/v1/jobs", json={"kind": kind, "params": params}, headers={**h, **headers})


# --- 2. a viewer could queue ≈ 10,100 hour-long jobs with one request ----------------------------

def test_noop_is_for_admins_only(client, users):
    for role in ("viewer", "clinician", "researcher"):
        r = _post_job(client, users.h(role), {"sleep_s": 3600})
        assert r.status_code == 403, (role, r.text)
    assert _jobs() == 0
    assert _post_job(client, users.h("admin"), {}).status_code == 201


def test_one_request_creates_a_bounded_number_of_jobs(client, users):
    h = users.h("admin")
    wide = {"children": [{"children": [{"sleep_s": 3600}] * 100}] * 100}  # 10,101 jobs asked for
    r = _post_job(client, h, wide)
    assert r.status_code == 422 and "at most 200" in json.dumps(r.json()), r.text
    ok = {"children": [{"children": [{}] * 9}] * 10}  # 1 + 10 + 90 = 101 jobs
    assert _post_job(client, h, ok).status_code == 201
    assert _jobs() == 1  # the children are created by the worker, within the bound


def test_children_are_validated_at_submission_naming_the_parameter(client, users):
    h = users.h("admin")
    r = _post_job(client, h, {"children": [{"message": "fine"}, {"steps": 0}]})
    assert r.status_code == 422
    assert "children[1].steps" in json.dumps(r.json()), r.text
    r = _post_job(client, h, {"children": [{"stepz": 3}]})
    assert r.status_code == 422 and "children[0].stepz" in json.dumps(r.json())
    assert "Traceback" not in r.text
    assert _jobs() == 0


def test_900_deep_child_params_are_a_clear_422(client, users):
    deep = '{"children": [' * 450 + "{}" + "]}" * 450  # 900 levels of JSON
    r = client.post("/api/v1/jobs", content='{"kind": "noop", "params": ' + deep + "}",
                    headers={**users.h("admin"), "content-type": "application/json"})
    assert r.status_code == 422, r.text[:300]
    assert "nested too deeply" in r.text or "levels deep" in r.text
    assert _jobs() == 0


def test_a_user_may_have_a_bounded_number_of_queued_jobs(client, users, monkeypatch):
    from backend.settings import reset_settings_cache

    monkeypatch.setenv("GSE_MAX_QUEUED_JOBS_PER_USER", "3")
    reset_settings_cache()
    try:
        h = users.h("admin")
        for _ in range(3):
            assert _post_job(client, h, {}).status_code == 201  # no worker: they stay queued
        r = _post_job(client, h, {})
        assert r.status_code == 429 and r.headers.get("retry-after") and "3 jobs waiting" in r.json()["detail"]
        assert r.headers["content-type"].startswith("application/problem+json")
        assert _jobs() == 3
    finally:
        monkeypatch.delenv("GSE_MAX_QUEUED_JOBS_PER_USER")
        reset_settings_cache()


# --- 9. a reused Idempotency-Key with another body returned the old job silently ------------------

def test_a_reused_idempotency_key_with_a_different_body_is_422(client, users):
    h = users.h("admin")
    a = _post_job(client, h, {"message": "one"}, **{"Idempotency-Key": "key-1"})
    same = _post_job(client, h, {"message": "one"}, **{"Idempotency-Key": "key-1"})
    other = _post_job(client, h, {"message": "two"}, **{"Idempotency-Key": "key-1"})
    assert (a.status_code, same.status_code) == (201, 200) and same.json()["id"] == a.json()["id"]
    assert other.status_code == 422 and "Idempotency-Key" in other.json()["detail"]
    assert _jobs() == 1
