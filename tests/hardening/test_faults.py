"""Faults, one test each, with no lost or corrupt records: the database goes away and comes back,
the broker goes away and comes back, the artifact store's disk fills up. (A killed worker is in
tests/jobs/test_jobs_reliability.py; an upload cut off mid-stream in test_hostile_input.py.)

The database and the broker are reached through a TCP proxy the test can cut, like a network
partition or a restarting server."""

from __future__ import annotations

import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest
from sqlalchemy import func, select

from tests.conftest import PG_URL, REDIS_URL, _lab, need, wait_job


class TcpProxy:
    def __init__(self, target_host: str, target_port: int):
        self.target = (target_host, target_port)
        probe = socket.socket()
        probe.bind(("127.0.0.1", 0))
        self.port = probe.getsockname()[1]
        probe.close()
        self.conns: list[socket.socket] = []
        self.listener: socket.socket | None = None
        self.lock = threading.Lock()

    def start(self) -> None:
        ls = socket.socket()
        ls.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        ls.bind(("127.0.0.1", self.port))
        ls.listen(64)
        self.listener = ls
        threading.Thread(target=self._accept, args=(ls,), daemon=True).start()

    def _accept(self, ls: socket.socket) -> None:
        while True:
            try:
                client, _ = ls.accept()
            except OSError:
                return
            try:
                upstream = socket.create_connection(self.target, timeout=5)
            except OSError:
                client.close()
                continue
            with self.lock:
                self.conns += [client, upstream]
            for a, b in ((client, upstream), (upstream, client)):
                threading.Thread(target=self._pump, args=(a, b), daemon=True).start()

    @staticmethod
    def _pump(src: socket.socket, dst: socket.socket) -> None:
        try:
            while data := src.recv(65536):
                dst.sendall(data)
        except OSError:
            pass
        finally:
            for s in (src, dst):
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass

    def stop(self) -> None:
        """The server vanishes: the port refuses connections and open ones are reset."""
        if self.listener is not None:
            try:
                self.listener.shutdown(socket.SHUT_RDWR)  # wakes the accept() blocked in the other thread
            except OSError:
                pass
            self.listener.close()
            self.listener = None
        with self.lock:
            for s in self.conns:
                try:
                    s.shutdown(socket.SHUT_RDWR)
                    s.close()
                except OSError:
                    pass
            self.conns.clear()


def _host_port(url: str) -> tuple[str, int]:
    from urllib.parse import urlsplit

    parts = urlsplit(url)
    return parts.hostname, parts.port


def _behind_proxy(tmp_path, monkeypatch, database: str, broker: str, setting: str):
    """A lab whose database or broker (``setting``) is reached through a TcpProxy."""
    gen = _lab(database, broker, tmp_path, monkeypatch)
    lab = next(gen)
    url = lab.env[setting]
    proxy = TcpProxy(*_host_port(url))
    proxy.start()
    proxied = url.replace(f"{proxy.target[0]}:{proxy.target[1]}", f"127.0.0.1:{proxy.port}")
    lab.env[setting] = proxied
    monkeypatch.setenv(setting, proxied)
    lab.apply()
    yield lab, proxy
    proxy.stop()
    try:
        next(gen)
    except StopIteration:
        pass


@pytest.fixture
def pg_proxy_lab(tmp_path, monkeypatch):
    need(bool(PG_URL), "GSE_TEST_POSTGRES_URL is not set")
    yield from _behind_proxy(tmp_path, monkeypatch, "postgres", "sqlite", "GSE_DATABASE_URL")


def test_database_down_and_back(pg_proxy_lab, client, users):
    lab, proxy = pg_proxy_lab
    h = users.h("clinician")
    assert client.get("/ready").status_code == 200
    before = client.get("/api/v1/subjects", headers=h).json()["total"]

    proxy.stop()
    r = client.get("/ready")
    assert r.status_code == 503 and r.json()["checks"]["database"].startswith("unreachable")
    r = client.get("/api/v1/subjects", headers=h)
    assert r.status_code == 503 and "database" in r.json()["detail"]
    assert r.headers["content-type"].startswith("application/problem+json") and r.headers.get("retry-after")
    r = client.post("/api/v1/subjects", json={"code": "DURING", "group": "able-bodied"}, headers=h)
    assert r.status_code == 503

    proxy.start()
    deadline = time.monotonic() + 20
    while client.get("/ready").status_code != 200:
        assert time.monotonic() < deadline, "the API did not recover by itself"
        time.sleep(0.2)
    after = client.get("/api/v1/subjects", headers=h).json()
    assert after["total"] == before and "DURING" not in [s["code"] for s in after["items"]]
    assert client.post("/api/v1/subjects", json={"code": "AFTER", "group": "able-bodied"}, headers=h).status_code == 201


