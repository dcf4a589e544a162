"""Where a job's submit→start time goes, on a real lab: the API in this process (uvicorn, the
lab's own app) with timers around each phase of POST /jobs, a real worker process on the broker.

    python bench/_submit_breakdown.py [--broker redis] [--n 40]

Phases, median and p95 in ms (the same loop as bench_jobs: submit a noop, wait for it to start):
arrival → authentication starts (routing, dependency set-up, thread hop), authentication (token and
user), → the submission starts, the parameters validated, the queue limit, the job and audit rows,
the commit, the send,
the answer document, → response sent (validation, serialisation, thread hop), and, on the other
side, send → the worker's claim (broker, worker pick-up, claim write; the row's started_at).
Timers wrap functions by module attribute, so they add a few microseconds per phase.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from bench._lab import BenchLab, Servers  # noqa: E402

MARKS: dict[str, float] = {}


def timed(owner, name: str, label: str):
    fn = getattr(owner, name)

    def wrapper(*a, **kw):
        MARKS[label + ".0"] = time.time()
        try:
            return fn(*a, **kw)
        finally:
            MARKS[label + ".1"] = time.time()

    setattr(owner, name, wrapper)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--broker", default="redis")
    ap.add_argument("--n", type=int, default=40)
    args = ap.parse_args()
    servers = Servers(Path("/tmp") / f"gse-breakdown-{os.getpid()}")
    try:
        with BenchLab(broker=args.broker, servers=servers) as lab:
            os.environ.update(lab.env)
            import httpx
            import uvicorn
            from sqlalchemy.orm import Session

            import backend.auth as auth
            import backend.routers.jobs as jobs_router
            import backend.services.jobs as job_service
            import workers.runner as runner
            from backend.app import create_app

            timed(auth, "submitter", "auth")
            jobs_router.submitter = auth.submitter  # the endpoint authenticates in its own thread
            timed(job_service, "validate_params", "validate")
            timed(job_service, "_within_queue_limit", "limit")
            timed(runner, "send", "send")
            timed(job_service, "job_document", "doc")
            timed(job_service, "submit", "submit")
            commit = Session.commit

            def timed_commit(self):
                t0 = time.time()
                try:
                    return commit(self)
                finally:
                    if "limit.1" in MARKS and "commit.0" not in MARKS:
                        MARKS["commit.0"], MARKS["commit.1"] = t0, time.time()

            Session.commit = timed_commit
            api = create_app()

            async def outer(scope, receive, send):
                if scope["type"] == "http" and scope["path"].endswith("/jobs") and scope["method"] == "POST":
                    MARKS["arrive"] = time.time()

                    async def send_wrapper(message):
                        if message["type"] == "http.response.start":
                            MARKS["respond"] = time.time()
                        await send(message)

                    return await api(scope, receive, send_wrapper)
                return await api(scope, receive, send)

            config = uvicorn.Config(outer, host="127.0.0.1", port=lab.port, log_level="warning")
            server = uvicorn.Server(config)
            threading.Thread(target=server.run, daemon=True).start()
            while not server.started:
                time.sleep(0.05)
            worker = lab.start_worker(concurrency=1)
            client = httpx.Client(base_url=lab.url + "/api/v1", headers={"Authorization": f"Bearer {lab.token}"})
            rows: list[dict[str, float]] = []
            for i in range(args.n + 3):
                MARKS.clear()
                sent = time.time()
                r = client.post("/jobs", json={"kind": "noop", "params": {}})
                answered = time.time()
                job = r.json()
                marks = dict(MARKS)
                while True:
                    d = client.get(f"/jobs/{job['id']}").json()
                    if d["started_at"]:
                        break
                    time.sleep(0.025)
                started = dt.datetime.fromisoformat(d["started_at"].replace("Z", "+00:00")).timestamp()
                while client.get(f"/jobs/{job['id']}").json()["status"] not in ("succeeded", "failed"):
                    time.sleep(0.025)
                if i < 3:
                    continue
                m = marks
                rows.append({
                    "client → arrival": m["arrive"] - sent,
                    "arrival → auth": m["auth.0"] - m["arrive"],
                    "authentication": m["auth.1"] - m["auth.0"],
                    "auth → submission": m["submit.0"] - m["auth.1"],
                    "parameters validated": m["validate.1"] - m["submit.0"],
                    "queue limit": m["limit.1"] - m["limit.0"],
                    "job and audit rows": m["commit.0"] - m["limit.1"],
                    "commit": m["commit.1"] - m["commit.0"],
                    "send": m["send.1"] - m["send.0"],
                    "answer document": m["doc.1"] - m["doc.0"],
                    "endpoint → response": m["respond"] - m["doc.1"],
                    "response → client": answered - m["respond"],
                    "POST round trip": answered - sent,
                    "send → claim (worker)": started - m["send.1"],
                    "submit → start": started - sent,
                })
            lab.stop(worker)
            server.should_exit = True
    finally:
        servers.stop()
    p95 = lambda xs: sorted(xs)[min(len(xs) - 1, int(round(0.95 * (len(xs) - 1))))]  # noqa: E731
    print(f"[{args.broker}] POST /jobs → start, {len(rows)} noop jobs (ms):")
    print(f"  {'phase':36s} {'median':>8s} {'p95':>8s}")
    for key in rows[0]:
        xs = [1e3 * r[key] for r in rows]
        print(f"  {key:36s} {statistics.median(xs):8.2f} {p95(xs):8.2f}")


if __name__ == "__main__":
    main()
