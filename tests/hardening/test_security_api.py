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


# --- 3. tracebacks and server paths went to every reader -------------------------------------------

def test_a_failed_job_shows_its_reason_to_all_and_its_traceback_to_admins_only(client, users):
    from backend.db.models import utcnow

    with session_scope() as db:
        job = Job(kind="noop", queue="short", params={}, status="failed", submitted_by=users.ids["viewer"],
                  finished_at=utcnow(), error_reason="cannot read /tmp/gse-upload-x1y2/H1.c3d: bad header",
                  error_detail='Traceback (most recent call last):\n  File "/work/lab/gse/io/_c3d.py", line 1')
        db.add(job)
        db.flush()
        jid = job.id
    viewer = client.get(f"/api/v1/jobs/{jid}", headers=users.h("viewer")).json()
    assert viewer["error"]["detail"] == "" and "Traceback" not in json.dumps(viewer)
    assert viewer["error"]["reason"] == "cannot read …/H1.c3d: bad header"
    admin = client.get(f"/api/v1/jobs/{jid}", headers=users.h("admin")).json()
    assert admin["error"]["detail"].startswith("Traceback")


def test_the_runner_keeps_server_paths_out_of_the_reason(client, users):
    """A kind that fails on a missing file: the stored reason names the file, not the folder."""
    from workers.runner import JobContext, _fail
    from backend.db.models import utcnow

    with session_scope() as db:
        job = Job(kind="noop", queue="short", params={}, status="running", submitted_by=users.ids["admin"],
                  attempt_token="t" * 32, started_at=utcnow())
        db.add(job)
        db.flush()
        jid = job.id
    ctx = JobContext(jid, "t" * 32, "noop", users.ids["admin"])
    _fail(ctx, "[Errno 2] No such file or directory: '/var/lib/gse/store/trials/ab/streams/markers.parquet'",
          "Traceback …")
    doc = client.get(f"/api/v1/jobs/{jid}", headers=users.h("viewer")).json()
    assert doc["status"] == "failed" and "/var/lib" not in json.dumps(doc) and "markers.parquet" in doc["error"]["reason"]
    log = client.get(f"/api/v1/jobs/{jid}/log", headers=users.h("viewer")).json()
    assert "/var/lib" not in json.dumps(log)


def test_an_unreadable_upload_names_the_problem_not_the_temporary_folder(client, users):
    r = client.post("/api/v1/trials", data={"subject_id": "1"}, headers=users.h("clinician"),
                    files=[("file", ("walk.c3d", b"not a c3d file at all" * 50, "application/octet-stream"))])
    assert r.status_code in (415, 422), r.text
    assert "walk.c3d" in r.text or "c3d" in r.text.lower()
    import tempfile

    assert tempfile.gettempdir() not in r.text and "/tmp/" not in r.text and "Traceback" not in r.text


# --- 6. every 5xx is problem+json with a request id; the connection survives it ---------------------

def _serve(app):
    import socket
    import threading
    import time

    import uvicorn

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="critical", lifespan="off"))
    t = threading.Thread(target=server.run, daemon=True)
    t.start()
    deadline = time.monotonic() + 20
    while not server.started:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    return server, port


def _read_response(sock) -> tuple[bytes, bytes]:
    buf = b""
    while b"\r\n\r\n" not in buf:
        chunk = sock.recv(65536)
        if not chunk:
            return buf, b""
        buf += chunk
    head, _, body = buf.partition(b"\r\n\r\n")
    length = int(next(ln.split(b":", 1)[1] for ln in head.split(b"\r\n") if ln.lower().startswith(b"content-length")))
    while len(body) < length:
        chunk = sock.recv(65536)
        if not chunk:
            break
        body += chunk
    return head, body


