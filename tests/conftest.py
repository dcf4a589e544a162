"""Shared fixtures: a fresh lab (database, store, broker) per test, on SQLite or PostgreSQL,
users of every role with tokens, and a real Celery worker process.

PostgreSQL and Redis come from ``GSE_TEST_POSTGRES_URL`` / ``GSE_TEST_REDIS_URL``, which the
test command (``scripts/test``) sets after starting both servers. When they are missing the
tests that need them are skipped with that reason — unless ``GSE_TEST_REQUIRE_ALL=1`` (set by
``scripts/test`` and CI), which turns the skip into a failure.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PG_URL = os.environ.get("GSE_TEST_POSTGRES_URL")
REDIS_URL = os.environ.get("GSE_TEST_REDIS_URL")
REQUIRE_ALL = os.environ.get("GSE_TEST_REQUIRE_ALL") == "1"


def need(condition: bool, reason: str) -> None:
    if condition:
        return
    if REQUIRE_ALL:
        pytest.fail(f"required service missing: {reason}")
    pytest.skip(reason)


def _fresh_pg_database() -> str:
    """Create an empty database on the test server; returns its URL."""
    import psycopg

    name = f"gse_test_{uuid.uuid4().hex[:10]}"
    with psycopg.connect(PG_URL, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    base, _, _ = PG_URL.rpartition("/")
    return f"{base}/{name}"


def _drop_pg_database(url: str) -> None:
    import psycopg

    name = url.rpartition("/")[2]
    with psycopg.connect(PG_URL, autocommit=True) as conn:
        conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


@dataclass
class Lab:
    """One isolated lab: its environment, and helpers to reach it."""

    data_dir: Path
    database_url: str
    broker_url: str
    env: dict[str, str] = field(default_factory=dict)
    backend: str = "sqlite"

    def apply(self) -> None:
        os.environ.update(self.env)
        from backend.db.session import dispose_all
        from backend.settings import reset_settings_cache
        from backend.storage import reset_stores

        reset_settings_cache()
        reset_stores()
        dispose_all()
        from workers.celery_app import app, configure

        configure(app)


def make_lab(tmp_path: Path, backend: str = "sqlite", broker: str = "sqlite") -> Lab:
    data_dir = tmp_path / "var"
    data_dir.mkdir(parents=True, exist_ok=True)
    if backend == "postgres":
        need(bool(PG_URL), "GSE_TEST_POSTGRES_URL is not set (scripts/test starts PostgreSQL)")
        db_url = _fresh_pg_database()
    else:
        db_url = f"sqlite:///{data_dir / 'gse.db'}"
    if broker == "redis":
        need(bool(REDIS_URL), "GSE_TEST_REDIS_URL is not set (scripts/test starts Redis)")
        import redis

        db_index = int(uuid.uuid4().int % 14) + 1
        broker_url = f"{REDIS_URL.rstrip('/')}/{db_index}"
        redis.Redis.from_url(broker_url).flushdb()
    else:
        broker_url = f"sqla+sqlite:///{data_dir / 'broker.db'}"
    env = {"GSE_DATA_DIR": str(data_dir), "GSE_DATABASE_URL": db_url, "GSE_BROKER_URL": broker_url,
           "GSE_ARTIFACT_URL": str(data_dir / "artifacts"), "GSE_SECRET_KEY": "test-secret",
           "GSE_JOB_HEARTBEAT_S": "0.5", "GSE_JOB_STALE_AFTER_S": "3", "GSE_REAPER_INTERVAL_S": "0.5"}
    return Lab(data_dir=data_dir, database_url=db_url, broker_url=broker_url, env=env, backend=backend)


@pytest.fixture(params=["sqlite", "postgres"])
def lab(request, tmp_path, monkeypatch):
    """A migrated, seeded lab on SQLite and on PostgreSQL."""
    yield from _lab(request.param, "sqlite", tmp_path, monkeypatch)


@pytest.fixture
def sqlite_lab(tmp_path, monkeypatch):
    yield from _lab("sqlite", "sqlite", tmp_path, monkeypatch)


@pytest.fixture
def redis_lab(tmp_path, monkeypatch):
    """SQLite database, Redis broker."""
    yield from _lab("sqlite", "redis", tmp_path, monkeypatch)


@pytest.fixture
def postgres_redis_lab(tmp_path, monkeypatch):
    """The scale-out configuration: PostgreSQL and Redis."""
    yield from _lab("postgres", "redis", tmp_path, monkeypatch)


def _lab(backend: str, broker: str, tmp_path, monkeypatch):
    lab = make_lab(tmp_path, backend, broker)
    for k, v in lab.env.items():
        monkeypatch.setenv(k, v)
    lab.apply()
    from backend.db import migrate
    from backend.db.session import dispose_all, session_scope
    from backend.services.seed import seed_all

    migrate.upgrade(lab.database_url)
    with session_scope() as db:
        seed_all(db)
    yield lab
    dispose_all()
    if backend == "postgres":
        _drop_pg_database(lab.database_url)


@dataclass
class Users:
    tokens: dict[str, str]
    ids: dict[str, int]

    def h(self, role: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.tokens[role]}"}


@pytest.fixture
def users(lab_any):
    from backend.auth import create_user, issue_token
    from backend.db.session import session_scope

    tokens, ids = {}, {}
    with session_scope() as db:
        for role in ("viewer", "clinician", "researcher", "admin"):
            u = create_user(db, f"{role}@test.lab", role, f"{role}-password")
            _tok, raw = issue_token(db, u, name="test")
            tokens[role], ids[role] = raw, u.id
    return Users(tokens, ids)


def pytest_generate_tests(metafunc):
    # Tests that only ask for client/users/worker run on SQLite and on PostgreSQL.
    named = [f for f in metafunc.fixturenames if f == "lab" or f.endswith("_lab")]
    if "lab_any" in metafunc.fixturenames and not named:
        metafunc.parametrize("lab_any", ["sqlite", "postgres"], indirect=True)


@pytest.fixture
def lab_any(request, tmp_path, monkeypatch):
    """The lab the test asked for by name, else one per database backend."""
    for name in request.fixturenames:
        if name == "lab" or name.endswith("_lab"):
            value = request.getfixturevalue(name)
            yield value[0] if isinstance(value, tuple) else value
            return
    yield from _lab(getattr(request, "param", "sqlite"), "sqlite", tmp_path, monkeypatch)


@pytest.fixture
def client(lab_any):
    from fastapi.testclient import TestClient

    from backend.app import create_app

    with TestClient(create_app()) as c:
        yield c


class WorkerProcess:
    def __init__(self, lab: Lab, queues: str = "short,long", concurrency: int = 1, log_path: Path | None = None,
                 module: str = "backend.cli", env: dict[str, str] | None = None):
        self.lab = lab
        self.log_path = log_path or (lab.data_dir / f"worker-{uuid.uuid4().hex[:6]}.log")
        env = {**os.environ, **lab.env, "PYTHONUNBUFFERED": "1", **(env or {})}
        self.proc = subprocess.Popen([sys.executable, "-m", module, "worker", "--queues", queues,
                                      "--concurrency", str(concurrency), "--loglevel", "info"],
                                     cwd=ROOT, env=env, stdout=open(self.log_path, "wb"), stderr=subprocess.STDOUT,
                                     start_new_session=True)
        self.wait_ready()

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def wait_ready(self, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"worker exited with {self.proc.returncode}:\n{self.log()[-3000:]}")
            if " ready." in self.log():
                return
            time.sleep(0.1)
        raise RuntimeError(f"worker not ready after {timeout} s:\n{self.log()[-3000:]}")

    def kill(self, sig: int = signal.SIGKILL) -> None:
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(timeout=10)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.kill(signal.SIGTERM)


_LIVE_WORKERS: list[WorkerProcess] = []  # the workers of the running test, whose logs a timed-out wait shows


@pytest.fixture
def start_worker(lab_any):
    started: list[WorkerProcess] = []

    def _start(**kw) -> WorkerProcess:
        w = WorkerProcess(lab_any, **kw)
        started.append(w)
        _LIVE_WORKERS.append(w)
        return w

    yield _start
    for w in started:
        w.stop()
        _LIVE_WORKERS.remove(w)


@pytest.fixture
def worker(start_worker):
    return start_worker()


def wait_job(client, headers, job_id: int, timeout: float = 60.0, until=("succeeded", "failed", "cancelled")) -> dict:
    deadline = time.monotonic() + timeout
    while True:
        j = client.get(f"/api/v1/jobs/{job_id}", headers=headers).json()
        if j["status"] in until:
            return j
        if time.monotonic() > deadline:
            logs = "".join(f"\n--- worker {w.proc.pid} (exit {w.proc.poll()}), last of {w.log_path.name}:\n"
                           f"{w.log()[-4000:]}" for w in _LIVE_WORKERS)
            raise AssertionError(f"job {job_id} still {j['status']} after {timeout} s: {j}{logs}")
        time.sleep(0.05)


def upload_capture(client, users, folder: Path, subject: str = "H1", speed_mps: float = 1.0,
                   duration_s: float = 20.0, seed: int = 11) -> dict:
    """A synthetic walk of a demo subject uploaded as a clinician's C3D capture; the trial document."""
    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    path = Path(folder) / f"{subject}_{speed_mps:.1f}mps.c3d"
    write_c3d(synth_walk(demo_subject(subject), speed_mps, duration_s, seed=seed), path)
    sid = client.get(f"/api/v1/subjects?code={subject}", headers=users.h("viewer")).json()["items"][0]["id"]
    r = client.post("/api/v1/trials", data={"subject_id": str(sid), "speed_mps": str(speed_mps)},
                    files=[("file", (path.name, path.read_bytes(), "application/octet-stream"))],
                    headers=users.h("clinician"))
    assert r.status_code == 201, r.text
    return r.json()
