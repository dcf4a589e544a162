"""The rig and leg parameters we do not know exactly, with the ranges they may take, and
space-filling draws over them (the study's ``sensitivity`` option).

    from gse.sim import uncertain_parameters, draw_rig_overrides, simulate
    uncertain_parameters()                   # [(name, lo, hi), ...]
    draws = draw_rig_overrides(200, seed=0)  # [{name: value}, ...], Latin hypercube, seeded
    simulate(..., rig_overrides=draws[0])

Each parameter maps onto one entry of the compiled plant's parameter vector (gse.sim._kernels
``PP_*``), or onto a build argument of the plant, applied after the nominal plant is built, so the
nominal model is untouched when no override is given. The geometry (leg length, preload) is
deliberately not drawn: it is set by the lab when it fits the leg, and the joint reference the
robot replays would change with it (a run's reference is then shared by every draw of a cell).

The ranges are the spans the sources of the nominal values give (gse/catalogue.py's 1C10 foot,
gse.sim._assumptions.SIM_ASSUMPTIONS, the HDPs' ``sim``); where the nominal is an estimate the
range is a factor of two around it, and says so.
"""

from __future__ import annotations

import numpy as np

from gse.errors import SimulationError
from gse.sim import _kernels as K

# name → (lo, hi, how it applies, source of the range)
#   how: ("pp", index, "value" | "scale", count)   a value or a factor on pp[index:index+count]
#        ("build", argument, "scale")              a factor on a build argument of the plant
UNCERTAIN: dict[str, dict] = {
    "foot_contact_stiffness_scale": {
        "range": (0.5, 2.0), "nominal": 1.0, "how": ("pp", K.PP_CK, "scale", 1),
        "source": "1C10 sole stiffness: the nominal 1.5e5 N/m^1.5 per point gives 24–56 N/mm secant stiffness; "
                  "bench tests of prosthetic feet in shoes span ≈ 30–70 N/mm forefoot and softer heels, so ×0.5…×2"},
    "foot_contact_damping_s_per_m": {
        "range": (0.2, 1.0), "nominal": 0.5, "how": ("pp", K.PP_CALPHA, "value", 1),
        "source": "Hunt–Crossley α: 0.5 s/m gives restitution ≈ 0.7 at 0.5 m/s; 0.2–1.0 s/m spans restitution "
                  "≈ 0.85–0.5, the range reported for shod rubber soles (estimate)"},
    "sole_friction_static": {
        "range": (0.7, 1.0), "nominal": 0.8, "how": ("pp", K.PP_MU, "value", 1),
        "source": "static COF of rubber soles on treadmill belts ≈ 0.7–1.0 (the nominal 0.8 is assumed)"},
    "sole_friction_kinetic": {
        "range": (0.4, 0.7), "nominal": 0.5, "how": ("pp", K.PP_MUK, "value", 1),
        "source": "the 1C10 entry's own span: dynamic COF ≈ 0.4–0.7 (kept below the static range's floor)"},
    "frontal_stiffness_scale": {
        "range": (0.5, 2.0), "nominal": 1.0, "how": ("pp", K.PP_AK, "scale", 1),
        "source": "the HDPs' frontal compliance (150 N·m/rad) is inferred from Table IV, not measured: "
                  "estimate, ×0.5…×2"},
    "frontal_damping_scale": {
        "range": (0.5, 2.0), "nominal": 1.0, "how": ("pp", K.PP_AB, "scale", 1),
        "source": "assumed damping ratio ≈ 0.5 of the frontal pendulum: estimate, ×0.5…×2 (ζ ≈ 0.25–1)"},
    "robot_viscous_friction_scale": {
        "range": (0.5, 2.0), "nominal": 1.0, "how": ("pp", K.PP_RB, "scale", 6),
        "source": "SIM_ASSUMPTIONS robot_viscous_friction_nms_per_rad is a model-mismatch estimate: ×0.5…×2"},
    "robot_coulomb_friction_scale": {
        "range": (0.5, 2.0), "nominal": 1.0, "how": ("pp", K.PP_RC, "scale", 6),
        "source": "SIM_ASSUMPTIONS robot_coulomb_friction_nm is a model-mismatch estimate: ×0.5…×2"},
    "plant_mass_scale": {
        "range": (1.0, 1.3), "nominal": 1.15, "how": ("build", "mass_scale", "value"),
        "source": "real links (cables, brackets) heavier than Table I by an assumed 15 %: 0–30 %"},
    "force_noise_scale": {
        "range": (0.5, 3.0), "nominal": 1.0, "how": ("pp", K.PP_NSD + 2, "scale", 2),
        "source": "M3713B force/torque noise (0.3 N, 0.02 N·m) is assumed; ×0.5…×3 covers a quieter or a "
                  "cabled, unshielded installation (estimate)"},
}