def test_a_500_is_a_problem_with_a_request_id_and_keeps_the_connection(lab_any):
    import socket

    from backend.app import create_app

    app = create_app()

    @app.get("/api/v1/test-boom")  # an unhandled bug in an endpoint, as the listed 500s were
    def boom():
        raise RuntimeError("a bug at /work/lab/secret/place.py")

    server, port = _serve(app)
    try:
        sock = socket.create_connection(("127.0.0.1", port), timeout=10)
        sock.sendall(b"GET /api/v1/test-boom HTTP/1.1\r\nHost: x\r\nX-Request-ID: probe-42\r\n\r\n")
        head, body = _read_response(sock)
        assert head.startswith(b"HTTP/1.1 500"), head
        assert b"application/problem+json" in head and b"x-request-id: probe-42" in head.lower()
        doc = json.loads(body)
        assert doc["status"] == 500 and doc["request_id"] == "probe-42" and "probe-42" in doc["detail"]
        assert "secret" not in body.decode() and "Traceback" not in body.decode()
        sock.sendall(b"GET /health HTTP/1.1\r\nHost: x\r\n\r\n")  # the same keep-alive connection
        head, body = _read_response(sock)
        assert head.startswith(b"HTTP/1.1 200"), head
        sock.close()
    finally:
        server.should_exit = True


def _log_in(client, role):
    import re

    token = re.search(r'name="login_csrf" value="([^"]+)"', client.get("/login").text).group(1)
    r = client.post("/login", data={"email": f"{role}@test.lab", "password": f"{role}-password", "next": "/",
                                    "login_csrf": token},
                    follow_redirects=False)
    assert r.status_code == 303, r.text


def _recording(seconds=3.0):
    from gse.synth import demo_subject, synth_walk

    return synth_walk(demo_subject("H1"), 1.0, seconds, seed=5)


def _csv_with_meta(tmp_path, line: str) -> bytes:
    from gse.io import write_csv

    path = tmp_path / "walk.csv"
    write_csv(_recording(), path)
    key = line.split("=", 1)[0]
    lines = [ln for ln in path.read_text().splitlines() if not ln.startswith(key + "=")]
    lines.insert(1, line)
    return ("\n".join(lines) + "\n").encode()


def _subject_id(client, users) -> int:
    return client.get("/api/v1/subjects", params={"code": "H1"}, headers=users.h("viewer")).json()["items"][0]["id"]


def _trials() -> int:
    from backend.db.models import Trial

    with session_scope() as db:
        return db.scalar(select(func.count()).select_from(Trial))


@pytest.mark.parametrize("meta", ['speed_mps="fast"', "speed_mps=[1, 2]", "speed_mps=-3", "speed_mps=Infinity",
                                  "speed_mps=0", "speed_mps=true"])
def test_a_csv_whose_metadata_speed_is_not_a_speed_is_a_clear_422(client, users, tmp_path, meta):
    from backend.services.seed import seed_all

    with session_scope() as db:
        seed_all(db)
    before = _trials()
    body = _csv_with_meta(tmp_path, f"# meta {meta}")
    r = client.post("/api/v1/trials", data={"subject_id": str(_subject_id(client, users))}, headers=users.h("clinician"),
                    files=[("file", ("walk.csv", body, "text/csv"))])
    assert r.status_code == 422, r.text[:300]
    assert "speed_mps" in r.json()["detail"]
    assert _trials() == before
    # the form's value wins over the file's
    ok = client.post("/api/v1/trials", data={"subject_id": str(_subject_id(client, users)), "speed_mps": "1.1"},
                     headers=users.h("clinician"), files=[("file", ("walk.csv", body, "text/csv"))])
    assert ok.status_code == 201 and ok.json()["speed_mps"] == 1.1


def test_5000_deep_json_in_csv_metadata_is_a_clear_422(client, users, tmp_path):
    from backend.services.seed import seed_all

    with session_scope() as db:
        seed_all(db)
    body = _csv_with_meta(tmp_path, "# meta notes=" + "[" * 5000 + "]" * 5000)
    r = client.post("/api/v1/trials", data={"subject_id": str(_subject_id(client, users))}, headers=users.h("clinician"),
                    files=[("file", ("walk.csv", body, "text/csv"))])
    assert r.status_code == 422 and "nested too deeply" in r.text, r.text[:500]


