"""The GSE paper's study-level evaluations (Figs. 8, 9 and 10) with paired statistics over strides.

    from gse.sim import stride_curves, study_evaluation
    curves = [stride_curves(run_recording, run["per_stride"]["start_s"], run["evaluation_window_s"][1]) ...]
    ev = study_evaluation(run_results, curves, reference_stance=[55.9, 68.7])

Pairing: every run of a study replays the same capture, and its strides are the reference strides
(``per_stride.start_s``), so stride i of the position run and stride i of the ANN run (or of two
prostheses under one controller) move the pelvis through the same motion; they are paired by index.
Test: Wilcoxon signed-rank, two-sided (exact for small samples without ties, scipy's choice), on the
paired differences; the p-values of one table are corrected together by Holm's step-down method.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy import stats

from gse.gait._symmetry import symmetry_index
from gse.recording import Recording

PERCENT = np.linspace(0.0, 100.0, 101)
EARLY_STANCE_PERCENT = (0.0, 15.0)  # loading response, the "beginning of the stance phase" of Fig. 8
STANCE_THRESHOLD_N = 20.0
G = 9.81

STATISTICS = {
    "test": "Wilcoxon signed-rank test, two-sided, on paired strides (stride i of each run replays the same "
            "reference stride of the capture); exact for small samples without ties",
    "correction": "Holm–Bonferroni step-down within each table (symmetry_change; hip_kinematics.hdp_differences; "
                  "gait_phases.controller_differences); 'p_value' is the corrected value, 'p_value_raw' the "
                  "uncorrected one",
    "alpha": 0.05,
    "note": "the paper gives p-values without naming its test; its figures are shown beside ours for comparison, "
            "not as targets",
}

# The paper's figures (GSE, section IV-B), for display beside ours.
PAPER = {
    "fig10": {"joint_angle_symmetry_improvement_percent": 10.5, "joint_velocity_symmetry_improvement_percent": 11.7,
              "velocity_p": 0.009, "joint_torque_symmetry_improvement_percent": 8.0,
              "grf_symmetry_improvement_percent": 6.0, "torque_grf_p": 0.013,
              "active_hdp_grf_si_percent_up_to": 31.5},
    "fig9": {"mean_grf_ann_minus_position_end_of_stance_n_per_cm2": 5.0, "p": 0.023,
             "max_plantar_force_increase_high_speed_n_per_cm2": 7.0,
             "swing_initiation_increase_percent": 11.34, "swing_initiation_p": 0.018,
             "phase_proportion_closer_to_reference_percent": 24.86, "phase_proportion_p": 0.027},
    "fig8": {"early_stance_acceleration_passive_over_rcm_percent": [20.0, 33.0],
             "mean_angle_rcm_minus_7e7_deg": 21.5, "mean_angle_rcm_minus_helix_deg": 17.3, "p": 0.013,
             "max_extension_percent": {"rcm-hdp": 55.0, "passive": 21.0, "able-bodied": 60.0},
             "rcm_moment_range_nm_per_kg": [-0.15, 0.46]},
}

# Fig. 10 parameters: (SI row parameter, per-stride key, scale of the per-stride value to the row's units)
_SI_PARAMETERS = (("hip_angle", "hip_angle_range_deg", np.pi / 180.0),
                  ("hip_velocity", "hip_velocity_range_rad_s", 1.0),
                  ("hip_moment", "hip_moment_peak_nm_per_kg", 1.0),
                  ("grf_vertical", "grf_peak_n", None))  # None: per kg of the run's body mass
_PAPER_FIG10 = {"hip_angle": ("joint_angle_symmetry_improvement_percent", None),
                "hip_velocity": ("joint_velocity_symmetry_improvement_percent", "velocity_p"),
                "hip_moment": ("joint_torque_symmetry_improvement_percent", "torque_grf_p"),
                "grf_vertical": ("grf_symmetry_improvement_percent", "torque_grf_p")}


def holm(p_values: list[float | None]) -> list[float | None]:
    """Holm's step-down adjusted p-values (None stays None)."""
    idx = [i for i, p in enumerate(p_values) if p is not None and np.isfinite(p)]
    out: list[float | None] = [None] * len(p_values)
    m = len(idx)
    running = 0.0
    for rank, i in enumerate(sorted(idx, key=lambda i: p_values[i])):
        running = max(running, min(1.0, (m - rank) * float(p_values[i])))
        out[i] = running
    return out