@pytest.fixture
def redis_proxy_lab(tmp_path, monkeypatch):
    need(bool(REDIS_URL), "GSE_TEST_REDIS_URL is not set")
    yield from _behind_proxy(tmp_path, monkeypatch, "sqlite", "redis", "GSE_BROKER_URL")


def test_broker_down_submissions_fail_clearly_and_nothing_is_lost(redis_proxy_lab, client, users,
                                                                  start_worker):
    from backend.db.models import Job
    from backend.db.session import session_scope

    lab, proxy = redis_proxy_lab
    h = users.h("admin")
    proxy.stop()
    r = client.post("/api/v1/jobs", json={"kind": "noop", "params": {"message": "lost?"}}, headers=h)
    assert r.status_code == 503 and "broker" in r.json()["detail"]
    assert client.get("/ready").json()["checks"]["broker"].startswith("unreachable")
    with session_scope() as db:
        (job,) = db.scalars(select(Job))
        # never accepted and lost: the row says it was not queued, and why
        assert job.status == "failed" and "broker" in job.error_reason

    proxy.start()
    ok = client.post("/api/v1/jobs", json={"kind": "noop", "params": {"message": "after"}}, headers=h)
    assert ok.status_code == 201
    start_worker()
    assert wait_job(client, h, ok.json()["id"])["status"] == "succeeded"


@pytest.fixture
def full_store_lab(tmp_path, monkeypatch):
    """An artifact store on a 2 MiB filesystem (tmpfs), so the disk fills during an upload."""
    mount = tmp_path / "small-disk"
    mount.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mount)], capture_output=True)
    need(r.returncode == 0, f"cannot mount a small tmpfs here ({r.stderr.decode().strip()}); needs root")
    monkeypatch.setenv("GSE_ARTIFACT_URL", str(mount / "artifacts"))
    gen = _lab("sqlite", "sqlite", tmp_path, monkeypatch)
    lab = next(gen)
    lab.env["GSE_ARTIFACT_URL"] = str(mount / "artifacts")
    monkeypatch.setenv("GSE_ARTIFACT_URL", str(mount / "artifacts"))
    lab.apply()
    yield lab, mount
    try:
        next(gen)
    except StopIteration:
        pass
    subprocess.run(["umount", "-l", str(mount)], capture_output=True)


def test_disk_full_while_storing_leaves_nothing_half_written(full_store_lab, client, users, tmp_path):
    from backend.db.models import Trial, TrialFile
    from backend.db.session import session_scope
    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    lab, mount = full_store_lab
    small, big = tmp_path / "small.c3d", tmp_path / "big.c3d"
    write_c3d(synth_walk(demo_subject("H1"), 1.0, 5.0, seed=1), small)   # ≈ 0.4 MB
    write_c3d(synth_walk(demo_subject("H1"), 1.0, 40.0, seed=1), big)    # ≈ 3.5 MB: does not fit
    sid = client.get("/api/v1/subjects?code=H1", headers=users.h("viewer")).json()["items"][0]["id"]

    def upload(path: Path):
        return client.post("/api/v1/trials", data={"subject_id": str(sid)},
                           files=[("file", (path.name, path.read_bytes(), "application/octet-stream"))],
                           headers=users.h("clinician"))

    assert upload(small).status_code == 201
    r = upload(big)
    assert r.status_code == 507, r.text
    assert "store" in r.json()["detail"]
    with session_scope() as db:
        assert db.scalar(select(func.count()).select_from(Trial)) == 1
        assert db.scalar(select(func.count()).select_from(TrialFile)) == 1
    files = [p for p in (mount / "artifacts").rglob("*") if p.is_file() and "_health" not in str(p)]
    assert not any(p.name.startswith(".part-") for p in files), "a partial file was left behind"
    assert {p.name for p in files if "/files/" in str(p)} == {"small.c3d"}
    # the first trial is intact and downloadable
    t = client.get("/api/v1/trials", headers=users.h("viewer")).json()["items"][0]
    assert client.get(f"/api/v1/trials/{t['id']}/files/small.c3d", headers=users.h("viewer")).content == \
        small.read_bytes()
