"""GSE simulation benchmark on the demo data (gse.synth H1, 1.0 m/s, Otto 7E7).

Prints, measured in one run on one core, for the realistic rig (the default) and the ideal rig
beside it: the wall cost of one simulated ms for both controllers
as a multiple of bare pinocchio (2 `aba` + 1 `rnea` per ms on the same plant model: the physics
at 0.5 ms plus one inverse-dynamics call for the 1 kHz controller), the real-time factor, the wall
time of a default 25 s run end to end (IK, loop, metrics), and optionally the paper's grid.

Each figure is the best of three interleaved repeats (the bare floor too): load from other work on a
shared machine only adds time.

Usage: python bench/bench_sim.py [duration_s] [--grid]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bench._report import report  # noqa: E402
from gse.catalogue import prosthesis  # noqa: E402
from gse.sim import PelvicTrajectory, ReferenceGait, simulate, study_tables  # noqa: E402
from gse.sim._run import prepare, run_loop  # noqa: E402
from tests.unit.sim.synthwalk import H1_KG, capture  # noqa: E402


def bare_pinocchio_us(model, n=20000) -> float:
    data = model.createData()
    rng = np.random.default_rng(0)
    q = rng.normal(0, 0.3, model.nq); v = rng.normal(0, 0.3, model.nv); tau = rng.normal(0, 1, model.nv)
    aba, rnea = pin.aba, pin.rnea
    for _ in range(200):
        aba(model, data, q, v, tau)
    t0 = time.perf_counter()
    for _ in range(n):
        aba(model, data, q, v, tau)
        aba(model, data, q, v, tau)
        rnea(model, data, q, v, tau)
    return (time.perf_counter() - t0) / n * 1e6


def grid(duration=25.0):
    """The paper's grid: 3 HDPs × 0.5/1.0/1.2 m/s × 2 controllers on H1's synthetic captures."""
    runs = []
    for v in (0.5, 1.0, 1.2):
        rec = capture(v)
        traj, ref = PelvicTrajectory.from_recording(rec), ReferenceGait.from_recording(rec, mass_kg=H1_KG)
        for h in ("otto-7e7", "helix-3d", "rcm-hdp"):
            for c in ("position", "ann"):
                runs.append(simulate(traj, prosthesis(h), v, c, duration, 1, H1_KG, reference=ref).metrics)
    tabs = study_tables(runs)
    print("reductions (ANN vs position), % pos x/y/z | vel x/y/z")
    for r in tabs["reductions"]:
        print(f"  {r['prosthesis']:9s} {r['speed_mps']:.1f}: " + " ".join(f"{x:5.1f}" for x in r["position_percent"].values())
              + " | " + " ".join(f"{x:5.1f}" for x in r["velocity_percent"].values()))
    print("interface, 7E7, ANN, sensor frame (leg on robot; x fwd, y left, z up at home): mean fx fy fz N, tx ty tz N·m")
    for e in tabs["interface_table"]:
        if e["prosthesis"] == "otto-7e7" and e["controller"] == "ann":
            print(f"  {e['speed_mps']:.1f}: " + " ".join(f"{x:7.2f}" for x in e["mean"].values()))


def main(duration=20.0, with_grid=False, repeats=3):
    speed = 1.0
    traj = PelvicTrajectory.from_recording(capture(speed))
    hdp = prosthesis("otto-7e7")
    # compile (or load from numba's cache) before timing
    for rig in ("ideal", "realistic"):
        lp, _, _ = prepare(traj, hdp, speed, "ann", 7.0, 1, H1_KG, rig=rig)
        run_loop(lp)
    # interleaved repeats, best of each (a shared machine's load only ever adds time)
    best, bare = {}, []
    cases = [(rig, ctrl) for rig in ("realistic", "ideal") for ctrl in ("position", "ann")]
    for _ in range(repeats):
        for rig, ctrl in cases:
            lp, ref, _ = prepare(traj, hdp, speed, ctrl, duration, 1, H1_KG, rig=rig)
            bare.append(bare_pinocchio_us(lp.plant.model, 5000))
            t0 = time.perf_counter()
            run_loop(lp)
            wall = time.perf_counter() - t0
            best[rig, ctrl] = min(best.get((rig, ctrl), np.inf), wall)
    rows = [(rig, ctrl, best[rig, ctrl] / (duration * 1000.0) * 1e6, duration / best[rig, ctrl]) for rig, ctrl in cases]
    b = float(np.min(bare))
    print(f"bare pinocchio (2 aba + 1 rnea, nv = {lp.plant.model.nv}) per simulated ms: {b:.2f} us")
    for rig, ctrl, us, rtf in rows:
        print(f"{rig:9s} {ctrl:9s}: {us:6.2f} us per simulated ms = {us / b:5.2f} x bare (target <= 2, later <= 1.2); "
              f"real-time factor {rtf:6.1f} (target >= 100, later >= 300)")
        name = f"sim.{ctrl}" if rig == "ideal" else f"sim.{rig}.{ctrl}"
        report(f"{name}.cost_per_ms_over_bare_pinocchio", us / b, target=2.0, later=1.2,
               detail=f"{rig} rig: {us:.1f} us per simulated ms vs bare aba+aba+rnea {b:.2f} us (nv = {lp.plant.model.nv})")
        report(f"{name}.real_time_factor", rtf, unit="x real time", target=100.0, later=300.0, better="higher",
               detail=f"{rig} rig: simulated s per wall s, one core")
    t0 = time.perf_counter()
    simulate(traj, hdp, speed, "ann", 25.0, 1, H1_KG)
    print(f"one default run (25 s simulated, ann, incl. IK and metrics): {time.perf_counter() - t0:.2f} s wall")
    if with_grid:
        t0 = time.perf_counter()
        grid()
        print(f"grid of 18 runs: {time.perf_counter() - t0:.1f} s wall")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    main(float(args[0]) if args else 20.0, "--grid" in sys.argv)