def paired_test(a, b) -> dict:
    """Wilcoxon signed-rank test of b − a over paired strides (truncated to the shorter)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n = min(a.size, b.size)
    a, b = a[:n], b[:n]
    ok = np.isfinite(a) & np.isfinite(b)
    d = b[ok] - a[ok]
    out = {"n_pairs": int(d.size), "mean_difference": float(d.mean()) if d.size else None,
           "median_difference": float(np.median(d)) if d.size else None, "p_value_raw": None, "statistic": None}
    if d.size < 3:
        out["why_no_p"] = "fewer than 3 paired strides"
        return out
    if np.allclose(d, 0.0):
        out["p_value_raw"] = 1.0
        return out
    r = stats.wilcoxon(d)
    out["p_value_raw"] = float(r.pvalue)
    out["statistic"] = float(r.statistic)
    return out


def stride_curves(recording: Recording, starts_s, end_s: float, *, side: str = "left",
                  threshold_n: float = STANCE_THRESHOLD_N) -> dict:
    """Per-stride curves of a simulated run's prosthetic side at 0…100 % of each reference stride:
    hip angle (deg), hip angular velocity (deg/s), vertical GRF (N); and per stride the swing initiation
    (% of the stride at which the foot leaves the ground for the last time) and the stance share."""
    s = "l" if side == "left" else "r"
    starts = np.asarray(starts_s, dtype=float)
    ends = np.append(starts[1:], float(end_s))
    out: dict = {"start_s": starts.tolist(), "duration_s": (ends - starts).tolist()}
    at = starts[:, None] + (ends - starts)[:, None] * (PERCENT[None, :] / 100.0)
    ja = recording.streams.get("joint_angles")
    if ja is not None and ja.has(f"hip_flexion_{s}"):
        out["hip_angle_deg"] = np.degrees(np.interp(at, ja.time, ja.channel(f"hip_flexion_{s}")))
    jv = recording.streams.get("joint_velocities")
    if jv is not None and jv.has(f"hip_flexion_{s}"):
        out["hip_velocity_deg_s"] = np.degrees(np.interp(at, jv.time, jv.channel(f"hip_flexion_{s}")))
    elif "hip_angle_deg" in out:
        dt = (ends - starts)[:, None] / 100.0
        out["hip_velocity_deg_s"] = np.gradient(out["hip_angle_deg"], axis=1) / dt
    grf = recording.streams.get(f"grf_{side}")
    if grf is not None and grf.has("fz"):
        fz = grf.channel("fz")
        out["grf_n"] = np.interp(at, grf.time, fz)
        swing, stance = [], []
        for a, b in zip(starts, ends):
            sel = (grf.time >= a) & (grf.time < b)
            loaded = fz[sel] > threshold_n
            if loaded.size == 0:
                swing.append(np.nan)
                stance.append(np.nan)
                continue
            stance.append(100.0 * loaded.mean())
            off = np.flatnonzero(loaded[:-1] & ~loaded[1:])  # loaded -> unloaded
            swing.append(100.0 * (off[-1] + 1) / loaded.size if off.size else np.nan)
        out["swing_initiation_percent"] = np.array(swing)
        out["stance_percent"] = np.array(stance)
    return out


def _per_stride_kinematics(c: dict) -> dict:
    """Fig. 8 figures per stride from :func:`stride_curves`."""
    out = {}
    if "hip_angle_deg" in c:
        ang = np.asarray(c["hip_angle_deg"])
        out["mean_hip_angle_deg"] = ang.mean(axis=1)
        out["max_extension_percent"] = PERCENT[np.argmin(ang, axis=1)]  # flexion-positive: extension is the minimum
    if "hip_velocity_deg_s" in c:
        vel = np.asarray(c["hip_velocity_deg_s"])
        out["mean_hip_velocity_deg_s"] = vel.mean(axis=1)
        dt = np.asarray(c["duration_s"])[:, None] / 100.0
        acc = np.gradient(vel, axis=1) / dt
        lo, hi = EARLY_STANCE_PERCENT
        sel = (PERCENT >= lo) & (PERCENT <= hi)
        out["early_stance_acceleration_deg_s2"] = np.abs(acc[:, sel]).mean(axis=1)
    return out


def _stats(x) -> dict:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return {"mean": float(x.mean()) if x.size else None, "sd": float(x.std(ddof=1)) if x.size > 1 else None,
            "n": int(x.size)}


def _mass(run: dict) -> float | None:
    g = run.get("grf") or {}
    if g.get("peak_n") and g.get("peak_n_per_kg"):
        return float(g["peak_n"]) / float(g["peak_n_per_kg"])
    return None


def _per_stride_si(run: dict, parameter: str, key: str, scale: float | None) -> np.ndarray | None:
    """SI per stride of one parameter against the run's own reference value (the replayed capture's intact
    side, as in its ``symmetry`` rows), X_L the prosthesis."""
    row = next((r for r in run.get("symmetry") or [] if r.get("parameter") == parameter), None)
    vals = (run.get("per_stride") or {}).get(key)
    if row is None or row.get("reference_value") is None or not vals:
        return None
    x = np.asarray(vals, dtype=float)
    if scale is None:
        m = _mass(run)
        if not m:
            return None
        x = x / m
    else:
        x = x * scale
    return np.atleast_1d(symmetry_index(np.full(x.size, float(row["reference_value"])), x))


def symmetry_change(runs: list[dict]) -> tuple[list[dict], list[dict]]:
    """Fig. 10: per prosthesis, speed and parameter the mean SI under position and under ANN control, the
    change of |SI| and a paired test over strides (Holm over the table); and the grid's mean per parameter
    beside the paper's."""
    by = {(r["prosthesis"], float(r["speed_mps"]), r["controller"]): r for r in runs}
    rows = []
    for (p, s, c), ann in sorted(by.items()):
        if c != "ann" or (p, s, "position") not in by:
            continue
        pos = by[(p, s, "position")]
        for parameter, key, scale in _SI_PARAMETERS:
            a = _per_stride_si(pos, parameter, key, scale)
            b = _per_stride_si(ann, parameter, key, scale)
            if a is None or b is None:
                continue
            t = paired_test(np.abs(a), np.abs(b))
            rows.append({"prosthesis": p, "speed_mps": s, "parameter": parameter,
                         "position_si_percent": _stats(a)["mean"], "ann_si_percent": _stats(b)["mean"],
                         "position_abs_si_percent": _stats(np.abs(a))["mean"],
                         "ann_abs_si_percent": _stats(np.abs(b))["mean"],
                         "abs_si_change_percent": t["mean_difference"], "n_strides": t["n_pairs"],
                         "p_value_raw": t["p_value_raw"],
                         "against": "the replayed capture's intact side (the run's symmetry reference)"})
    for row, p in zip(rows, holm([r["p_value_raw"] for r in rows])):
        row["p_value"] = p
    summary = []
    for parameter, *_ in _SI_PARAMETERS:
        sel = [r for r in rows if r["parameter"] == parameter and r["position_abs_si_percent"] is not None]
        if not sel:
            continue
        pos = np.mean([r["position_abs_si_percent"] for r in sel])
        ann = np.mean([r["ann_abs_si_percent"] for r in sel])
        key, pkey = _PAPER_FIG10[parameter]
        summary.append({"parameter": parameter, "position_abs_si_percent": float(pos), "ann_abs_si_percent": float(ann),
                        "improvement_points": float(pos - ann), "n_cells": len(sel),
                        "paper_improvement_percent": PAPER["fig10"][key],
                        "paper_p": PAPER["fig10"][pkey] if pkey else None})
    return rows, summary