def test_a_c3d_whose_metadata_speed_is_negative_is_refused(client, users, tmp_path):
    from backend.services.seed import seed_all
    from gse.io import read_c3d, write_c3d

    with session_scope() as db:
        seed_all(db)
    rec = _recording()
    rec.meta["speed_mps"] = -3.0
    path = tmp_path / "neg.c3d"
    write_c3d(rec, path)
    if read_c3d(path).meta.get("speed_mps") != -3.0:
        pytest.fail("write_c3d does not carry speed_mps; this test needs a C3D that does")
    r = client.post("/api/v1/trials", data={"subject_id": str(_subject_id(client, users))}, headers=users.h("clinician"),
                    files=[("file", ("neg.c3d", path.read_bytes(), "application/octet-stream"))])
    assert r.status_code == 422 and "speed_mps" in r.json()["detail"], r.text[:300]


def test_the_subjects_page_survives_a_trial_whose_analysis_is_null(client, users, tmp_path):
    from backend.db.models import Trial
    from backend.services.seed import seed_all

    with session_scope() as db:
        seed_all(db)
    body = _csv_with_meta(tmp_path, "# meta speed_mps=1.0")
    r = client.post("/api/v1/trials", data={"subject_id": str(_subject_id(client, users))}, headers=users.h("clinician"),
                    files=[("file", ("walk.csv", body, "text/csv"))])
    assert r.status_code == 201, r.text[:300]
    with session_scope() as db:
        t = db.get(Trial, r.json()["id"])
        t.analysis = None  # stored as JSON null: "IS NOT NULL" in SQL, None in Python
    _log_in(client, "viewer")
    page = client.get("/subjects")
    assert page.status_code == 200 and "H1" in page.text
    assert client.get("/subjects").status_code == 200  # and stays working


def test_a_huge_page_offset_is_a_422_not_a_500(client, users):
    _log_in(client, "viewer")
    for path in ("/jobs", "/trials"):
        r = client.get(path, params={"offset": 2**63}, headers={"accept": "text/html"})
        assert r.status_code == 422, (path, r.status_code)
    r = client.get("/api/v1/jobs", params={"offset": 2**63}, headers=users.h("viewer"))
    assert r.status_code == 422


def test_a_sim_source_that_is_a_number_is_refused_and_a_stored_one_shows(client, users):
    from backend.db.models import Prosthesis
    from backend.services.seed import seed_all

    with session_scope() as db:
        seed_all(db)
    h = users.h("researcher")
    r = client.patch("/api/v1/prostheses/otto-7e7",
                     json={"sim": {"hip_stiffness_nm_per_rad": {"value": 1, "source": 42}}}, headers=h)
    assert r.status_code == 422 and "source must be text" in json.dumps(r.json()), r.text
    assert r.json()["errors"][0]["loc"] == ["body", "sim", "hip_stiffness_nm_per_rad"]
    with session_scope() as db:  # one stored before the check existed
        p = db.scalar(select(Prosthesis).where(Prosthesis.slug == "otto-7e7"))
        p.sim = {**p.sim, "hip_x": {"value": 1, "source": 42}}
    _log_in(client, "researcher")
    page = client.get("/prostheses/otto-7e7")
    assert page.status_code == 200 and "hip_x" in page.text
    assert client.get("/api/v1/prostheses/otto-7e7", headers=h).status_code == 200


def test_two_requests_creating_one_slug_get_201_and_409(client, users):
    import concurrent.futures
    import threading

    h = users.h("researcher")
    for attempt in range(5):
        barrier = threading.Barrier(4)

        def create(_):
            barrier.wait()
            return client.post("/api/v1/prostheses", headers=h,
                               json={"slug": f"race-{attempt}", "name": "Race", "component": "hip"}).status_code

        with concurrent.futures.ThreadPoolExecutor(4) as pool:
            codes = sorted(pool.map(create, range(4)))
        assert codes == [201, 409, 409, 409], codes


# --- 4. a cancelled noop ran to the end and ended succeeded ---------------------------------------

def _queued_job(params, kind="noop", user_id=None) -> tuple[int, str]:
    from backend.services.jobs import create_job

    with session_scope() as db:
        job = create_job(db, kind, params, user_id=user_id)
        return job.id, job.attempt_token


