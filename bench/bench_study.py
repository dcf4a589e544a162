"""Study throughput through the real queue: runs per minute of whole jobs, all cores of this machine.

H1's 18-run grid (3 HDPs × 0.5/1.0/1.2 m/s × 2 controllers), 25 s simulated per run, one worker
with a process per core, in one run:

* the plain study (18 `simulate` children, each storing its trial): runs per minute, the baseline;
* the same study with ``sensitivity={"samples": N}``, submitted from the command line
  (`gse submit study --param sensitivity='{"samples": N}' --wait`): the grid plus N redrawn grids
  as `simulate_batch` children of 25 runs (compact metrics, one joint reference per batch): runs
  per minute (target ≥ 200, later ≥ 1,000) and its ratio to the plain study's.

    python bench/bench_study.py [--samples 20] [--duration 25] [--broker sqlite|redis] [--out result.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._lab import ROOT, BenchLab  # noqa: E402
from bench._report import report  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20, help="sensitivity draws (200: the issue's full study)")
    ap.add_argument("--duration", type=float, default=25.0, help="simulated s per run")
    ap.add_argument("--broker", default="sqlite")
    ap.add_argument("--batch-size", type=int, default=25)
    ap.add_argument("--processes", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=None, help="write the sensitivity study's result JSON here")
    args = ap.parse_args()

    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    with BenchLab(broker=args.broker) as lab:
        lab.start_api()
        sid = lab.client.subject_by_code("H1")["id"]
        for v in (0.5, 1.0, 1.2):
            cap = lab.tmp / f"H1_{v}mps.c3d"
            write_c3d(synth_walk(demo_subject("H1"), v, 30.0, seed=4), cap)
            lab.client.upload_trial(sid, [cap], speed_mps=v)
        worker = lab.start_worker(concurrency=args.processes)
        warm = [lab.client.submit("simulate", subject="H1", duration_s=8, seed=99) for _ in range(args.processes)]
        for w in warm:
            w.wait(timeout=300)

        t0 = time.monotonic()
        job = lab.client.submit("study", subject="H1", duration_s=args.duration, seed=1).wait(timeout=3600, poll_s=0.2)
        plain_wall = time.monotonic() - t0
        if job.status != "succeeded":
            raise RuntimeError(f"plain study {job.status}: {job.data.get('error')}")
        plain = 18 / plain_wall * 60

        sens = json.dumps({"samples": args.samples, "batch_size": args.batch_size})
        t0 = time.monotonic()
        r = subprocess.run([sys.executable, "-m", "backend.cli", "submit", "study", "--param", "subject=H1",
                            "--param", f"duration_s={args.duration:g}", "--param", "seed=1",
                            "--param", f"sensitivity={sens}", "--wait"], cwd=ROOT, env=lab.env,
                           capture_output=True, text=True, timeout=7200)
        wall = time.monotonic() - t0
        if r.returncode != 0:
            raise RuntimeError(f"gse submit study failed ({r.returncode}): {r.stdout[-1500:]} {r.stderr[-1500:]}")
        study_id = int(r.stdout.strip().splitlines()[0])
        res = lab.client.job(study_id).data["result"]
        if args.out is not None:
            args.out.write_text(json.dumps(res, indent=1))
        runs = 18 + res["sensitivity"]["runs"]
        rpm = runs / wall * 60
        lab.stop(worker)
        kept = {f"{x['measure']}": x["robust_fraction"] for x in res["ranking"] if x["speed_mps"] is None}
        print(f"plain 18-run study: {plain_wall:.1f} s ({plain:.0f} runs/min); sensitivity study, {args.samples} draws: "
              f"{runs} runs in {wall:.1f} s ({rpm:.0f} runs/min, {res['sensitivity']['jobs']} batch jobs, "
              f"{res['sensitivity']['failed_runs']} runs failed), {args.processes} processes, "
              f"{args.duration:g} s per run; order kept (mean over speeds): {kept}")
        report("study.throughput_runs_per_min", rpm, unit="runs/min", target=200, later=1000, better="higher",
               detail=f"{runs} runs ({args.samples} draws × 18 + the grid) in {wall:.1f} s through the queue, "
                      f"{args.duration:g} s simulated each, {args.processes} worker processes, batches of "
                      f"{args.batch_size}")
        report("study.plain_runs_per_min", plain, unit="runs/min", better="higher",
               detail=f"the 18-run study without batching: {plain_wall:.1f} s")
        report("study.batched_vs_plain_throughput", rpm / plain, better="higher",
               detail="runs per minute, sensitivity batches / plain simulate children, same worker")


if __name__ == "__main__":
    main()
