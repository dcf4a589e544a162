"""The API under load: 50 concurrent clients on the dashboard's read endpoints of a lab on
PostgreSQL while simulation jobs run; latency p50/p95/p99, throughput, errors, the p95 of /health
sampled under the same load (target: dashboard p95 / health p95 ≤ 5, later ≤ 3), and the p95 of the
same reads with no job running first (INTERFACE.md: p95 under load / p95 idle ≤ 3, later ≤ 1.5).

    python bench/bench_api.py [--clients 50] [--duration 30] [--database postgres] [--worker-nice 10]
                              [--study] [--pages] [--worker-concurrency 1]

``--study``: the jobs during the load are H1's 18-run studies (one after another) instead of single
simulations; ``--pages``: the clients also read the dashboard's pages (trial, comparison, jobs,
subject), not only the API.

Exits 1 if any request failed (the short version in the test command relies on that).
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import threading
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._lab import BenchLab  # noqa: E402
from bench._report import report  # noqa: E402


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))] if xs else float("nan")


def prepare(lab: BenchLab, pages: bool = False) -> list[str]:
    """A capture of H1 with its analysis, so every dashboard read has something to return."""
    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    cap = lab.tmp / "H1_1.0mps.c3d"
    write_c3d(synth_walk(demo_subject("H1"), 1.0, 30.0, seed=4), cap)
    sid = lab.client.subject_by_code("H1")["id"]
    trial = lab.client.upload_trial(sid, [cap], speed_mps=1.0)
    lab.client.job(trial["analysis_job_id"]).wait(timeout=300)
    t = trial["id"]
    paths = ["/api/v1/trials?limit=50", "/api/v1/subjects", "/api/v1/prostheses", "/api/v1/jobs?limit=20",
             f"/api/v1/trials/{t}", f"/api/v1/trials/{t}/analysis",
             f"/api/v1/trials/{t}/cycles?stream=grf_vertical&side=left", f"/api/v1/subjects/{sid}"]
    if pages:
        paths += [f"/trials/{t}", "/prostheses/compare", "/jobs", f"/subjects/{sid}"]
    return paths


async def load(url: str, token: str, paths: list[str], clients: int, duration_s: float):
    headers = {"Authorization": f"Bearer {token}"}
    lat: list[float] = []
    by_path: dict[str, list[float]] = {}
    health: list[float] = []
    errors: list[str] = []
    stop = time.monotonic() + duration_s
    limits = httpx.Limits(max_connections=clients + 5, max_keepalive_connections=clients + 5)

    async with httpx.AsyncClient(base_url=url, headers=headers, timeout=30, limits=limits) as http:
        if any(not p.startswith("/api/") for p in paths):  # pages take a browser session, not a token
            r = await http.post("/api/v1/auth/login", json={"email": "bench@gse.lab", "password": "bench-password"})
            r.raise_for_status()

        async def user(i: int) -> None:
            k = i
            while time.monotonic() < stop:
                path = paths[k % len(paths)]
                k += 1
                t0 = time.perf_counter()
                try:
                    r = await http.get(path)
                    if r.status_code != 200:
                        errors.append(f"{path}: {r.status_code}")
                except httpx.HTTPError as exc:
                    errors.append(f"{path}: {type(exc).__name__}")
                lat.append(time.perf_counter() - t0)
                by_path.setdefault(path, []).append(lat[-1])

        async def probe() -> None:
            while time.monotonic() < stop:
                t0 = time.perf_counter()
                try:
                    r = await http.get("/health")
                    if r.status_code != 200:
                        errors.append(f"/health: {r.status_code}")
                except httpx.HTTPError as exc:
                    errors.append(f"/health: {type(exc).__name__}")
                health.append(time.perf_counter() - t0)
                await asyncio.sleep(0.05)

        t0 = time.monotonic()
        await asyncio.gather(probe(), *(user(i) for i in range(clients)))
        wall = time.monotonic() - t0
    load.by_path = by_path  # the last run's latencies per read, for the breakdown
    return lat, health, errors, wall


def warm_up(lab: BenchLab, paths: list[str]) -> None:
    """Every read once, one after another, before anything is timed: a page's first visit builds
    what later visits take from the cache (and the warmer), which is not what the ratio compares."""
    with httpx.Client(base_url=lab.url, headers={"Authorization": f"Bearer {lab.token}"}, timeout=120) as http:
        if any(not p.startswith("/api/") for p in paths):
            http.post("/api/v1/auth/login", json={"email": "bench@gse.lab", "password": "bench-password"}
                      ).raise_for_status()
        for path in paths:
            http.get(path).raise_for_status()


class JobStream(threading.Thread):
    """Keeps one simulation job running for as long as the load lasts."""

    def __init__(self, lab: BenchLab, study: bool = False):
        super().__init__(daemon=True)
        self.lab, self.stopped, self.done, self.study = lab, threading.Event(), 0, study

    def run(self) -> None:
        import httpx as _httpx

        while not self.stopped.is_set():
            try:
                job = (self.lab.client.submit("study", subject="H1", duration_s=10, seed=self.done) if self.study else
                       self.lab.client.submit("simulate", subject="H1", duration_s=10, seed=self.done))
                job.wait(timeout=600, poll_s=0.5)
            except _httpx.HTTPError:  # the lab is shutting down
                return
            self.done += 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--database", default="postgres", choices=["postgres", "sqlite"])
    ap.add_argument("--no-jobs", action="store_true", help="no simulation jobs during the load")
    ap.add_argument("--api-threads", type=int, default=None, help="GSE_API_THREADS of the API (its default: 40)")
    ap.add_argument("--worker-nice", type=int, default=None, help="GSE_WORKER_NICE of the worker (its default: 10)")
    ap.add_argument("--worker-concurrency", type=int, default=1, help="worker processes")
    ap.add_argument("--study", action="store_true", help="run 18-run studies during the load, not single simulations")
    ap.add_argument("--pages", action="store_true", help="the clients also read dashboard pages")
    args = ap.parse_args()
    what = "studies" if args.study else "simulation jobs"

    with BenchLab(database=args.database) as lab:
        if args.api_threads:
            lab.env["GSE_API_THREADS"] = str(args.api_threads)
        if args.worker_nice is not None:
            lab.env["GSE_WORKER_NICE"] = str(args.worker_nice)
        lab.start_api()
        lab.start_worker(concurrency=args.worker_concurrency)
        paths = prepare(lab, args.pages)
        warm_up(lab, paths)
        idle = None
        if not args.no_jobs:
            # the same reads by the same clients with no job running: the baseline of INTERFACE.md's ratio
            idle_lat, _, idle_errors, _ = asyncio.run(load(lab.url, lab.token, paths, args.clients,
                                                           min(args.duration, 10.0)))
            idle = pct(idle_lat, .95)
        stream = None
        if not args.no_jobs:
            stream = JobStream(lab, args.study)
            stream.start()
            time.sleep(1.0)
        lat, health, errors, wall = asyncio.run(load(lab.url, lab.token, paths, args.clients, args.duration))
        if stream is not None:
            stream.stopped.set()
        ms = lambda x: 1e3 * x  # noqa: E731
        print(f"{args.clients} clients for {wall:.1f} s on {args.database}: {len(lat)} requests, "
              f"{len(lat) / wall:.0f} req/s, {len(errors)} errors")
        print(f"dashboard reads: p50 {ms(pct(lat, .5)):.1f} ms, p95 {ms(pct(lat, .95)):.1f} ms, "
              f"p99 {ms(pct(lat, .99)):.1f} ms; /health p95 {ms(pct(health, .95)):.1f} ms "
              f"(median {ms(statistics.median(health)):.1f} ms)"
              + (f"; {stream.done} {what} finished meanwhile" if stream else ""))
        per = "; ".join(f"{p.split('?')[0]} {ms(pct(v, .5)):.0f}/{ms(pct(v, .95)):.0f}"
                        for p, v in load.by_path.items())
        print(f"per read under the jobs, p50/p95 ms: {per}")
        if errors:
            print("errors (first 10):", *errors[:10], sep="\n  ")
        report("api.p95_dashboard_over_health", pct(lat, .95) / pct(health, .95), target=5.0, later=3.0,
               detail=f"{args.clients} clients, {args.database}: p50/p95/p99 {ms(pct(lat, .5)):.0f}/"
                      f"{ms(pct(lat, .95)):.0f}/{ms(pct(lat, .99)):.0f} ms, {len(lat) / wall:.0f} req/s, "
                      f"{len(errors)} errors")
        if idle is not None:
            nice = args.worker_nice if args.worker_nice is not None else 10
            print(f"the same reads idle: p95 {ms(idle):.1f} ms ({len(idle_errors)} errors); under the jobs "
                  f"{pct(lat, .95) / idle:.2f}× (workers at nice {nice})")
            errors = errors + idle_errors
            report("api.p95_under_jobs_over_idle", pct(lat, .95) / idle, target=3.0, later=1.5,
                   detail=f"{args.clients} clients, {args.database}, worker nice {nice}: p95 {ms(pct(lat, .95)):.0f} ms "
                          f"while {what} ran ({args.worker_concurrency} worker process(es))"
                          f"{', with pages' if args.pages else ''} / {ms(idle):.0f} ms idle")
        report("api.throughput_req_per_s", len(lat) / wall, unit="req/s", better="higher",
               detail=f"{args.clients} clients while {what} ran")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
