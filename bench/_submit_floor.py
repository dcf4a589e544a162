"""The floor under the jobs benchmark's Redis row: how close to the bare Celery round trip can *any*
job submission over HTTP come on this machine?

bench_jobs.py compares the lab's submit→start (POST /jobs until the worker has claimed the job) with
a bare Celery no-op's round trip (send until the sender has its result). This runs, in one command
and against one bare worker on one Redis, the bare round trip, the bare one-way send→start, and the
same no-op submitted through the least a web service can do: a FastAPI endpoint on uvicorn that
validates a one-field body and sends the task (bench/_floor_app.py), in FastAPI's thread pool as
the lab's POST /jobs runs, and on the event loop. Each figure is client send → the no-op started.

    python bench/_submit_floor.py [--n 60] [--rounds 2]

Prints median and p95 of each, and each p95 over the bare round trip's p95 (the ratio bench_jobs
reports for the lab; INTERFACE.md's target for it is ≤ 2).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._lab import ROOT, Servers, free_port  # noqa: E402


def p95(xs: list[float]) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(0.95 * (len(xs) - 1))))]


def _wait_for(path: Path, timeout: float = 30.0) -> float:
    deadline = time.monotonic() + timeout
    while not path.exists() or not path.read_text():
        if time.monotonic() > deadline:
            raise RuntimeError(f"the bare worker never started {path.name}")
        time.sleep(0.002)
    return float(path.read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=60, help="samples per figure and round")
    ap.add_argument("--rounds", type=int, default=2, help="rounds, interleaving the figures")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="gse-floor-"))
    servers = Servers(tmp / "servers")
    procs: list[subprocess.Popen] = []
    try:
        broker = servers.redis().rstrip("/") + "/15"
        out = tmp / "out"
        out.mkdir()
        env = {**os.environ, "BARE_BROKER_URL": broker, "BARE_BACKEND_URL": broker, "BARE_OUT": str(out),
               "PYTHONPATH": str(ROOT)}
        wlog = tmp / "worker.log"
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "celery", "-A", "bench._bare_celery", "worker", "-Q", "bare", "-c", "1",
             "--prefetch-multiplier", "1", "--without-gossip", "--without-mingle", "-l", "info"],
            cwd=ROOT, env=env, stdout=open(wlog, "wb"), stderr=subprocess.STDOUT, start_new_session=True))
        port = free_port()
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "uvicorn", "bench._floor_app:app", "--host", "127.0.0.1", "--port", str(port),
             "--log-level", "warning"], cwd=ROOT, env=env, stdout=open(tmp / "api.log", "wb"),
            stderr=subprocess.STDOUT, start_new_session=True))
        deadline = time.monotonic() + 60
        while " ready." not in wlog.read_text(errors="replace"):
            assert time.monotonic() < deadline and procs[0].poll() is None, "the bare worker did not start"
            time.sleep(0.1)
        http = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30)
        while True:
            try:
                http.get("/docs")
                break
            except httpx.HTTPError:
                assert time.monotonic() < deadline, "the floor app did not start"
                time.sleep(0.1)
        from bench._bare_celery import make_app

        sender = make_app(broker, broker)
        figures: dict[str, list[float]] = {"bare round trip": [], "bare send→start": [],
                                           "HTTP, thread pool": [], "HTTP, event loop": []}

        def one(name: str) -> float:
            key = uuid.uuid4().hex
            if name == "bare round trip":
                t0 = time.perf_counter()
                assert sender.send_task("bare.echo", args=[key], queue="bare").get(timeout=60, interval=0.002) == key
                return time.perf_counter() - t0
            sent = time.time()
            if name == "bare send→start":
                sender.send_task("bare.noop", args=[key], queue="bare")
            else:
                http.post("/thread" if "thread" in name else "/loop", json={"key": key}).raise_for_status()
            return _wait_for(out / key) - sent

        for name in figures:  # warm-up: connections, the worker's first task
            for _ in range(3):
                one(name)
        for _ in range(args.rounds):
            for name in figures:
                figures[name] += [one(name) for _ in range(args.n)]
        base = p95(figures["bare round trip"])
        print(f"{len(figures['bare round trip'])} samples each, Redis, one bare worker process:")
        for name, xs in figures.items():
            print(f"  {name:20s} median {1e3 * statistics.median(xs):6.2f} ms, p95 {1e3 * p95(xs):6.2f} ms,"
                  f" p95 / bare round trip p95 {p95(xs) / base:5.2f}")
        sender.close()
        http.close()
    finally:
        for p in procs:
            try:
                os.killpg(p.pid, 15)
                p.wait(timeout=30)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                pass
        servers.stop()


if __name__ == "__main__":
    main()
