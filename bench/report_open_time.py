"""Open saved report files in Chromium, interleaved, and print the median time to every plot drawn.

    .venv/bin/python bench/report_open_time.py before.html after.html [--repeats 5]

Interleaving keeps the comparison fair on a shared, busy machine (the load average is printed too).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_report import _open_time  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("files", nargs="+", type=Path)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    times: dict[Path, list[float]] = {f: [] for f in args.files}
    loads: dict[Path, list[float]] = {f: [] for f in args.files}
    firsts: dict[Path, list[float]] = {f: [] for f in args.files}
    for _ in range(args.repeats):
        for f in args.files:
            r = _open_time(f, 1)
            times[f].append(r["all_plots_drawn_s"])
            loads[f].append(r["load_s"])
            firsts[f].append(r["first_plot_drawn_s"])
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    for f in args.files:
        print(f"{f}: {f.stat().st_size / 1e6:.2f} MB, load {statistics.median(loads[f]):.2f} s, first plot "
              f"{statistics.median(firsts[f]):.2f} s, all plots drawn "
              f"{statistics.median(times[f]):.2f} s (median of {args.repeats}; each {[round(t, 2) for t in times[f]]})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
