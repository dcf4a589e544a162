"""Headless use of a real `gse serve` (API + supervised worker on the embedded SQLite broker):
the CLI with its exit codes, the Python client, server-sent events, and the supervisor
restarting a killed worker."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.conftest import ROOT


def _free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Served:
    def __init__(self, tmp: Path):
        self.data = tmp / "var"
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.env = {k: v for k, v in os.environ.items() if not k.startswith("GSE_")}
        self.env.update({"GSE_DATA_DIR": str(self.data), "GSE_JOB_HEARTBEAT_S": "0.5", "GSE_JOB_STALE_AFTER_S": "3",
                         "GSE_REAPER_INTERVAL_S": "0.5", "PYTHONUNBUFFERED": "1"})
        self.token = self.setup_user()
        self.env.update({"GSE_URL": self.url, "GSE_TOKEN": self.token})
        self.log = open(tmp / "serve.log", "wb")
        self.proc = subprocess.Popen([sys.executable, "-m", "backend.cli", "serve", "--port", str(self.port),
                                      "--concurrency", "1"], cwd=ROOT, env=self.env, stdout=self.log,
                                     stderr=subprocess.STDOUT, start_new_session=True)
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                if httpx.get(self.url + "/ready", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            assert self.proc.poll() is None, (tmp / "serve.log").read_text()
            time.sleep(0.2)
        raise AssertionError("gse serve did not become ready")

    def gse(self, *args: str, input: str | None = None) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "backend.cli", *args], cwd=ROOT, env=self.env, input=input,
                              capture_output=True, text=True, timeout=120)

    def setup_user(self) -> str:
        r = self.gse("user", "create", "ops@test.lab", "--role", "admin", input="ops-password\n")
        assert r.returncode == 0, r.stderr
        r = self.gse("token", "create", "ops@test.lab", "--expires-days", "1")
        assert r.returncode == 0, r.stderr
        return r.stdout.strip().splitlines()[-1]

    def stop(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGTERM)
            self.proc.wait(timeout=20)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(self.proc.pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    s = Served(tmp_path_factory.mktemp("served"))
    yield s
    s.stop()


def test_submit_wait_exit_codes(served):
    ok = served.gse("submit", "noop", "--param", "message=hi", "-p", "steps=3", "--wait")
    assert ok.returncode == 0, ok.stderr
    job_id = int(ok.stdout.splitlines()[0])
    result = served.gse("jobs", "result", str(job_id))
    assert result.returncode == 0 and json.loads(result.stdout) == {"message": "hi", "steps": 3}

    failed = served.gse("submit", "noop", "-p", "fail=true", "--wait")
    assert failed.returncode == 1 and "fail=true" in failed.stderr

    refused = served.gse("submit", "noop", "-p", "steps=0")
    assert refused.returncode == 2 and "steps" in refused.stderr and refused.stdout == ""

    bad_usage = served.gse("submit", "noop", "-p", "no-equals-sign")
    assert bad_usage.returncode == 2


def test_json_values_in_params(served):
    r = served.gse("submit", "noop", "-p", 'children=[{"message": "a"}]', "-p", "message=[not json", "--wait",
                   "--json")
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout.split("\n", 1)[1])
    assert doc["params"]["children"] == [{"message": "a"}] and doc["params"]["message"] == "[not json"


def test_cancel_from_the_cli_and_exit_code_3(served):
    r = served.gse("submit", "noop", "-p", "sleep_s=30", "-p", "steps=300")
    job_id = r.stdout.strip()
    from gse.client import Client

    lab = Client(served.url, served.token)
    deadline = time.monotonic() + 30
    while lab.job(int(job_id)).status != "running":
        assert time.monotonic() < deadline
        time.sleep(0.1)
    assert served.gse("jobs", "cancel", job_id).returncode == 0
    lab.job(int(job_id)).wait(timeout=20)
    assert served.gse("jobs", "result", job_id).returncode == 3
    shown = json.loads(served.gse("jobs", "show", job_id, "--json").stdout)
    assert shown["status"] == "cancelled"
    listed = json.loads(served.gse("jobs", "list", "--json").stdout)
    assert int(job_id) in [j["id"] for j in listed]
    logs = served.gse("jobs", "logs", job_id)
    assert "noop started" in logs.stdout


def test_python_client_submit_wait_result(served):
    from gse.client import Client, JobFailedError

    lab = Client(served.url, served.token)
    job = lab.submit("noop", message="from a script", steps=2)
    assert job.wait(timeout=60).result() == {"message": "from a script", "steps": 2}
    bad = lab.submit("noop", fail=True).wait(timeout=60)
    with pytest.raises(JobFailedError, match="fail=true"):
        bad.result()


def test_server_sent_events_report_progress_and_the_end(served):
    from gse.client import Client

    lab = Client(served.url, served.token)
    job = lab.submit("noop", steps=4, sleep_s=1.0)
    events = []
    with httpx.stream("GET", f"{served.url}/api/v1/jobs/{job.id}/events",
                      headers={"Authorization": f"Bearer {served.token}"}, timeout=60) as r:
        assert r.headers["content-type"].startswith("text/event-stream")
        name = None
        for line in r.iter_lines():
            if line.startswith("event: "):
                name = line[7:]
            elif line.startswith("data: "):
                events.append((name, json.loads(line[6:])))
                if name == "end":
                    break
    kinds = [e[0] for e in events]
    assert kinds[-1] == "end" and events[-1][1]["status"] == "succeeded"
    fractions = [e[1]["progress"]["fraction"] for e in events if e[0] == "progress"]
    assert fractions == sorted(fractions) and fractions[-1] == 1.0 and len(fractions) >= 2
    assert any(e[0] == "log" and "echo" in e[1]["line"] for e in events)


def test_an_operator_resets_a_password_from_the_cli(served):
    login = {"email": "ops@test.lab", "password": "ops-password"}
    session = httpx.post(served.url + "/api/v1/auth/login", json=login, timeout=30)
    assert session.status_code == 200
    r = served.gse("user", "password", "ops@test.lab", input="ops-password-2\n")
    assert r.returncode == 0 and "1 browser session(s) ended" in r.stdout, r.stderr
    me = httpx.get(served.url + "/api/v1/auth/me", cookies=session.cookies, timeout=30)
    assert me.status_code == 401  # the session of the old password is gone
    assert httpx.post(served.url + "/api/v1/auth/login", json=login, timeout=30).status_code == 401
    assert httpx.post(served.url + "/api/v1/auth/login", json={**login, "password": "ops-password-2"},
                      timeout=30).status_code == 200
    short = served.gse("user", "password", "ops@test.lab", input="short\n")
    assert short.returncode == 2 and "at least 8" in short.stderr
    nobody = served.gse("user", "password", "nobody@test.lab", input="long-enough\n")
    assert nobody.returncode == 2 and "no user nobody@test.lab" in nobody.stderr
    assert served.gse("jobs", "list").returncode == 0  # the token still works


def test_serve_restarts_its_worker_when_it_dies(served):
    import sqlite3

    from gse.client import Client

    db = sqlite3.connect(served.data / "gse.db")
    (pid,) = db.execute("SELECT pid FROM workers WHERE stopped_at IS NULL ORDER BY started_at DESC").fetchone()
    os.kill(pid, signal.SIGKILL)
    deadline = time.monotonic() + 60
    while True:
        row = db.execute("SELECT pid FROM workers WHERE pid != ? ORDER BY started_at DESC", (pid,)).fetchone()
        if row:
            break
        assert time.monotonic() < deadline, "no new worker registered"
        time.sleep(0.3)
    lab = Client(served.url, served.token)
    assert lab.submit("noop", message="after restart").wait(timeout=60).status == "succeeded"


def test_the_osl_driven_by_two_trained_models_from_the_cli(served, tmp_path):
    """Issue 14 from a lab script: a capture, a benchmark, two trainings and the OSL on the rig,
    all with `gse`; a model of the wrong kind is refused (exit 2) naming the field."""
    walk = tmp_path / "H1_1.0mps.c3d"
    assert served.gse("synth", "walk", str(walk), "--subject", "H1", "--duration-s", "20", "--seed", "11").returncode == 0
    made = served.gse("subjects", "create", "K1", "--sex", "M", "--age-years", "30", "--height-cm", "175",
                      "--mass-kg", "72.5")
    assert made.returncode == 0, made.stderr
    up = served.gse("trials", "upload", "K1", str(walk), "--speed-mps", "1.0", "--wait")
    assert up.returncode == 0, up.stderr
    bench = tmp_path / "camargo"
    assert served.gse("synth", "benchmark", str(bench), "--subjects", "4", "--speeds-mps", "0.8,1.2",
                      "--duration-s", "10", "--seed", "2").returncode == 0
    imp = served.gse("submit", "import", "-p", "kind=camargo", "-p", f"path={bench}", "--wait")
    assert imp.returncode == 0, imp.stderr
    ids = {}
    for net in ("equilibrium", "impedance"):
        r = served.gse("submit", "train", "-p", f"network={net}", "-p", "epochs=1", "-p", "max_windows=1500",
                       "-p", "seed=1", "-p", 'holdout_subjects=["AB09"]', "--wait", "--json")
        assert r.returncode == 0, r.stderr
        ids[net] = json.loads(r.stdout.split("\n", 1)[1])["result"]["model_id"]

    wrong = served.gse("submit", "simulate", "-p", "subject=K1", "-p", "prosthesis=osl-knee-ankle",
                       "-p", f"model_equilibrium={ids['impedance']}", "-p", f"model_impedance={ids['impedance']}")
    assert wrong.returncode == 2 and "model_equilibrium" in wrong.stderr and wrong.stdout == ""

    r = served.gse("submit", "simulate", "-p", "subject=K1", "-p", "prosthesis=osl-knee-ankle", "-p", "speed_mps=1.0",
                   "-p", "duration_s=10", "-p", "seed=1", "-p", f"model_equilibrium={ids['equilibrium']}",
                   "-p", f"model_impedance={ids['impedance']}", "--wait", "--json")
    assert r.returncode == 0, r.stdout[-600:] + r.stderr
    res = json.loads(r.stdout.split("\n", 1)[1])["result"]
    assert res["leg_controller"] == "osl-dnn"
    assert res["models"] == {"equilibrium": ids["equilibrium"], "impedance": ids["impedance"]}
    assert res["knee"]["rmsd_vs_reference_deg"] > 0 and res["ankle"]["rmsd_vs_reference_deg"] > 0


def _proc_table() -> dict[int, tuple[int, int, str]]:
    """pid → (parent pid, nice, command line) from /proc."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        fields = stat[stat.rfind(")") + 2:].split()
        out[int(d.name)] = (int(fields[1]), int(fields[16]), cmd)
    return out


