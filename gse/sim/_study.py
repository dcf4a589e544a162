"""Study tables from a grid of runs' metrics: tracking-error reductions, Table IV, SI (Fig. 10)."""

from __future__ import annotations

import numpy as np
from scipy import stats

AXES = ("x", "y", "z")
WRENCH = ("fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm")


def _paired_p(a, b) -> float | None:
    """Two-sided paired t-test p over strides (position vs ann); None when it cannot be formed."""
    n = min(len(a), len(b))
    if n < 3:
        return None
    a, b = np.asarray(a[:n]), np.asarray(b[:n])
    if np.allclose(a, b):
        return 1.0
    return float(stats.ttest_rel(a, b).pvalue)


def models_key(run: dict) -> tuple | None:
    """The (equilibrium, impedance) model ids that drove a run's OSL, or None: an OSL run driven by
    trained models is its own arm of a study beside the same prosthesis's finite-state runs."""
    m = run.get("models")
    if not m:
        return None
    return (m.get("equilibrium"), m.get("impedance"))


def _arm(r: dict) -> dict:
    k = models_key(r)
    return {"models": {"equilibrium": k[0], "impedance": k[1]}} if k else {}


def _by_cell(runs: list[dict]) -> dict:
    return {(r["prosthesis"], models_key(r) or (), float(r["speed_mps"]), r["controller"]): r for r in runs}


def reduction_rows(runs: list[dict]) -> list[dict]:
    """The ANN against direct position control, per arm (prosthesis, and for the OSL its models) and
    speed: percent reduction of the baseline's RMSE per axis; with per-stride RMSEs (``per_stride``) also
    the paired t-test's p (position and velocity norms, and per axis), else None. A pair whose runs
    carry no tracking errors is left out."""
    by = _by_cell(runs)
    reductions = []
    for (p, m, s, c), r in sorted(by.items()):
        if c != "ann" or (p, m, s, "position") not in by:
            continue
        b = by[(p, m, s, "position")]
        if not r.get("tracking") or not b.get("tracking"):
            continue
        pos = {a: 100.0 * (1 - r["tracking"]["position_rmse_m"][a] / b["tracking"]["position_rmse_m"][a]) for a in AXES}
        vel = {a: 100.0 * (1 - r["tracking"]["velocity_rmse_mps"][a] / b["tracking"]["velocity_rmse_mps"][a]) for a in AXES}
        row = {"prosthesis": p, **_arm(r), "speed_mps": s, "position_percent": pos, "velocity_percent": vel,
               "position_percent_mean": float(np.mean(list(pos.values()))),
               "velocity_percent_mean": float(np.mean(list(vel.values()))),
               "p_value": None, "p_value_velocity": None, "p_values": None, "n_strides": None}
        if r.get("per_stride") and b.get("per_stride"):
            nb = np.linalg.norm([b["per_stride"]["position_rmse_m"][a] for a in AXES], axis=0)
            na = np.linalg.norm([r["per_stride"]["position_rmse_m"][a] for a in AXES], axis=0)
            nbv = np.linalg.norm([b["per_stride"]["velocity_rmse_mps"][a] for a in AXES], axis=0)
            nav = np.linalg.norm([r["per_stride"]["velocity_rmse_mps"][a] for a in AXES], axis=0)
            row.update({"p_value": _paired_p(nb, na), "p_value_velocity": _paired_p(nbv, nav),
                        "p_values": {a: _paired_p(b["per_stride"]["position_rmse_m"][a],
                                                  r["per_stride"]["position_rmse_m"][a]) for a in AXES},
                        "n_strides": int(min(len(nb), len(na)))})
        reductions.append(row)
    return reductions


def study_tables(runs: list[dict]) -> dict:
    """``runs``: metrics dicts of `simulate` (with prosthesis, speed_mps, controller and per_stride).

    Returns {"reductions": [...], "interface_table": [...], "symmetry_table": [...]}: reductions per
    prosthesis and speed (ann against position; percent of the baseline's RMSE per axis; p from a
    paired t-test on per-stride position RMSE norms, plus per-axis p), Table IV rows (mean (SD) of
    per-stride interface means per speed) and the SI rows of Fig. 10.
    """
    by = _by_cell(runs)
    reductions = reduction_rows(runs)
    interface = [{"prosthesis": p, **_arm(r), "speed_mps": s, "controller": c, "mean": dict(r["interface"]["mean"]),
                  "sd": dict(r["interface"]["sd"]), "frame": r["interface"].get("frame", "sensor")}
                 for (p, m, s, c), r in sorted(by.items())]
    symmetry = []
    for (p, m, s, c), r in sorted(by.items()):
        for e in r.get("symmetry", []):
            symmetry.append({"prosthesis": p, **_arm(r), "speed_mps": s, "controller": c, **e})
    out = {"reductions": reductions, "interface_table": interface, "symmetry_table": symmetry}
    legs = leg_table(runs)
    if legs:
        out["leg_table"] = legs
    return out