def _pressure(run: dict) -> float | None:
    v = (run.get("grf") or {}).get("peak_pressure_n_per_cm2")
    return float(v) if isinstance(v, (int, float)) else None


def gait_phases(runs: list[dict], curves: list[dict | None], reference_stance: list[float] | None) -> dict:
    """Fig. 9: per run mean GRF per cycle, stance/swing proportions and swing initiation against the
    reference's; per prosthesis and speed, ANN against position (paired strides, Holm)."""
    mid = float(np.mean(reference_stance)) if reference_stance else None
    per_run, keyed = [], {}
    for run, c in zip(runs, curves):
        c = c or {}
        m = _mass(run)
        stance = np.asarray(c.get("stance_percent", (run.get("per_stride") or {}).get("stance_percent") or []),
                            dtype=float)
        swing_init = np.asarray(c.get("swing_initiation_percent", []), dtype=float)
        grf = np.asarray(c["grf_n"]) / m if "grf_n" in c and m else None
        mean_grf = grf.mean(axis=1) if grf is not None else np.array([])
        row = {"prosthesis": run["prosthesis"], "speed_mps": float(run["speed_mps"]), "controller": run["controller"],
               "stance_percent": _stats(stance), "swing_percent": _stats(100.0 - stance),
               "swing_initiation_percent": _stats(swing_init), "mean_grf_n_per_kg": _stats(mean_grf),
               "reference_stance_percent": list(reference_stance) if reference_stance else None}
        gait = run.get("gait") or {}
        for k in ("stance_percent", "swing_initiation_percent"):
            if isinstance(gait.get(k), (int, float)):
                row[f"run_{k}"] = float(gait[k])  # the run's own figure where the simulation reports one
        if _pressure(run) is not None:
            row["peak_pressure_n_per_cm2"] = _pressure(run)
        if mid is not None and stance.size:
            row["stance_distance_from_reference_points"] = float(np.nanmean(np.abs(stance - mid)))
            row["stance_within_reference"] = bool(reference_stance[0] <= np.nanmean(stance) <= reference_stance[1])
        per_run.append(row)
        keyed[(run["prosthesis"], float(run["speed_mps"]), run["controller"])] = (stance, swing_init, mean_grf)
    diffs = []
    for (p, s, c), (st_a, sw_a, g_a) in sorted(keyed.items()):
        if c != "ann" or (p, s, "position") not in keyed:
            continue
        st_p, sw_p, g_p = keyed[(p, s, "position")]
        tests = [("swing_initiation_percent", sw_p, sw_a), ("mean_grf_n_per_kg", g_p, g_a)]
        if mid is not None:
            tests.append(("stance_distance_from_reference_points", np.abs(st_p - mid), np.abs(st_a - mid)))
        for measure, a, b in tests:
            t = paired_test(a, b)
            if not t["n_pairs"]:
                continue
            diffs.append({"prosthesis": p, "speed_mps": s, "measure": measure, "ann_minus_position": t["mean_difference"],
                          "n_strides": t["n_pairs"], "p_value_raw": t["p_value_raw"]})
    for row, p in zip(diffs, holm([d["p_value_raw"] for d in diffs])):
        row["p_value"] = p
    return {"runs": per_run, "controller_differences": diffs, "paper": PAPER["fig9"],
            "reference_stance_percent": list(reference_stance) if reference_stance else None,
            "note": "stance/swing from the prosthetic foot's vertical GRF above 20 N within each reference stride; "
                    "swing initiation: the last loaded→unloaded crossing, % of the stride; plantar pressure is the "
                    "run's own figure where the simulation reports one (grf.peak_pressure_n_per_cm2)"}


