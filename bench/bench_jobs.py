"""Jobs, per broker (the embedded SQLite broker and Redis), timed in one run:

* submit→start latency of a tiny job (POST /jobs until the worker has claimed its row), median
  and p95, against a bare Celery no-op round trip on the same broker — send until the sender has
  the no-op's result, through a result backend on the same store (target p95 ratio ≤ 2, later
  ≤ 1.2) — and, stricter, against the bare no-op's one-way send→start; the bare worker runs
  beside the lab's and the samples are taken in turn;
* throughput of 200 tiny jobs through the API and one worker with two processes;
* the 18-run study (3 HDPs × 0.5/1.0/1.2 m/s × 2 controllers, H1) with one worker process
  against two, run four times in the order 1, 2, 2, 1: the speed-up of the summed walls (target
  ≥ 1.7, later ≥ 1.9).

    python bench/bench_jobs.py [--brokers sqlite,redis] [--n 100] [--study-duration 10]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._lab import ROOT, BenchLab, Servers  # noqa: E402
from bench._report import report  # noqa: E402


def p95(xs):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(0.95 * (len(xs) - 1))))]


class BareCelery:
    """Bare Celery on the same broker, its worker beside the lab's: send→start of a no-op (one
    way), and the round trip of a no-op whose result comes back through a result backend (send
    until the sender has it)."""

    def __init__(self, broker_url: str, backend_url: str, tmp: Path):
        self.out = tmp / "bare-out"
        self.out.mkdir(exist_ok=True)
        env = {**os.environ, "BARE_BROKER_URL": broker_url, "BARE_BACKEND_URL": backend_url,
               "BARE_OUT": str(self.out), "PYTHONPATH": str(ROOT)}
        log_path = tmp / "bare-worker.log"
        self.worker = subprocess.Popen(
            [sys.executable, "-m", "celery", "-A", "bench._bare_celery", "worker", "-Q", "bare", "-c", "1",
             "--prefetch-multiplier", "1", "--without-gossip", "--without-mingle", "-l", "info"],
            cwd=ROOT, env=env, stdout=open(log_path, "wb"), stderr=subprocess.STDOUT, start_new_session=True)
        deadline = time.monotonic() + 60
        while " ready." not in log_path.read_text(errors="replace"):
            if time.monotonic() > deadline or self.worker.poll() is not None:
                self.close()
                raise RuntimeError("bare worker did not start")
            time.sleep(0.1)
        from bench._bare_celery import make_app

        self.sender = make_app(broker_url, backend_url)

    def one_way(self) -> float:
        key = uuid.uuid4().hex
        sent = time.time()
        self.sender.send_task("bare.noop", args=[key], queue="bare")
        path = self.out / key
        while not path.exists() or not path.read_text():
            time.sleep(0.002)
        return float(path.read_text()) - sent

    def round_trip(self) -> float:
        key = uuid.uuid4().hex
        t0 = time.perf_counter()
        got = self.sender.send_task("bare.echo", args=[key], queue="bare").get(timeout=60, interval=0.002)
        took = time.perf_counter() - t0
        assert got == key
        return took

    def close(self) -> None:
        if getattr(self, "sender", None) is not None:
            self.sender.close()
        os.killpg(self.worker.pid, 15)
        self.worker.wait(timeout=30)


def lab_latency(lab: BenchLab) -> tuple[float, float]:
    """One noop job: (submit→start, the POST's own round trip). The worker stamps ``started_at``
    when it claims the row, so how often this loop looks does not change the figure; looking
    every 25 ms keeps the observer from loading the two cores the API and the worker share (the
    bare side's observer reads a local file)."""
    sent = time.time()
    job = lab.client.submit("noop")
    answered = time.time()
    while True:
        d = lab.client.job(job.id).data
        if d["started_at"]:
            break
        time.sleep(0.025)
    started = dt.datetime.fromisoformat(d["started_at"].replace("Z", "+00:00")).timestamp()
    job.wait(timeout=60, poll_s=0.025)
    return started - sent, answered - sent


def interleaved_latencies(lab: BenchLab, bare: BareCelery, n: int) -> dict[str, list[float]]:
    """The lab's and the bare figures taken in turn, sample by sample (the order rotating), so a
    machine that slows down or speeds up during the run moves both sides alike."""
    out: dict[str, list[float]] = {"ours": [], "post": [], "bare": [], "bare_rtt": []}

    def ours():
        lat, post = lab_latency(lab)
        return {"ours": lat, "post": post}

    steps = [ours, lambda: {"bare": bare.one_way()}, lambda: {"bare_rtt": bare.round_trip()}]
    for i in range(n + 3):
        for k in range(3):
            got = steps[(i + k) % 3]()
            if i >= 3:  # warm-up
                for key, v in got.items():
                    out[key].append(v)
    return out


def throughput(lab: BenchLab, n: int = 200) -> float:
    t0 = time.monotonic()
    ids = [lab.client.submit("noop").id for _ in range(n)]
    for i in ids:
        lab.client.job(i).wait(timeout=600, poll_s=0.05)
    return n / (time.monotonic() - t0)


def study_wall(lab: BenchLab, duration_s: float) -> float:
    t0 = time.monotonic()
    job = lab.client.submit("study", subject="H1", duration_s=duration_s, seed=1).wait(timeout=3600, poll_s=0.2)
    if job.status != "succeeded":
        raise RuntimeError(f"study {job.status}: {job.data.get('error')}")
    wall = time.monotonic() - t0
    print("    " + study_timeline(lab, job.id, wall))
    return wall


def study_timeline(lab: BenchLab, parent_id: int, wall: float) -> str:
    """Where a study's wall time went, from its rows: the parent's fan-out (until its last child
    row exists), the children (summed run time, span, mean concurrency, the idle gap between one
    process's end and the next start) and the collect phase (last child end → parent end)."""
    ts = lambda s: dt.datetime.fromisoformat(s.replace("Z", "+00:00")).timestamp()  # noqa: E731
    parent = lab.client.job(parent_id).data
    kids = [lab.client.job(i).data for i in parent["children"]]
    starts = sorted(ts(k["started_at"]) for k in kids)
    ends = sorted(ts(k["finished_at"]) for k in kids)
    busy = sum(ts(k["finished_at"]) - ts(k["started_at"]) for k in kids)
    span = ends[-1] - starts[0]
    fan_out = max(ts(k["created_at"]) for k in kids) - ts(parent["started_at"])
    collect = ts(parent["finished_at"]) - ends[-1]
    gaps = []
    by_worker: dict[str, list] = {}
    for k in kids:
        by_worker.setdefault(k.get("worker") or "?", []).append((ts(k["started_at"]), ts(k["finished_at"])))
    for runs in by_worker.values():
        runs.sort()
        gaps += [b[0] - a[1] for a, b in zip(runs, runs[1:])]
    gap = f"median gap between one process's jobs {1e3 * statistics.median(gaps):.0f} ms" if gaps else "no gaps"
    return (f"timeline: submit→parent start {ts(parent['started_at']) - ts(parent['created_at']):.2f} s, fan-out "
            f"{fan_out:.2f} s, first child start +{starts[0] - ts(parent['started_at']):.2f} s; {len(kids)} children "
            f"{busy:.1f} s run time over a {span:.1f} s span (mean concurrency {busy / span:.2f}, {len(by_worker)} "
            f"processes, {gap}); collect {collect:.2f} s; wall {wall:.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--brokers", default="sqlite,redis")
    ap.add_argument("--n", type=int, default=100, help="latency samples per side (a p95 of fewer is its 2nd largest)")
    ap.add_argument("--jobs", type=int, default=200)
    ap.add_argument("--study-duration", type=float, default=25.0, help="simulated s per run (the study default)")
    ap.add_argument("--no-study", action="store_true")
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="gse-bench-jobs-"))
    servers = Servers(tmp / "servers")
    try:
        for broker in args.brokers.split(","):
            with BenchLab(broker=broker, servers=servers) as lab:
                lab.start_api()
                worker = lab.start_worker(concurrency=1)
                broker_url = lab.env.get("GSE_BROKER_URL") or f"sqla+sqlite:///{lab.data / 'bare-broker.db'}"
                backend_url = f"db+sqlite:///{lab.data / 'bare-results.db'}"
                if broker == "redis":
                    broker_url = broker_url.rsplit("/", 1)[0] + "/15"
                    backend_url = broker_url
                bare_celery = BareCelery(broker_url, backend_url, lab.tmp)
                try:
                    got = interleaved_latencies(lab, bare_celery, args.n)
                finally:
                    bare_celery.close()
                lab.stop(worker)
                ours, post, bare, bare_rtt = got["ours"], got["post"], got["bare"], got["bare_rtt"]
                ms = lambda xs: f"median {1e3 * statistics.median(xs):.1f} ms, p95 {1e3 * p95(xs):.1f} ms"  # noqa: E731
                print(f"[{broker}] submit→start ({args.n} samples a side, in turn): ours {ms(ours)}; bare Celery "
                      f"send→start {ms(bare)}, round trip with result {ms(bare_rtt)}; our POST /jobs round trip "
                      f"{ms(post)}")
                report(f"jobs.{broker}.submit_start_p95_ratio", p95(ours) / p95(bare_rtt), target=2.0, later=1.2,
                       detail=f"p95 ours {1e3 * p95(ours):.1f} ms / bare Celery no-op round trip (send until the "
                              f"sender has its result) {1e3 * p95(bare_rtt):.1f} ms")
                report(f"jobs.{broker}.submit_start_vs_bare_start_p95", p95(ours) / p95(bare),
                       detail=f"stricter: against bare send→start (one way) {1e3 * p95(bare):.1f} ms; of ours, "
                              f"the POST /jobs round trip takes {1e3 * statistics.median(post):.1f} ms (median)")
                worker = lab.start_worker(concurrency=2)
                jps = throughput(lab, args.jobs)
                print(f"[{broker}] {args.jobs} tiny jobs: {jps:.1f} jobs/s (one worker, two processes)")
                report(f"jobs.{broker}.throughput_jobs_per_s", jps, unit="jobs/s", better="higher",
                       detail=f"{args.jobs} noop jobs submitted and finished")
                lab.stop(worker)
                if args.no_study:
                    continue
                from gse.io import write_c3d
                from gse.synth import demo_subject, synth_walk

                cap = lab.tmp / "H1_1.0mps.c3d"
                write_c3d(synth_walk(demo_subject("H1"), 1.0, 30.0, seed=4), cap)
                sid = lab.client.subject_by_code("H1")["id"]
                lab.client.upload_trial(sid, [cap], speed_mps=1.0)
                # 1, 2, 2, 1 processes: a machine that speeds up or slows down steadily during the
                # four studies moves both sums alike
                walls: dict[int, list[float]] = {1: [], 2: []}
                for procs in (1, 2, 2, 1):
                    worker = lab.start_worker(concurrency=procs)
                    # warm every pool process (each loads the compiled simulation kernels once)
                    warm = [lab.client.submit("simulate", subject="H1", duration_s=8, seed=99) for _ in range(procs)]
                    for w in warm:
                        w.wait(timeout=300)
                    walls[procs].append(study_wall(lab, args.study_duration))
                    lab.stop(worker)
                one, two = sum(walls[1]), sum(walls[2])
                speedup = one / two
                each = lambda xs: " and ".join(f"{x:.1f}" for x in xs)  # noqa: E731
                print(f"[{broker}] 18-run study: {each(walls[1])} s with 1 process, {each(walls[2])} s with 2: "
                      f"speed-up {speedup:.2f}")
                report(f"jobs.{broker}.study_speedup_2_vs_1", speedup, target=1.7, later=1.9, better="higher",
                       detail=f"({each(walls[1])}) s / ({each(walls[2])}) s in the order 1, 2, 2, 1 processes, "
                              f"{args.study_duration:g} s simulated per run")
    finally:
        servers.stop()


if __name__ == "__main__":
    main()
