"""Plain-language flags for figures outside what the reference and the literature make plausible.

A result page shows them beside the numbers instead of showing an odd figure without comment:

- stance % of the cycle outside the reference's range (adults stand ≈ 60 % of a cycle; GSE paper IV-A-5
  states the proportions the other way round, DESIGN.md and the literature are right);
- the vertical GRF peak per body weight outside 0.8–1.6 body weights: walking peaks lie near 1.0–1.3 body
  weights and rise with speed (Winter, Biomechanics and Motor Control of Human Movement; Keller et al. 1996,
  Clin Biomech 11:253–259);
- a body mass that disagrees with the forces in the file: over whole strides of steady walking the mean
  vertical force of both feet together equals the body weight (the mean vertical acceleration is zero), so
  mean(Fz_left + Fz_right) / g is the mass the file implies.
"""

from __future__ import annotations

import numpy as np

from gse.recording import Recording

G = 9.81
GRF_PEAK_BW_RANGE = (0.8, 1.6)
STANCE_HARD_RANGE = (45.0, 80.0)  # outside this a cycle is not ordinary walking whatever the reference
MASS_TOLERANCE = 0.15  # |implied − recorded| / recorded
_LOADED_N = 20.0
_LOADED_SHARE = 0.95  # a foot loaded this share of the strides: the plates saw every step


def implied_body_mass(recording: Recording, start_s: float, end_s: float) -> float | None:
    """Mass (kg) the file's vertical forces imply over [start, end] (whole strides), or None when the plates
    did not see both feet throughout (overground with a few plates: the mean says nothing)."""
    fz = []
    for side in ("left", "right"):
        s = recording.streams.get(f"grf_{side}")
        if s is None or not s.has("fz"):
            return None
        fz.append((s.time, s.channel("fz")))
    t = fz[0][0]
    sel = (t >= start_s) & (t <= end_s)
    if sel.sum() < 10:
        return None
    total = fz[0][1][sel] + np.interp(t[sel], fz[1][0], fz[1][1], left=np.nan, right=np.nan)
    if not np.isfinite(total).all() or np.mean(total > _LOADED_N) < _LOADED_SHARE:
        return None
    return float(np.mean(total) / G)


def plausibility_flags(*, stance_percent: dict[str, float | None] | None = None,
                       grf_peak_n_per_kg: dict[str, float | None] | None = None,
                       mass_kg: float | None = None, implied_mass_kg: float | None = None,
                       stance_range: list[float] | tuple[float, float] | None = None,
                       reference_name: str | None = None) -> list[dict]:
    """``[{"code", "severity", "message"}]``, empty when every figure is plausible. Values per side."""
    flags = []
    for side, v in (stance_percent or {}).items():
        if v is None:
            continue
        where = f"the {side} side" if side in ("left", "right") else side
        if not STANCE_HARD_RANGE[0] <= v <= STANCE_HARD_RANGE[1]:
            flags.append({"code": "stance_percent", "severity": "implausible", "side": side,
                          "message": f"Stance takes {v:.1f} % of the gait cycle on {where}: walking stands about "
                                     f"60 %, and anything outside {STANCE_HARD_RANGE[0]:g}–{STANCE_HARD_RANGE[1]:g} % "
                                     "is not ordinary walking; check the gait events."})
        elif stance_range and not stance_range[0] <= v <= stance_range[1]:
            flags.append({"code": "stance_percent", "severity": "unusual", "side": side,
                          "message": f"Stance takes {v:.1f} % of the gait cycle on {where}, outside "
                                     f"{stance_range[0]:g}–{stance_range[1]:g} % of the reference"
                                     f"{' (' + reference_name + ')' if reference_name else ''}."})
    for side, v in (grf_peak_n_per_kg or {}).items():
        if v is None:
            continue
        bw = v / G
        lo, hi = GRF_PEAK_BW_RANGE
        if not lo <= bw <= hi:
            where = f"the {side} side" if side in ("left", "right") else side
            flags.append({"code": "grf_per_body_weight", "severity": "implausible", "side": side,
                          "message": f"The vertical ground reaction force on {where} peaks at {bw:.2f} body weights; "
                                     f"walking peaks lie near 1.0–1.3 (this lab flags outside {lo:g}–{hi:g}). "
                                     "Check the subject's body mass and the force plates' units and calibration."})
    if mass_kg and implied_mass_kg:
        rel = (implied_mass_kg - mass_kg) / mass_kg
        if abs(rel) > MASS_TOLERANCE:
            flags.append({"code": "body_mass_vs_grf", "severity": "implausible",
                          "message": f"The file's vertical forces over whole strides average {implied_mass_kg * G:.0f} N, "
                                     f"the weight of {implied_mass_kg:.1f} kg; the subject's record says "
                                     f"{mass_kg:.1f} kg ({100 * rel:+.0f} %). One of the two is wrong, and every "
                                     "figure per kg inherits it."})
    return flags