def _cancel_later(job_id: int, after_s: float):
    import threading
    import time

    from backend.services.jobs import cancel

    def go():
        time.sleep(after_s)
        with session_scope() as db:
            cancel(db, db.get(Job, job_id))

    t = threading.Thread(target=go, daemon=True)
    t.start()
    return t


def test_a_one_step_hour_long_noop_stops_within_2_s_of_cancel(lab_any):
    import time

    from workers.runner import execute

    job_id, token = _queued_job({"sleep_s": 3600, "steps": 1})
    _cancel_later(job_id, 0.5)
    t0 = time.monotonic()
    assert execute(job_id, token) == "cancelled"
    assert time.monotonic() - t0 < 0.5 + 2.0
    with session_scope() as db:
        job = db.get(Job, job_id)
        assert job.status == "cancelled" and job.result is None


def test_a_kind_that_never_checks_for_cancel_is_stopped_within_2_s(lab_any):
    """The runner's watch interrupts a loop that never calls ctx.check_cancel()."""
    import time

    from backend.db.models import utcnow
    from workers.runner import JobCancelled, JobWatch

    with session_scope() as db:
        job = Job(kind="noop", queue="short", params={}, status="running", attempt_token="w" * 32,
                  started_at=utcnow())
        db.add(job)
        db.flush()
        job_id = job.id
    watch = JobWatch(job_id, "w" * 32)
    watch.start()
    _cancel_later(job_id, 0.3)
    t0 = time.monotonic()
    with pytest.raises(JobCancelled):
        try:
            while time.monotonic() - t0 < 30:
                sum(range(1000))  # busy Python work that never looks at the job
        finally:
            watch.disarm()
    assert time.monotonic() - t0 < 0.3 + 2.0
    time.sleep(0.6)  # disarmed: nothing more is raised here
    watch.stop()


def test_a_job_asked_to_stop_never_ends_succeeded(lab_any):
    from workers.runner import JobContext, _claim, _finish

    job_id, token = _queued_job({})
    assert _claim(job_id, token) is not None
    with session_scope() as db:
        db.get(Job, job_id).cancel_requested = True
    assert _finish(JobContext(job_id, token, "noop", None), "succeeded", result={}) is False
    with session_scope() as db:
        assert db.get(Job, job_id).status == "running"


# --- 5. login: account enumeration by timing, no throttling ----------------------------------------

def _api_login(client, email, password):
    import time

    t0 = time.perf_counter()
    r = client.post("/api/v1/auth/login", json={"email": email, "password": password})
    return r, time.perf_counter() - t0


def test_an_unknown_email_costs_a_password_verification_too(client, users):
    known = sorted(_api_login(client, "viewer@test.lab", "wrong-password-1")[1] for _ in range(3))[1]
    unknown = sorted(_api_login(client, f"nobody{i}@test.lab", "wrong-password-1")[1] for i in range(3))[1]
    # Before: 0.01 s against 0.55–1.2 s. Both now verify one Argon2 hash.
    assert unknown > 0.5 * known, (unknown, known)


def test_ten_wrong_passwords_then_the_right_one_is_throttled_and_audited(client, users):
    from backend.db.models import AuditEvent

    codes = [_api_login(client, "clinician@test.lab", f"wrong-{i}-password")[0].status_code for i in range(10)]
    assert codes[:5] == [401] * 5 and 429 in codes[5:], codes
    right, _ = _api_login(client, "clinician@test.lab", "clinician-password")
    assert right.status_code == 429 and int(right.headers["retry-after"]) >= 1
    assert right.headers["content-type"].startswith("application/problem+json")
    # another account from another address is not held back by it
    with session_scope() as db:
        actions = [a for (a,) in db.execute(select(AuditEvent.action).where(AuditEvent.action.like("login%")))]
    assert actions.count("login_failed") == 5 + codes[5:].count(401) and "login_throttled" in actions


