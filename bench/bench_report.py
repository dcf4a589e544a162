"""Trial report size and opening time in Chromium: a real C3D capture (Vicon Plug-in Gait walk from
BTKData) and a simulated run, each downloaded from a throw-away lab and opened offline from a file.

    .venv/bin/python bench/bench_report.py [--repeats 3] [--keep DIR]

Times from navigation start, the median over repeats of a fresh page: the load event, the first plot drawn
(the top of the report readable) and every figure's plot drawn (each `.plot` holds a `.main-svg`). On a
shared machine, compare files with bench/report_open_time.py (interleaved) and give the load average. Prints `@@bench {json}` lines.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from _lab import BenchLab  # noqa: E402

REAL_C3D = Path("/work/shared/data/c3d/btk_PiG_Motion-FlatFoot-Full.c3d")


def _login(url: str) -> httpx.Client:
    c = httpx.Client(base_url=url, timeout=300)
    token = re.search(r'name="login_csrf" value="([^"]+)"', c.get("/login").text).group(1)
    r = c.post("/login", data={"email": "bench@gse.lab", "password": "bench-password", "next": "/",
                               "login_csrf": token})
    assert r.status_code in (200, 303), r.text[:300]
    return c


def _open_time(path: Path, repeats: int) -> dict:
    from playwright.sync_api import sync_playwright

    times, loads, firsts = [], [], []
    prof = Path(tempfile.mkdtemp(prefix="chromium-"))
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=[
            "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--enable-unsafe-swiftshader"])
        for _ in range(repeats):
            ctx = browser.new_context(viewport={"width": 1400, "height": 900}, offline=True)
            page = ctx.new_page()
            page.goto(path.as_uri(), wait_until="commit", timeout=120_000)
            page.wait_for_function("() => document.querySelector('.plot .main-svg')", timeout=120_000, polling=20)
            firsts.append(page.evaluate("performance.now()") / 1000.0)
            page.wait_for_function("""() => { const p = [...document.querySelectorAll('.plot')];
                return p.length > 0 && p.every(e => e.querySelector('.main-svg')); }""", timeout=120_000, polling=20)
            drawn = page.evaluate("performance.now()")
            load = page.evaluate("performance.getEntriesByType('navigation')[0].loadEventEnd")
            n = page.evaluate("document.querySelectorAll('.plot').length")
            times.append(drawn / 1000.0)
            loads.append(load / 1000.0)
            ctx.close()
        browser.close()
    shutil.rmtree(prof, ignore_errors=True)
    return {"plots": n, "load_s": statistics.median(loads), "first_plot_drawn_s": statistics.median(firsts),
            "all_plots_drawn_s": statistics.median(times),
            "all_plots_drawn_s_each": [round(t, 3) for t in times]}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--keep", type=Path, default=None, help="copy the reports here")
    ap.add_argument("--sim-duration", type=float, default=12.0)
    args = ap.parse_args()
    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    with BenchLab() as lab:
        lab.start_api()
        lab.start_worker(concurrency=1)
        cl = lab.client
        h1 = cl.subject_by_code("H1")["id"]
        h2 = cl.subject_by_code("H2")["id"]
        real = cl.upload_trial(h2, [REAL_C3D], speed_mps=None)
        cap = lab.tmp / "H1_1.0mps.c3d"
        write_c3d(synth_walk(demo_subject("H1"), 1.0, 20.0, seed=4), cap)
        synth = cl.upload_trial(h1, [cap], speed_mps=1.0)
        cl.job(real["analysis_job_id"]).wait(timeout=600)
        cl.job(synth["analysis_job_id"]).wait(timeout=600)
        job = cl.submit("simulate", subject="H1", trial=synth["id"], prosthesis="helix-3d", speed_mps=1.0,
                        controller="ann", duration_s=args.sim_duration, seed=1)
        sim_id = job.wait(timeout=900).result()["trial_id"]
        web = _login(lab.url)
        out = {}
        for name, tid in (("real C3D (btk_PiG_Motion-FlatFoot-Full)", real["id"]), ("simulated run", sim_id)):
            t0 = time.perf_counter()
            r = web.get(f"/trials/{tid}/report.html")
            gen = time.perf_counter() - t0
            assert r.status_code == 200, r.text[:300]
            path = lab.tmp / f"report-{tid}.html"
            path.write_bytes(r.content)
            if args.keep:
                args.keep.mkdir(parents=True, exist_ok=True)
                shutil.copy(path, args.keep / f"report-{'real' if 'C3D' in name else 'sim'}.html")
            fig = _open_time(path, args.repeats)
            out[name] = {"bytes": len(r.content), "mb": round(len(r.content) / 1e6, 2), "generate_s": round(gen, 2),
                         **fig}
            print("@@bench " + json.dumps({"bench": "report", "trial": name, **out[name]}), flush=True)
        for name, v in out.items():
            print(f"{name}: {v['mb']:.2f} MB, {v['plots']} plots, load {v['load_s']:.2f} s, "
                  f"first plot {v['first_plot_drawn_s']:.2f} s, "
                  f"all plots drawn {v['all_plots_drawn_s']:.2f} s (median of {args.repeats}), "
                  f"generated in {v['generate_s']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
