"""A worker node whose pool stops taking work restarts itself in place (``workers.lifecycle.PoolWatch``)."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

from tests.conftest import wait_job
from workers.lifecycle import PoolWatch


def _children(pid: int) -> list[int]:
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            if ppid == pid:
                out.append(int(p.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


class _Req:
    def __init__(self, rid: str):
        self.id = rid


def test_the_watch_restarts_only_when_a_message_waits_long_with_a_process_free():
    calls = []
    w = PoolWatch("n", limit=2, after_s=10.0, restart=calls.append)
    a, b, c = _Req("a"), _Req("b"), _Req("c")
    assert not w.check(0.0, reserved={a}, active=set())
    assert not w.check(9.0, reserved={a}, active=set())  # not yet long enough
    assert not w.check(20.0, reserved={a, b, c}, active={a, b})  # every process busy: waiting is right
    assert not w.check(21.0, reserved={c}, active=set())  # the clock starts again once a process is free
    assert not w.check(30.0, reserved={b}, active=set())  # c went; b is new
    assert w.check(40.5, reserved={b}, active=set()) and len(calls) == 1
    assert "1 job message(s) waited 10 s with 2 of 2 pool process(es) free" in calls[0]
    assert not w.check(50.0, reserved=set(), active=set()) and len(calls) == 1


def test_a_node_whose_idle_pool_process_was_killed_restarts_itself_and_runs_the_job(sqlite_lab, client, users,
                                                                                    start_worker):
    # The embedded broker runs Celery's classic pool: its idle process waits for work holding a lock
    # shared with the parent's queue; killed there, no process could take a job again.
    worker = start_worker(env={"GSE_WORKER_WEDGED_S": "3"})
    time.sleep(1.0)  # the pool process is up and waiting
    (child,) = _children(worker.proc.pid)
    os.kill(child, signal.SIGKILL)
    time.sleep(1.0)
    stuck = _children(worker.proc.pid)  # its replacement, which can never take the lock
    r = client.post("/api/v1/jobs", json={"kind": "noop", "params": {"message": "after the kill"}},
                    headers=users.h("admin"))
    job = wait_job(client, users.h("viewer"), r.json()["id"], timeout=90)
    assert job["status"] == "succeeded", worker.log()[-3000:]
    log = worker.log()
    assert "its pool takes no work" in log and "restarting in place" in log, log[-3000:]
    assert worker.proc.poll() is None  # the same process, executed afresh
    assert stuck and not any(_alive(pid) for pid in stuck)  # the wedged pool process was killed
    lines = [e["line"] for e in client.get(f"/api/v1/jobs/{job['id']}/log", headers=users.h("viewer")).json()["lines"]]
    assert any("sent again" in line for line in lines), lines
