"""Lists cost the same number of queries for 3 items as for 12 (no query per trial, job or subject)."""

from __future__ import annotations

from sqlalchemy import event


def _queries(fn):
    from backend.db.session import get_engine

    n = [0]

    def count(*_a):
        n[0] += 1

    event.listen(get_engine(), "before_cursor_execute", count)
    try:
        return fn(), n[0]
    finally:
        event.remove(get_engine(), "before_cursor_execute", count)


def _add(code: str, k: int) -> None:
    """A subject with k trials, each with an analysis job that has a child job."""
    from backend.db.models import Job, Subject, Trial
    from backend.db.session import session_scope

    with session_scope() as db:
        s = Subject(code=code, group="able-bodied")
        db.add(s)
        db.flush()
        for _ in range(k):
            j = Job(kind="analyze", params={}, status="succeeded")
            db.add(j)
            db.flush()
            db.add(Job(kind="noop", params={}, status="queued", parent_id=j.id))
            db.add(Trial(subject_id=s.id, source="capture", analysis_job_id=j.id))


def test_trial_job_and_subject_lists_make_no_query_per_item(client, users, sqlite_lab):
    h = users.h("admin")
    client.get("/api/v1/auth/me", headers=h)  # the token's last use is recorded once, not in the counts below
    _add("Q3", 3)
    counts = []
    for code, k in (("Q3", 3), ("Q12", 9)):
        if code == "Q12":
            _add(code, k)
        trials, nt = _queries(lambda: client.get("/api/v1/trials", headers=h))
        jobs, nj = _queries(lambda: client.get("/api/v1/jobs", headers=h))
        subjects, ns = _queries(lambda: client.get("/api/v1/subjects", headers=h))
        counts.append((nt, nj, ns))
    assert counts[0] == counts[1], counts
    assert trials.json()["total"] == 12
    assert all(t["analysis_status"] == "succeeded" and t["subject_code"] in ("Q3", "Q12")
               for t in trials.json()["items"])
    parents = [j for j in jobs.json()["items"] if j["kind"] == "analyze"]
    assert len(parents) == 12 and all(len(j["children"]) == 1 for j in parents)
    by_code = {s["code"]: s["trials"] for s in subjects.json()["items"]}
    assert by_code["Q3"] == 3 and by_code["Q12"] == 9