def test_workers_run_at_a_lower_cpu_priority_than_the_web_process(served):
    """Issue 17: a study computing on the same cores must not starve the pages (GSE_WORKER_NICE, default 10)."""
    table = _proc_table()
    kids = {served.proc.pid}
    grew = True
    while grew:
        new = {pid for pid, (ppid, _, _) in table.items() if ppid in kids} - kids
        grew, kids = bool(new), kids | new
    workers = [pid for pid in kids if "backend.cli worker" in table[pid][2] or "celery" in table[pid][2]]
    assert workers, {pid: table[pid][2][:80] for pid in kids}
    assert table[served.proc.pid][1] == 0
    assert all(table[pid][1] == 10 for pid in workers), {pid: table[pid][1] for pid in workers}


def test_an_idle_keep_alive_connection_outlives_the_clients_pool_expiry(served):
    """httpx keeps an idle connection 5 s; a server that closes at 5 s too races it (ReadError under
    load). The API keeps idle connections GSE_KEEP_ALIVE_S (75 s): a request after 6 s idle on the same
    socket is answered."""
    port = int(served.url.rsplit(":", 1)[1])
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        req = b"GET /health HTTP/1.1\r\nHost: lab\r\nConnection: keep-alive\r\n\r\n"
        for _ in range(2):
            s.sendall(req)
            data = b""
            while b"\r\n\r\n" not in data:
                chunk = s.recv(4096)
                assert chunk, "the server closed the idle keep-alive connection"
                data += chunk
            head, _, body = data.partition(b"\r\n\r\n")
            assert head.startswith(b"HTTP/1.1 200")
            length = int(next(line.split(b":")[1] for line in head.split(b"\r\n")
                              if line.lower().startswith(b"content-length")))
            while len(body) < length:
                body += s.recv(4096)
            time.sleep(6.0)
