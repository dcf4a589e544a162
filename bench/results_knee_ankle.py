"""Knees, a foot and the Open-Source Leg on the PTSR from two real Vicon Plug-in Gait walks (a results
run for docs/results.md, not a speed benchmark; `bench/run` does not run it).

For each capture in ``../shared/data/c3d`` (``btk_PiG_Motion-FlatFoot-Full``, ``btk_PiG_Motion3_FF``:
one stride on the plates each, replayed cyclically) the robot replays the left residual thigh at
1.0 m/s for 20 s under direct position control, and each leg's knee and ankle are compared with the
capture's own cycle (RMSD of median cycles, as the OSL-DNN paper's bypass test): the 3R60 (passive
hydraulics), the 1C10 alone, the OSL's finite-state impedance controller and the OSL driven by two
networks trained here on the project's synthetic benchmark (there is no real benchmark on this
machine). Each is run on the realistic and on the ideal rig, and the OSL also without its sensor
latency, to show what the rig's imperfections change.

    python bench/results_knee_ankle.py [--epochs 15] [--max-windows 40000] [--duration-s 20]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

DATA = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "c3d"
CAPTURES = {"PiG FlatFoot": "btk_PiG_Motion-FlatFoot-Full.c3d", "PiG Motion3": "btk_PiG_Motion3_FF.c3d"}
MASS_KG = 72.0  # the files carry no subject mass that the rig uses; a typical adult's


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=15)
    ap.add_argument("--max-windows", type=int, default=40000)
    ap.add_argument("--duration-s", type=float, default=20.0)
    ap.add_argument("--corpus", type=Path, default=DATA)
    a = ap.parse_args()

    from gse.catalogue import prosthesis
    from gse.io import read
    from gse.osl import EquilibriumModel, ImpedanceModel, read_benchmark
    from gse.osl.bypass import PAPER_RMSD_DEG
    from gse.sim import _kernels as K
    from gse.sim import _thigh
    from gse.synth import write_benchmark

    root = tempfile.mkdtemp(prefix="gse-bench-")
    write_benchmark(root, n_subjects=6, speeds_mps=(0.8, 1.0, 1.2), duration_s=20.0, seed=4)
    trials = read_benchmark(root)
    t0 = time.perf_counter()
    eq = EquilibriumModel(epochs=a.epochs, max_windows=a.max_windows, seed=1).fit(trials, holdout_subjects=["AB11"])
    imp = ImpedanceModel(epochs=a.epochs, max_windows=a.max_windows, seed=1).fit(trials, holdout_subjects=["AB11"])
    print(f"two networks trained on the synthetic benchmark in {time.perf_counter() - t0:.0f} s")

    legs = [("3R60", "ottobock-3r60", None), ("1C10 alone", "ottobock-1c10", None),
            ("OSL finite-state", "osl-knee-ankle", None), ("OSL + networks", "osl-knee-ankle", (eq, imp))]
    print(f"{'capture':13} {'leg':17} {'rig':22} {'knee RMSD':>9} {'ankle RMSD':>10} {'knee swing pk':>13} "
          f"{'stance %':>8} {'mean load in stance N':>21}")
    for cname, fname in CAPTURES.items():
        rec = read(a.corpus / fname)
        for label, slug, models in legs:
            variants = [("realistic", "realistic", None), ("ideal", "ideal", None)]
            if slug == "osl-knee-ankle":
                variants.append(("realistic, no latency", "realistic", 0))
            for vname, rig, lag in variants:
                saved = dict(_thigh.THIGH_ASSUMPTIONS["sensor_latency_periods"])
                if lag is not None:
                    _thigh.THIGH_ASSUMPTIONS["sensor_latency_periods"] = {**saved, "value": lag}
                try:
                    run = _thigh.simulate_socket(rec, prosthesis(slug), 1.0, a.duration_s, 1, MASS_KG, reference=rec,
                                                 rig=rig, model_equilibrium=models and models[0],
                                                 model_impedance=models and models[1])
                finally:
                    _thigh.THIGH_ASSUMPTIONS["sensor_latency_periods"] = saved
                m = run.metrics
                fz = run.records[:, K.R_GRF + 2]  # the vertical load the leg's sensors read
                load = float(np.mean(fz[fz > 20.0])) if np.any(fz > 20.0) else float("nan")
                knee = m.get("knee", {})
                print(f"{cname:13} {label:17} {vname:22} {knee.get('rmsd_vs_reference_deg', float('nan')):9.2f} "
                      f"{m['ankle']['rmsd_vs_reference_deg']:10.2f} {knee.get('peak_flexion_swing_deg', float('nan')):13.1f} "
                      f"{m.get('stance_percent') or float('nan'):8.1f} {load:21.0f}")
    print("OSL-DNN paper, bypass test (Table II, AB1/AB2/AB3): knee " + " / ".join(map(str, PAPER_RMSD_DEG["knee"]))
          + ", ankle " + " / ".join(map(str, PAPER_RMSD_DEG["ankle"])))


if __name__ == "__main__":
    main()