JOINT_FIELDS = ("rmsd_vs_reference_deg", "angle_range_deg", "reference_range_deg", "peak_flexion_swing_deg",
                "stance_flexion_deg", "n_cycles")


def leg_table(runs: list[dict]) -> list[dict]:
    """Knee, foot and knee–ankle runs side by side (issue 14): per run its leg controller (passive
    hydraulics, the OSL's finite-state impedance or the OSL driven by two trained models), knee and
    ankle RMSD against the replayed capture's sound-side cycle, range, peak swing and stance flexion,
    their SI, and the run's GRF peak, stance and interface load."""
    rows = []
    for r in runs:
        if r.get("leg_layout") in (None, "hip"):
            continue
        si = {e["parameter"]: e.get("si_percent_mean") for e in r.get("symmetry", [])}
        row = {"prosthesis": r["prosthesis"], **_arm(r), "speed_mps": float(r["speed_mps"]),
               "controller": r["controller"], "leg_layout": r["leg_layout"], "leg_controller": r.get("leg_controller"),
               "trial_id": r.get("trial_id"), "grf_peak_n": (r.get("grf") or {}).get("peak_n"),
               "stance_percent": r.get("stance_percent"),
               "interface_fz_n": ((r.get("interface") or {}).get("mean") or {}).get("fz_n")}
        for j in ("knee", "ankle"):
            if isinstance(r.get(j), dict):
                row[j] = {k: r[j].get(k) for k in JOINT_FIELDS}
                row[j]["si_percent"] = si.get(f"{j}_angle")
        if r.get("osl_commands"):
            row["osl_commands_mean"] = dict(zip(r["osl_commands"]["columns"][1:], r["osl_commands"]["mean"]))
        rows.append(row)
    rows.sort(key=lambda x: (x["speed_mps"], x["prosthesis"], models_key(x) or (), x["controller"]))
    return rows


# --- compact runs, ablation and robust ranking -------------------------------------------------

def compact_metrics(metrics: dict) -> dict:
    """What a study needs of one run for its ablation and ranking (not its streams): tracking RMSE per
    axis, mean interface fz, GRF peak, stance and the mean SI per parameter."""
    tr = metrics["tracking"]
    return {"position_rmse_m": dict(tr["position_rmse_m"]), "velocity_rmse_mps": dict(tr["velocity_rmse_mps"]),
            "interface_fz_n": float(metrics["interface"]["mean"]["fz_n"]),
            "grf_peak_n": float(metrics["grf"]["peak_n"]), "stance_percent": metrics.get("stance_percent"),
            "si_percent": {e["parameter"]: e.get("si_percent_mean") for e in metrics.get("symmetry", [])}}


def _pct(run: dict, base: dict, key: str) -> dict:
    return {a: 100.0 * (1 - run[key][a] / base[key][a]) for a in AXES}


def ablation_table(baselines: dict, full: dict, parts_runs: list[dict]) -> list[dict]:
    """Error reduction of the ANN with some of its parts against direct position control.

    ``baselines``/``full``: {(prosthesis, speed): compact position run / compact full-ANN run};
    ``parts_runs``: compact ANN runs with ``prosthesis``, ``speed_mps`` and ``ann_parts``. One row
    per (prosthesis, speed, parts), the full ANN's row included (parts: all three)."""
    from gse.control import ANN_PARTS

    rows = []
    entries = [(r["prosthesis"], float(r["speed_mps"]), tuple(r["ann_parts"]), r) for r in parts_runs if "error" not in r]
    entries += [(p, s, ANN_PARTS, r) for (p, s), r in full.items()]
    order = {c: i for i, c in enumerate(sorted({e[2] for e in entries}, key=lambda t: (len(t), [ANN_PARTS.index(x) for x in t])))}
    for p, s, parts, r in sorted(entries, key=lambda e: (e[0], e[1], order[e[2]])):
        b = baselines.get((p, s))
        if b is None:
            continue
        pos = _pct(r, b, "position_rmse_m")
        rows.append({"prosthesis": p, "speed_mps": s, "parts": list(parts), "position_percent": pos,
                     "position_percent_mean": float(np.mean(list(pos.values()))),
                     "velocity_percent": _pct(r, b, "velocity_rmse_mps"),
                     "grf_peak_n": r["grf_peak_n"], "baseline_grf_peak_n": b["grf_peak_n"],
                     "interface_fz_n": r["interface_fz_n"]})
    return rows