def hip_kinematics(runs: list[dict], curves: list[dict | None]) -> dict:
    """Fig. 8: per run the hip angle and velocity per cycle, early-stance joint acceleration and the timing
    of maximum extension; per speed and controller, the mean-angle difference between each pair of HDPs
    (paired strides, Holm) and the early-stance acceleration of each HDP against the RCM HDP's."""
    per_run, keyed = [], {}
    for run, c in zip(runs, curves):
        k = _per_stride_kinematics(c or {})
        if not k:
            continue
        row = {"prosthesis": run["prosthesis"], "speed_mps": float(run["speed_mps"]), "controller": run["controller"],
               **{name: _stats(v) for name, v in k.items()}}
        if c and "hip_angle_deg" in c:
            row["mean_curve_hip_angle_deg"] = [float(v) for v in np.asarray(c["hip_angle_deg"]).mean(axis=0)]
        per_run.append(row)
        keyed[(run["prosthesis"], float(run["speed_mps"]), run["controller"])] = k
    diffs = []
    groups: dict[tuple, list[str]] = {}
    for (p, s, c) in keyed:
        groups.setdefault((s, c), []).append(p)
    for (s, c), ps in sorted(groups.items()):
        for a, b in itertools.combinations(sorted(ps), 2):
            ka, kb = keyed[(a, s, c)], keyed[(b, s, c)]
            if "mean_hip_angle_deg" not in ka or "mean_hip_angle_deg" not in kb:
                continue
            t = paired_test(ka["mean_hip_angle_deg"], kb["mean_hip_angle_deg"])
            diffs.append({"speed_mps": s, "controller": c, "prosthesis_a": a, "prosthesis_b": b,
                          "mean_angle_b_minus_a_deg": t["mean_difference"], "n_strides": t["n_pairs"],
                          "p_value_raw": t["p_value_raw"]})
    for row, p in zip(diffs, holm([d["p_value_raw"] for d in diffs])):
        row["p_value"] = p
    accel = []
    for (s, c), ps in sorted(groups.items()):
        if "rcm-hdp" not in ps or "early_stance_acceleration_deg_s2" not in keyed[("rcm-hdp", s, c)]:
            continue
        rcm = float(np.nanmean(keyed[("rcm-hdp", s, c)]["early_stance_acceleration_deg_s2"]))
        for p in ps:
            if p == "rcm-hdp" or "early_stance_acceleration_deg_s2" not in keyed[(p, s, c)]:
                continue
            v = float(np.nanmean(keyed[(p, s, c)]["early_stance_acceleration_deg_s2"]))
            accel.append({"speed_mps": s, "controller": c, "prosthesis": p,
                          "over_rcm_percent": 100.0 * (v - rcm) / rcm if rcm else None})
    return {"runs": per_run, "hdp_differences": diffs, "early_stance_acceleration_vs_rcm": accel,
            "paper": PAPER["fig8"],
            "note": f"mean hip angle: mean of each stride's 0–100 % curve; early-stance acceleration: mean |d²θ/dt²| "
                    f"over {EARLY_STANCE_PERCENT[0]:g}–{EARLY_STANCE_PERCENT[1]:g} % of the stride; maximum extension: "
                    "the % of the stride where the flexion angle is least"}


def study_evaluation(runs: list[dict], curves: list[dict | None] | None = None,
                     reference_stance: list[float] | None = None) -> dict:
    """All three evaluations of a study. ``runs``: the `simulate` results (prosthesis, speed_mps, controller,
    per_stride, symmetry, grf, …); ``curves``: :func:`stride_curves` of each run's stored streams (or None)."""
    curves = curves if curves is not None else [None] * len(runs)
    sym, sym_summary = symmetry_change(runs)
    out = {"statistics": STATISTICS, "symmetry_change": sym, "symmetry_change_summary": sym_summary,
           "symmetry_change_paper": PAPER["fig10"],
           "gait_phases": gait_phases(runs, curves, reference_stance),
           "hip_kinematics": hip_kinematics(runs, curves)}
    if any(r.get("unsuitable_capture") for r in runs):
        out["unsuitable_capture"] = True
    return out