def test_the_back_off_grows_and_a_success_clears_it():
    from backend.auth import LoginThrottle

    t = LoginThrottle()
    for _ in range(5):
        t.failed("a@x", "1.2.3.4")
    assert t.wait_s("a@x", "9.9.9.9") > 0.9  # 2^0 s after the 5th failure, per account
    t.failed("a@x", "1.2.3.4")
    assert t.wait_s("a@x", "9.9.9.9") > 1.9  # then 2 s, 4 s, …
    assert t.wait_s("b@x", "9.9.9.9") == 0.0
    t.succeeded("a@x")
    assert t.wait_s("a@x", "9.9.9.9") == 0.0
    for i in range(20):
        t.failed(f"u{i}@x", "5.6.7.8")
    assert t.wait_s("new@x", "5.6.7.8") > 0.9  # per client address, across accounts


# --- 9. login CSRF ----------------------------------------------------------------------------------

def test_the_login_form_needs_its_csrf_token(client, users):
    r = client.post("/login", data={"email": "viewer@test.lab", "password": "viewer-password", "next": "/"},
                    follow_redirects=False)
    assert r.status_code == 403 and "gse_session" not in r.cookies
    _log_in(client, "viewer")  # with the token from the form: logged in
    assert client.get("/account").status_code == 200


# --- 9. data folder permissions, CLI audit rows, the last admin ------------------------------------

def test_the_data_folder_is_0700_and_its_files_0600(tmp_path):
    import os
    import stat
    import subprocess
    import sys

    from tests.conftest import ROOT

    env = {k: v for k, v in os.environ.items() if not k.startswith("GSE_")}
    env.update({"GSE_DATA_DIR": str(tmp_path / "var"), "PYTHONPATH": str(ROOT)})
    setup = ("from backend.app import create_app; from backend.db import migrate; create_app(); migrate.upgrade();"
             "from backend.settings import get_settings; get_settings().resolved_secret_key();"
             "from workers.runner import send")
    r = subprocess.run([sys.executable, "-c", setup], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run([sys.executable, "-m", "backend.cli", "user", "create", "ops@x.lab", "--role", "admin"],
                       cwd=ROOT, env=env, input="ops-password-1\n", capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    var = tmp_path / "var"
    assert stat.S_IMODE(var.stat().st_mode) == 0o700
    files = [p for p in var.rglob("*") if p.is_file()]
    assert any(p.name == "gse.db" for p in files)
    loose = {str(p.relative_to(var)): oct(stat.S_IMODE(p.stat().st_mode)) for p in files
             if stat.S_IMODE(p.stat().st_mode) & 0o077}
    assert loose == {}


def test_users_and_tokens_made_from_the_cli_leave_audit_rows(lab_any):
    import os
    import subprocess
    import sys

    from backend.db.models import AuditEvent
    from tests.conftest import ROOT

    env = {**os.environ, **lab_any.env}
    r = subprocess.run([sys.executable, "-m", "backend.cli", "user", "create", "cli@x.lab", "--role", "researcher"],
                       cwd=ROOT, env=env, input="cli-password-1\n", capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run([sys.executable, "-m", "backend.cli", "token", "create", "cli@x.lab"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    with session_scope() as db:
        rows = [(a.action, a.entity, a.detail.get("via"), a.actor) for a in db.scalars(select(AuditEvent))]
    assert ("create", "user", "cli") in [r[:3] for r in rows] and ("create", "token", "cli") in [r[:3] for r in rows]
    assert all(r[3].startswith("cli:") for r in rows if r[2] == "cli")


def test_the_last_active_admin_cannot_demote_or_disable_itself(client, users):
    h = users.h("admin")
    me = users.ids["admin"]
    r = client.patch(f"/api/v1/users/{me}", json={"role": "viewer"}, headers=h)
    assert r.status_code == 409 and "last active admin" in r.json()["detail"]
    assert client.patch(f"/api/v1/users/{me}", json={"active": False}, headers=h).status_code == 409
    assert client.get("/api/v1/auth/me", headers=h).json()["role"] == "admin"
    other = users.ids["researcher"]
    assert client.patch(f"/api/v1/users/{other}", json={"role": "admin"}, headers=h).status_code == 200
    assert client.patch(f"/api/v1/users/{me}", json={"role": "viewer"}, headers=h).status_code == 200
