"""Verdicts in plain language: what a clinician should make of a capture, a simulated run or a study.

Each function takes the numbers a result already holds (plain dicts, no database) and returns a
:class:`Verdict`: a level, a one-line headline and the points behind it, each naming the figure,
how far it lies from the reference and where the reference comes from.

Thresholds and their sources:

- **Suitability of a capture for the robot**: the GSE paper's rule (``suitable_for_robot``: mean |SI|
  of the hip-angle range < 20 % and of the knee-angle range ≤ 15 %).
- **Stance share of the gait cycle**: healthy adults stand ≈ 60 % of a cycle at their own speed
  (Perry & Burnfield 2010, *Gait Analysis: Normal and Pathological Function*, 2nd ed., ch. 1; Winter
  2009, *Biomechanics and Motor Control of Human Movement*, 4th ed.). The reference's own range (GAITRite
  Normals, adults 18–69, ``stp/Normals.txt``) marks "unusual"; outside
  :data:`~gse.gait._plausibility.STANCE_HARD_RANGE` (45–80 %) it is not ordinary walking.
- **Vertical GRF peak**: 1.0–1.3 body weights at walking speeds, i.e. ≈ 9.8–12.8 N/kg (Winter 2009;
  Keller et al. 1996, Clin Biomech 11:253–259); outside
  :data:`~gse.gait._plausibility.GRF_PEAK_BW_RANGE` (0.8–1.6 body weights) it is implausible.
- **A curve against its reference band**: a healthy mean curve lies inside the reference's mean ± 1 SD
  for most of the cycle; inside it for less than :data:`BAND_SHARE_LOW` of the cycle is reported.

Where this lab's simulation is known to differ from the GSE paper, the reason measured and written
down in ``docs/results.md`` ("Where the simulation disagrees with the paper, and why") is quoted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable

from gse.gait._analysis import HIP_SI_LIMIT_PERCENT, KNEE_SI_LIMIT_PERCENT, suitable_for_robot
from gse.gait._plausibility import G, GRF_PEAK_BW_RANGE, STANCE_HARD_RANGE

__all__ = ["BAND_SHARE_LOW", "bypass_verdict", "GRF_PEAK_HEALTHY_N_PER_KG", "KNOWN_DIFFERENCES", "STANCE_HEALTHY_PERCENT", "Verdict",
           "capture_verdict", "run_verdict", "study_verdict"]

STANCE_HEALTHY_PERCENT = 60.0
GRF_PEAK_HEALTHY_BW = (1.0, 1.3)
GRF_PEAK_HEALTHY_N_PER_KG = (GRF_PEAK_HEALTHY_BW[0] * G, GRF_PEAK_HEALTHY_BW[1] * G)
BAND_SHARE_LOW = 50.0  # % of the cycle inside the reference's mean ± 1 SD
CLOSE_TO_PAPER_POINTS = 15.0  # a reduction within this many percentage points of the paper's is "close"

STANCE_SOURCE = ("healthy stance ≈ 60 % of the cycle (Perry & Burnfield 2010; Winter 2009); reference range: "
                 "GAITRite Normals, adults 18–69")
GRF_SOURCE = ("healthy vertical GRF peaks 1.0–1.3 body weights, ≈ 10–13 N/kg, at walking speeds (Winter 2009; "
              "Keller et al. 1996, Clin Biomech 11:253–259)")
SUITABILITY_SOURCE = (f"GSE paper's rule: hip-angle |SI| < {HIP_SI_LIMIT_PERCENT:g} % and knee-angle |SI| ≤ "
                      f"{KNEE_SI_LIMIT_PERCENT:g} %")

# Measured reasons for this lab's known differences from the GSE paper (docs/results.md).
RESULTS_DOC = "docs/results.md, “Where the simulation disagrees with the paper, and why”"
KNOWN_DIFFERENCES = {
    "reductions": (
        "The gain comes from the force feed-forward τ_HDP, not from the network: fed the measured interface "
        "wrench, it cancels most of the leg's load on the robot before it becomes a tracking error, and the "
        "simulated rig passes that wrench on with no drive elasticity, backlash, loop latency or sensor delay, so "
        "the cancellation is nearly exact (the paper's rig has all four). The ablation shows τ_HDP alone gives "
        "77–86 % in x at 1.0 m/s, the network alone ≈ 0 %.", RESULTS_DOC + ", item 1"),
    "reductions_realistic": (
        "On the realistic rig (drive compliance, loop latency, sensor noise and filtering, encoder quantisation, "
        "leg and deck compliance) the full ANN's reduction falls from 81–91 % (x) on the ideal rig to 61–71 %, "
        "closer to the paper's 45 % but still above it: the force feed-forward τ_HDP still carries most of the "
        "gain and the observer adds to it, while the RBF network adds nothing (on the Otto 7E7 alone it makes x "
        "and z worse; the cause is not investigated).",
        "docs/results.md, “The same ablation on the realistic rig”"),
    "stance": (
        "With the knee and ankle locked (as in the paper's tests) a rigid leg cannot follow the healthy pelvis' "
        "3.5 cm drop from mid-stance to double support that a person absorbs with 15–20° of stance knee flexion: "
        "the foot is pressed into the belt at the pelvic lows and lifts off at mid-stance, so stance is 27–35 % "
        "of the cycle and the vertical GRF comes in short peaks.", RESULTS_DOC + ", items 3–4"),
    # a low vertical GRF peak with an ordinary stance: what is measured, and that no cause specific to the
    # run is (the locked-knee cause above explains a short stance, which such a run does not have)
    "grf_low": (
        "The robot drives the socket along the replayed pelvic path, so the belt's reaction is set by the "
        "leg's compliance and its overlap with the belt, not by a person's weight: with knees and the OSL on "
        "the realistic rig the leg carries 13–28 % of body weight in stance. No cause specific to this "
        "prosthesis is measured.",
        "docs/results.md, “Why the rig's figures are worse than the paper's bypass test”, item 1"),
}


@dataclass
class Verdict:
    """``level``: "good", "caution", "bad" or "unknown"; ``headline``: one sentence; ``points``: the
    reasons, each a sentence with its figures; ``sources``: where the thresholds come from."""

    level: str
    headline: str
    points: list[str] = field(default_factory=list)
    sources: list[str] = field(default_factory=list)
    codes: list[str] = field(default_factory=list)  # machine-readable findings ("stance_low", "grf_low", ...)

    def to_dict(self) -> dict[str, Any]:
        return {"level": self.level, "headline": self.headline, "points": list(self.points),
                "sources": list(self.sources), "codes": list(self.codes)}


def _f(v: Any) -> float | None:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if x == x and abs(x) != float("inf") else None


def _pct(v: float) -> str:
    return f"{v:.0f} %" if abs(v - round(v)) < 0.05 or abs(v) >= 10 else f"{v:.1f} %"


# --- a capture -----------------------------------------------------------------------------------

def _suitability_point(analysis: dict) -> tuple[bool | None, str]:
    s = analysis.get("suitability") or {}
    hip, knee = _f(s.get("hip_angle_si_percent")), _f(s.get("knee_angle_si_percent"))
    ok = analysis.get("suitable")
    if ok is None:
        ok = suitable_for_robot(hip, knee)
    if ok is None:
        why = s.get("reason") or "the hip and knee angles of both sides are needed over paired cycles"
        return None, f"Suitability for the robot is not known: {why}."
    parts = []
    if hip is not None:
        over = hip - HIP_SI_LIMIT_PERCENT
        parts.append(f"hip-angle |SI| {hip:.1f} % (limit < {HIP_SI_LIMIT_PERCENT:g} %"
                     + (f", {over:.1f} points over" if over >= 0 else "") + ")")
    if knee is not None:
        over = knee - KNEE_SI_LIMIT_PERCENT
        parts.append(f"knee-angle |SI| {knee:.1f} % (limit ≤ {KNEE_SI_LIMIT_PERCENT:g} %"
                     + (f", {over:.1f} points over" if over > 0 else "") + ")")
    if ok:
        return True, "Suitable for the robot: the two sides are symmetric enough to replay, " + " and ".join(parts) + "."
    return False, ("Not suitable for the robot: the two sides differ too much to replay as a healthy walk, "
                   + " and ".join(parts) + ".")


def capture_verdict(analysis: dict | None, labels: dict[str, str] | None = None) -> Verdict:
    """A capture's verdict from its gait analysis document: suitable for the robot or not and why, the
    plausibility flags, and what lies outside the reference band (and by how much)."""
    labels = labels or {}
    if not analysis:
        return Verdict("unknown", "No verdict yet: this capture has not been analysed.")
    ok, suit = _suitability_point(analysis)
    points, codes = [suit], ["suitable" if ok else "unsuitable" if ok is False else "suitability_unknown"]
    flags = list((analysis.get("plausibility") or {}).get("flags") or [])
    bad_flags = [f for f in flags if f.get("severity") == "implausible"]
    points += [f["message"] for f in flags]
    codes += [f"{f.get('code')}_{f.get('severity')}" for f in flags]
    cmp = analysis.get("reference_comparison") or {}
    outside = []
    inside = []
    for r in cmp.get("curves") or []:
        share = _f(r.get("within_1sd_percent"))
        if share is None:
            continue
        name = labels.get(r["quantity"], r["quantity"].replace("_", " "))
        if share < BAND_SHARE_LOW:
            rms = _f(r.get("rms_difference"))
            off = _f(r.get("mean_offset"))
            how = f", on average {abs(off):.1f} {r.get('units', '')} {'above' if off > 0 else 'below'} it" \
                if off is not None and rms is not None and abs(off) >= 0.5 * rms else \
                (f", RMS difference {rms:.1f} {r.get('units', '')}" if rms is not None else "")
            outside.append(f"{name} ({r.get('side')} side): inside the reference band for only {share:.0f} % of the "
                           f"cycle{how}")
        else:
            inside.append(f"{name.lower()} ({r.get('side')})")
    for s in cmp.get("stance") or []:
        v, rng = _f(s.get("stance_percent")), s.get("reference_range") or []
        if v is None or len(rng) != 2 or s.get("within"):
            continue
        lo, hi = float(rng[0]), float(rng[1])
        by = lo - v if v < lo else v - hi
        outside.append(f"stance on the {s.get('side')} side: {v:.1f} % of the cycle, {by:.1f} points "
                       f"{'below' if v < lo else 'above'} the reference's {lo:g}–{hi:g} %")
    if outside:
        points.append("Outside the reference: " + "; ".join(outside) + ".")
        codes.append("outside_reference")
    if inside:
        points.append("Within the reference band for most of the cycle: " + ", ".join(inside) + ".")
    ref = analysis.get("reference") or {}
    sources = [SUITABILITY_SOURCE]
    if ref.get("name"):
        sources.append(f"reference band: {ref['name']} (mean ± 1 SD)")
    if bad_flags:
        level = "bad"
        headline = ("Check this capture before using it: " + bad_flags[0]["message"].split(":")[0].rstrip(".")
                    + ("" if len(bad_flags) == 1 else f" (and {len(bad_flags) - 1} more)") + ".")
    elif ok is False:
        level, headline = "bad", "Not suitable for the robot: the sides are too asymmetric to replay."
    elif ok is None:
        level, headline = "unknown", "Suitability for the robot is not known."
    elif outside:
        level = "caution"
        headline = f"Suitable for the robot; {len(outside)} figure{'s lie' if len(outside) > 1 else ' lies'} outside the reference."
    else:
        level, headline = "good", "Suitable for the robot, and within the reference band."
    return Verdict(level, headline, points, sources, codes)


# --- a simulated run -------------------------------------------------------------------------

def _stance_finding(stance: float | None, stance_range: Iterable[float] | None) -> tuple[str, str | None, str | None]:
    """(severity, code, sentence) for a stance share; severity "ok", "unusual" or "implausible"."""
    if stance is None:
        return "ok", None, None
    rng = list(stance_range or [])
    lo_h, hi_h = STANCE_HARD_RANGE
    if stance < lo_h or stance > hi_h:
        low = stance < lo_h
        return ("implausible", "stance_low" if low else "stance_high",
                f"stance {_pct(stance)} of the gait cycle (healthy ≈ {STANCE_HEALTHY_PERCENT:g} %; below "
                f"{lo_h:g} % or above {hi_h:g} % is not ordinary walking)")
    if len(rng) == 2 and not float(rng[0]) <= stance <= float(rng[1]):
        lo, hi = float(rng[0]), float(rng[1])
        by = lo - stance if stance < lo else stance - hi
        return ("unusual", "stance_outside_reference",
                f"stance {_pct(stance)} of the cycle, {by:.1f} points {'below' if stance < lo else 'above'} the "
                f"reference's {lo:g}–{hi:g} %")
    return "ok", None, f"stance {_pct(stance)} of the cycle (healthy ≈ {STANCE_HEALTHY_PERCENT:g} %)"


def _grf_finding(peak: float | None) -> tuple[str, str | None, str | None]:
    if peak is None:
        return "ok", None, None
    lo, hi = GRF_PEAK_HEALTHY_N_PER_KG
    bw = peak / G
    if not GRF_PEAK_BW_RANGE[0] <= bw <= GRF_PEAK_BW_RANGE[1]:
        low = bw < GRF_PEAK_BW_RANGE[0]
        return ("implausible", "grf_low" if low else "grf_high",
                f"vertical GRF peaks {peak:.1f} N/kg ({bw:.2f} body weights; healthy walking ≈ {lo:.0f}–{hi:.0f} N/kg)")
    if not lo <= peak <= hi:
        return ("unusual", "grf_outside_healthy",
                f"vertical GRF peaks {peak:.1f} N/kg, outside the ≈ {lo:.0f}–{hi:.0f} N/kg of healthy walking")
    return "ok", None, f"vertical GRF peaks {peak:.1f} N/kg (healthy ≈ {lo:.0f}–{hi:.0f} N/kg)"


def run_verdict(summary: dict | None, *, stance_range: Iterable[float] | None = None, hip_prosthesis: bool = True,
                unsuitable_capture: bool = False, others: list[dict] | None = None) -> Verdict:
    """A simulated run's verdict from its summary (``stance_percent``, ``grf.peak_n_per_kg``, ``tracking``):
    is it plausible walking, and how it compares with ``others`` — the same capture's other runs, each
    ``{"label", "stance_percent", "grf_peak_n_per_kg", "position_rmse_mm", "self"}`` (``self``: this run)."""
    s = summary or {}
    stance = _f(s.get("stance_percent")) if not isinstance(s.get("stance_percent"), dict) else None
    peak = _f((s.get("grf") or {}).get("peak_n_per_kg"))
    st_sev, st_code, st_text = _stance_finding(stance, stance_range)
    gr_sev, gr_code, gr_text = _grf_finding(peak)
    bad = [t for sev, t in ((st_sev, st_text), (gr_sev, gr_text)) if sev == "implausible"]
    odd = [t for sev, t in ((st_sev, st_text), (gr_sev, gr_text)) if sev == "unusual"]
    fine = [t for sev, t in ((st_sev, st_text), (gr_sev, gr_text)) if sev == "ok" and t]
    codes = [c for c in (st_code, gr_code) if c]
    points, sources = [], [STANCE_SOURCE, GRF_SOURCE]
    if stance is None and peak is None:
        level, headline = "unknown", "No verdict on plausibility: this run stored no stance or ground-reaction figures."
    elif bad:
        level = "bad"
        headline = "Not plausible as walking: " + " and ".join(bad) + "."
    elif odd:
        level = "caution"
        headline = "Plausible, with figures outside the healthy range: " + " and ".join(odd) + "."
    else:
        level = "good"
        headline = "Plausible walking: " + " and ".join(fine) + "."
    if fine and (bad or odd):
        points.append("Within the healthy range: " + " and ".join(fine) + ".")
    if "stance_low" in codes and hip_prosthesis:
        why, where = KNOWN_DIFFERENCES["stance"]
        points.append(f"Known cause in this simulation ({where}): {why}")
        codes.append("known_cause_locked_knee")
    elif "grf_low" in codes:
        why, where = KNOWN_DIFFERENCES["grf_low"]
        points.append(f"What is measured about low GRF on the rig ({where}): {why}")
        codes.append("grf_low_position_driven")
    if unsuitable_capture:
        points.append("It replays a capture that fails the robot's suitability rule, so its figures are not those "
                      "of a healthy input.")
        codes.append("unsuitable_capture")
    points += _compare_with_others(s, stance, peak, others or [])
    return Verdict(level, headline, points, sources, codes)


def _compare_with_others(s: dict, stance: float | None, peak: float | None, others: list[dict]) -> list[str]:
    rest = [o for o in others if not o.get("self")]
    if not rest:
        return ["No other run replays the same capture yet, so there is nothing to compare it with."]
    out = []
    n = len(rest) + 1
    st = [v for v in (_f(o.get("stance_percent")) for o in rest) if v is not None]
    gr = [v for v in (_f(o.get("grf_peak_n_per_kg")) for o in rest) if v is not None]
    bits = []
    if stance is not None and st:
        bits.append(f"stance {min(st):.0f}–{max(st):.0f} %" if len(st) > 1 else f"stance {_pct(st[0])}")
    if peak is not None and gr:
        bits.append(f"GRF peaks {min(gr):.1f}–{max(gr):.1f} N/kg" if len(gr) > 1 else f"GRF peak {gr[0]:.1f} N/kg")
    if bits:
        implausible = sum(1 for o in rest if _stance_finding(_f(o.get("stance_percent")), None)[0] == "implausible"
                          or _grf_finding(_f(o.get("grf_peak_n_per_kg")))[0] == "implausible")
        out.append(f"The same capture's {len(rest)} other run{'s' if len(rest) > 1 else ''} (other prostheses and "
                   f"controllers): {', '.join(bits)}"
                   + (f"; {implausible} of them {'are' if implausible > 1 else 'is'} implausible too." if implausible
                      else "; all plausible."))
    me = _f(((s.get("tracking") or {}).get("position_rmse_m") or {}).get("x"))
    ranked = [(o, _f(o.get("position_rmse_mm"))) for o in others]
    ranked = [(o, v) for o, v in ranked if v is not None]
    if me is not None and len(ranked) > 1:
        ranked.sort(key=lambda p: p[1])
        pos = next((i for i, (o, _) in enumerate(ranked) if o.get("self")), None)
        if pos is not None:
            best = ranked[0][0]
            place = "the smallest" if pos == 0 else f"number {pos + 1} of {len(ranked)} (smallest: {best.get('label')}, " \
                                                   f"{ranked[0][1]:.2f} mm)"
            out.append(f"Its pelvic tracking error (x, RMSE) of {me * 1000:.2f} mm is {place} among the {n} runs of "
                       "this capture.")
    return out


# --- a study ---------------------------------------------------------------------------------

def study_verdict(reductions: list[dict], paper: dict, *, runs: list[dict] | None = None,
                  speed_mps: float = 1.0, rig: str | None = None) -> Verdict:
    """A study's verdict: ANN against position control at ``speed_mps`` (or the nearest speed run),
    per axis against the paper's reduction, and where the gap is explained (``rig``: the study's rig,
    "ideal" or "realistic", picks the measured explanation); ``runs``: each ``{"stance_percent",
    "grf_peak_n_per_kg"}``, to count the implausible ones."""
    rows = [r for r in reductions if (r.get("position_percent") or {})]
    points, codes, sources = [], [], ["GSE paper, Figs. 6–7: position-error reduction at 1.0 m/s"]
    if not rows:
        return Verdict("unknown", "No verdict on tracking: the study has no runs under both controllers.",
                       sources=sources)
    at = min({round(float(r["speed_mps"]), 2) for r in rows}, key=lambda v: abs(v - speed_mps))
    sel = [r for r in rows if round(float(r["speed_mps"]), 2) == at]
    pp = paper.get("position") or {}
    parts, larger, smaller, close = [], [], [], []
    for a in "xyz":
        vals = [v for v in (_f((r.get("position_percent") or {}).get(a)) for r in sel) if v is not None]
        ref = _f(pp.get(a))
        if not vals or ref is None:
            continue
        lo, hi = min(vals), max(vals)
        mean = sum(vals) / len(vals)
        span = (f"{lo:.0f} {'to' if lo < 0 else '–'} {hi:.0f} %".replace(" – ", "–") if hi - lo >= 0.5
                else f"{lo:.0f} %")
        parts.append(f"{span} in {a} (paper {ref:.0f} %)")
        (larger if mean - ref > CLOSE_TO_PAPER_POINTS else smaller if ref - mean > CLOSE_TO_PAPER_POINTS
         else close).append(a)
    measured = (f"ANN control cut the pelvic position tracking error by {', '.join(parts)} at {at:g} m/s, over "
                f"{len(sel)} prosthes{'is' if len(sel) == 1 else 'es'}")
    if not larger and not smaller:
        level, headline = "good", f"Close to the paper: {measured}."
        codes.append("close_to_paper")
    else:
        level = "caution"
        how = "; ".join(x for x in (f"larger in {', '.join(larger)}" if larger else "",
                                    f"smaller in {', '.join(smaller)}" if smaller else "",
                                    f"close in {', '.join(close)}" if close else "") if x)
        headline = f"Differs from the paper ({how}): {measured}."
    if larger:
        why, where = KNOWN_DIFFERENCES["reductions_realistic" if rig == "realistic" else "reductions"]
        points.append(f"Why larger ({where}): {why}")
        codes += ["larger_than_paper", "explained"]
    if smaller:
        points.append(f"Smaller in {', '.join(smaller)}: {RESULTS_DOC} has no measured explanation for a smaller "
                      "gain; the rig and controller parameters stored with each run are where to look.")
        codes.append("smaller_than_paper")
    if at != speed_mps:
        points.append(f"The study has no runs at {speed_mps:g} m/s; the nearest speed, {at:g} m/s, is compared.")
    if runs:
        stance = [_stance_finding(_f(r.get("stance_percent")), None) for r in runs]
        stance_bad = [st[0] == "implausible" for st in stance]
        grf = [_grf_finding(_f(r.get("grf_peak_n_per_kg"))) for r in runs]
        grf_bad = [g[0] == "implausible" for g in grf]
        implausible = sum(a or b for a, b in zip(stance_bad, grf_bad))
        if implausible:
            short = sum(st[1] == "stance_low" for st in stance)
            grf_only = sum(g[1] == "grf_low" and not a for a, g in zip(stance_bad, grf))
            text = (f"{implausible} of the {len(runs)} runs are not plausible as walking (stance or vertical GRF far "
                    f"from a healthy walk's; each run's page says which).")
            if short:
                why, where = KNOWN_DIFFERENCES["stance"]
                text += f" {short} with a short stance; known cause ({where}): {why}"
            if grf_only:
                why, where = KNOWN_DIFFERENCES["grf_low"]
                text += (f" {grf_only} with an ordinary stance but a low vertical GRF peak; what is measured about "
                         f"that ({where}): {why}")
            points.append(text)
            codes.append("implausible_runs")
        else:
            points.append(f"All {len(runs)} runs are plausible as walking by stance and vertical GRF.")
    return Verdict(level, headline, points, sources, codes)


# --- a bypass test of the OSL leg ------------------------------------------------------------

def bypass_verdict(rmsd_deg: dict | None, paper_rmsd_deg: dict | None) -> Verdict:
    """A bypass test's verdict: each joint's RMSD of the simulated leg against the benchmark, beside the
    OSL-DNN paper's bypass RMSDs (its three able-bodied testers): within their span, below or above it."""
    rmsd = {j: v for j, v in ((j, _f(v)) for j, v in (rmsd_deg or {}).items()) if v is not None}
    if not rmsd:
        return Verdict("unknown", "No verdict: this bypass test stored no joint RMSD.")
    paper = paper_rmsd_deg or {}
    points, above, codes = [], [], []
    for j, v in rmsd.items():
        ref = [x for x in (_f(p) for p in paper.get(j) or []) if x is not None]
        if not ref:
            points.append(f"{j.capitalize()}: RMSD {v:.1f}° (the paper gives none to compare).")
            continue
        lo, hi = min(ref), max(ref)
        where = "within" if lo <= v <= hi else "below" if v < lo else "above"
        if where == "above":
            above.append(j)
        points.append(f"{j.capitalize()}: RMSD {v:.1f}° against the benchmark, {where} the paper's "
                      f"{lo:.1f}–{hi:.1f}° (testers AB1–AB3).")
    if above:
        codes.append("above_paper")
        return Verdict("caution", f"The simulated leg follows the benchmark less closely than the paper's testers "
                                  f"in {', '.join(above)}.", points, ["OSL-DNN paper, bypass tests (AB1–AB3)"], codes)
    return Verdict("good", "The simulated leg follows the benchmark as closely as the paper's testers or closer.",
                   points, ["OSL-DNN paper, bypass tests (AB1–AB3)"], codes)