def uncertain_parameters() -> list[tuple[str, float, float]]:
    """The parameters the sensitivity study draws: (name, lo, hi), in a fixed order."""
    return [(name, float(d["range"][0]), float(d["range"][1])) for name, d in UNCERTAIN.items()]


def uncertainty_document() -> list[dict]:
    """The same list with the nominal value and the source of each range (stored with a study)."""
    return [{"name": name, "lo": d["range"][0], "hi": d["range"][1], "nominal": d["nominal"], "source": d["source"]}
            for name, d in UNCERTAIN.items()]


def check_overrides(overrides: dict | None) -> dict[str, float]:
    """Validate ``rig_overrides``: known names, finite values within the stated ranges."""
    if not overrides:
        return {}
    if not isinstance(overrides, dict):
        raise SimulationError("rig_overrides must be a mapping of parameter name to value")
    out = {}
    for name, v in overrides.items():
        if name not in UNCERTAIN:
            raise SimulationError(f"rig_overrides: unknown parameter {name!r} "
                                  f"(known: {', '.join(UNCERTAIN)})")
        lo, hi = UNCERTAIN[name]["range"]
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise SimulationError(f"rig_overrides: {name} must be a number, got {v!r}") from None
        if not (np.isfinite(x) and lo <= x <= hi):
            raise SimulationError(f"rig_overrides: {name} = {v} is outside its stated range {lo}–{hi}")
        out[name] = x
    return out


def build_value(overrides: dict[str, float], argument: str, default):
    """The plant build argument ``argument`` under the overrides (default when none applies)."""
    for name, v in overrides.items():
        how = UNCERTAIN[name]["how"]
        if how[0] == "build" and how[1] == argument:
            return v
    return default


def apply_to_plant_parameters(pp: np.ndarray, overrides: dict[str, float]) -> None:
    """Apply the ``pp`` overrides in place to a built plant's parameter vector."""
    for name, v in overrides.items():
        how = UNCERTAIN[name]["how"]
        if how[0] != "pp":
            continue
        _, i, mode, n = how
        if mode == "scale":
            pp[i:i + n] *= v
        else:
            pp[i:i + n] = v


def draw_rig_overrides(samples: int, seed: int = 0, method: str = "lhs") -> list[dict[str, float]]:
    """``samples`` space-filling draws over :func:`uncertain_parameters` (scipy.stats.qmc Latin
    hypercube, or scrambled Sobol with ``method='sobol'``), seeded; the scale factors are drawn
    uniformly in log, the others uniformly."""
    from scipy.stats import qmc

    if samples < 1:
        raise SimulationError("samples must be at least 1")
    params = uncertain_parameters()
    d = len(params)
    if method == "lhs":
        u = qmc.LatinHypercube(d=d, seed=seed).random(samples)
    elif method == "sobol":
        u = qmc.Sobol(d=d, scramble=True, seed=seed).random(samples)
    else:
        raise SimulationError(f"unknown sampling method {method!r} (lhs or sobol)")
    out = []
    for row in u:
        draw = {}
        for (name, lo, hi), x in zip(params, row):
            if name.endswith("_scale") and lo > 0:
                v = float(np.exp(np.log(lo) + x * (np.log(hi) - np.log(lo))))
            else:
                v = float(lo + x * (hi - lo))
            draw[name] = min(hi, max(lo, round(v, 6)))
        out.append(draw)
    return out