def _norm_mm(r):
    return 1000.0 * float(np.linalg.norm([r["position_rmse_m"][a] for a in AXES]))


def _si(name):
    def f(r):
        v = (r.get("si_percent") or {}).get(name)
        return None if v is None or not np.isfinite(v) else abs(float(v))
    return f


# measure → (label, value of a compact run; smaller is better)
RANKING_MEASURES = {
    "hip_angle_si_percent": ("hip-angle SI, |%| (Fig. 10)", _si("hip_angle")),
    "grf_si_percent": ("vertical GRF SI, |%| (Fig. 10)", _si("grf_vertical")),
    "interface_fz_n": ("mean interface |fz|, N (Table IV)", lambda r: abs(r["interface_fz_n"])),
    "tracking_error_mm": ("pelvic position RMSE, mm (Figs. 6–7)", _norm_mm),
}


def _orders(values: dict[str, dict], slugs: list[str], speeds: list[float]):
    """values[slug][speed] → {scope: order} for each speed and for the mean over speeds (scope None);
    a scope is left out where a prosthesis lacks a value."""
    out = {}
    for scope in [*speeds, None]:
        vs = {}
        for sl in slugs:
            per = values.get(sl, {})
            if scope is None:
                xs = [per.get(sp) for sp in speeds]
                vs[sl] = None if any(x is None for x in xs) else float(np.mean(xs))
            else:
                vs[sl] = per.get(scope)
        if any(v is None for v in vs.values()):
            continue
        out[scope] = (sorted(slugs, key=lambda sl: (vs[sl], slugs.index(sl))), vs)
    return out


def ranking_table(nominal: list[dict], draws: list[dict], controller: str) -> list[dict]:
    """Order of the prostheses per measure (best first) in the nominal grid, and the fraction of
    sensitivity draws that keep it.

    ``nominal``/``draws``: compact runs with ``prosthesis``, ``speed_mps``, ``controller`` (and
    ``draw`` for the draws). Rows per measure for each speed and for the mean over speeds
    (``speed_mps`` None); ``robust_fraction`` is over the draws complete for that scope, ``pairs``
    gives, for each pair in the nominal order, the fraction of draws in which the better stays better."""
    slugs = list(dict.fromkeys(r["prosthesis"] for r in nominal))
    speeds = sorted({float(r["speed_mps"]) for r in nominal})

    def table(rows, fn):
        t: dict[str, dict] = {}
        for r in rows:
            if r.get("controller") != controller or "error" in r:
                continue
            v = fn(r)
            if v is not None:
                t.setdefault(r["prosthesis"], {})[float(r["speed_mps"])] = v
        return t

    by_draw: dict[int, list[dict]] = {}
    for r in draws:
        by_draw.setdefault(int(r["draw"]), []).append(r)
    out = []
    for measure, (label, fn) in RANKING_MEASURES.items():
        nom = _orders(table(nominal, fn), slugs, speeds)
        per_draw = [_orders(table(rows, fn), slugs, speeds) for _, rows in sorted(by_draw.items())]
        for scope, (order, values) in nom.items():
            got = [d[scope][0] for d in per_draw if scope in d]
            n = len(got)
            pairs = []
            for i in range(len(order)):
                for j in range(i + 1, len(order)):
                    a, b = order[i], order[j]
                    pairs.append({"better": a, "worse": b,
                                  "fraction": (sum(1 for g in got if g.index(a) < g.index(b)) / n) if n else None})
            spread = {}
            for sl in slugs:
                xs = [d[scope][1][sl] for d in per_draw if scope in d]
                if xs:
                    spread[sl] = [float(np.percentile(xs, 5)), float(np.percentile(xs, 95))]
            out.append({"measure": measure, "label": label, "speed_mps": scope, "controller": controller,
                        "order": order, "values": values,
                        "robust_fraction": (sum(1 for g in got if g == order) / n) if n else None,
                        "best_fraction": (sum(1 for g in got if g[0] == order[0]) / n) if n else None,
                        "pairs": pairs, "draws": n, "spread_5_95": spread})
    return out
