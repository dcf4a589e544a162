"""The real C3D corpus (``../shared/data/c3d``, 30 files from many labs): (read + analyse) / ezc3d.

For every file ezc3d itself reads, "ezc3d alone" is ``ezc3d.c3d(path)``; "total" is what an upload
costs: ``gse.io.read`` (layout check, parsing, lab frame, force plates, pelvis pose) followed by
``gse.gait.analyze`` (plate contacts, kinematic events, cycles, symmetry). The files ezc3d cannot
read (SGI/MIPS, float OFFSET, broken ones) are timed apart. Best of ``--repeats`` runs, interleaved,
in one process;
the ratio is the sum over files of each one's best time.

    python bench/bench_c3d_corpus.py [--repeats 3] [--corpus PATH]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._report import report  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def corpus_dir(given: str | None) -> Path:
    for c in ([Path(given)] if given else []) + [p / "shared" / "data" / "c3d" for p in ROOT.parents] + \
            [Path("/work/shared/data/c3d")]:
        if c.is_dir() and any(c.glob("*.c3d")):
            return c
    raise SystemExit("no C3D corpus found (shared/data/c3d beside the checkout, or --corpus)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--corpus", default=os.environ.get("GSE_TEST_C3D_DATA"))
    args = ap.parse_args()
    warnings.simplefilter("ignore")

    import ezc3d

    from gse.errors import GaitDataError
    from gse.gait import analyze
    from gse.io import read

    files = sorted(corpus_dir(args.corpus).glob("*.c3d"))
    both, ours_only = [], []
    for f in files:
        try:
            ezc3d.c3d(str(f))
            both.append(f)
        except Exception:
            ours_only.append(f)

    def full(f: Path) -> None:
        try:
            analyze(read(f))
        except GaitDataError:
            pass  # a refusal is part of what an upload costs

    # per file, interleaved, best of the repeats: a busy machine slows single passes, not minima
    lib = {f: np.inf for f in both}
    tot = {f: np.inf for f in both}
    rest = {f: np.inf for f in ours_only}
    for _ in range(args.repeats):
        for f in both:
            t = time.perf_counter()
            ezc3d.c3d(str(f))
            lib[f] = min(lib[f], time.perf_counter() - t)
            t = time.perf_counter()
            full(f)
            tot[f] = min(tot[f], time.perf_counter() - t)
        for f in ours_only:
            t = time.perf_counter()
            full(f)
            rest[f] = min(rest[f], time.perf_counter() - t)
    best_lib, best_tot, best_rest = sum(lib.values()), sum(tot.values()), sum(rest.values())
    ratio = best_tot / best_lib
    print(f"corpus: {len(files)} files; ezc3d reads {len(both)}, the other {len(ours_only)} "
          f"({', '.join(f.name for f in ours_only)})")
    print(f"ezc3d.c3d alone ({len(both)} files)     {best_lib * 1e3:8.1f} ms")
    print(f"gse.io.read + analyze (same files) {best_tot * 1e3:8.1f} ms")
    print(f"gse.io.read + analyze (the other {len(ours_only)}) {best_rest * 1e3:8.1f} ms")
    print(f"corpus ratio total / ezc3d alone = {ratio:.2f}  (target <= 2, goal <= 1.3)")
    report("gait.corpus_total_over_ezc3d", ratio, target=2.0, later=1.3,
           detail=f"{len(both)} real C3D files: ezc3d {best_lib * 1e3:.0f} ms, read + analyse {best_tot * 1e3:.0f} ms; "
                  f"{len(ours_only)} files ezc3d cannot read: {best_rest * 1e3:.0f} ms")


if __name__ == "__main__":
    main()
