"""The rig and leg parameters we do not know exactly, with the ranges they may take, and
space-filling draws over them (the study's ``sensitivity`` option).

    from gse.sim import uncertain_parameters, draw_rig_overrides, simulate
    uncertain_parameters()                   # [(name, lo, hi), ...]
    draws = draw_rig_overrides(200, seed=0)  # [{name: value}, ...], Latin hypercube, seeded
    simulate(..., rig_overrides=draws[0])

Two sources, one range each: :data:`UNCERTAIN` below (contact, frontal compliance, robot-model
friction and mass — parameters of both rigs), and, for ``rig="realistic"``, every parameter of
gse.sim._assumptions.RIG_PARTS that states a scalar range (drive damping, latency, sensor noise,
bias and filter, encoders, leg structure, foot width, treadmill deck and belt). A RIG_PARTS
override goes to the run's RigModel as its override (the plant is built with it); an UNCERTAIN
parameter maps onto one entry of the compiled plant's parameter vector (gse.sim._kernels
``PP_*``), or onto a build argument of the plant, applied after the nominal plant is built, so the
nominal model is untouched when no override is given. The geometry (leg length, preload) is
deliberately not drawn: it is set by the lab when it fits the leg, and the joint reference the
robot replays would change with it (a run's reference is then shared by every draw of a cell).

The ranges are the spans the sources of the nominal values give (gse/catalogue.py's 1C10 foot,
gse.sim._assumptions.SIM_ASSUMPTIONS, the HDPs' ``sim``); where the nominal is an estimate the
range is a factor of two around it, and says so. (The force sensor's noise is drawn through
RIG_PARTS' force_noise_n / torque_noise_nm ranges; a separate noise factor here would be a second
range for the same quantity.)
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
}


# RIG_PARTS parameters with a range that are not drawn: the placement (preload) is geometry, set
# when the lab fits the leg (see above); the drive stiffness has one range per joint (a vector).
NOT_DRAWN = ("preload_m",)


def _rig_part_parameters(rig="realistic") -> dict[str, dict]:
    """The realistic rig's uncertain parameters, straight from gse.sim._assumptions.RIG_PARTS (their
    one source of truth): those with a scalar range, of the parts ``rig`` simulates."""
    from gse.sim._assumptions import RIG_PARTS, RigModel

    rig = RigModel.of(rig)
    out = {}
    for part, spec in RIG_PARTS.items():
        if not rig.on(part):
            continue
        for name, d in spec["parameters"].items():
            r = d["range"]
            if name in NOT_DRAWN or r is None or not all(isinstance(x, (int, float)) for x in r):
                continue
            out[name] = {"range": (float(r[0]), float(r[1])), "nominal": d["value"], "part": part, "unit": d["unit"],
                         "estimate": bool(d["estimate"]), "source": d["source"],
                         "integer": isinstance(d["value"], int) and not isinstance(d["value"], bool)}
    return out


def _all_parameters(rig="realistic") -> dict[str, dict]:
    out = {name: {**d, "part": None} for name, d in UNCERTAIN.items()}
    for name, d in _rig_part_parameters(rig).items():
        assert name not in out, f"{name} has two ranges"  # one source of truth for each range
        out[name] = d
    return out


def uncertain_parameters(rig="realistic") -> list[tuple[str, float, float]]:
    """The parameters the sensitivity study draws for ``rig``: (name, lo, hi), in a fixed order —
    the leg/contact/robot-model parameters of :data:`UNCERTAIN`, then (for the realistic rig) the
    parameters of gse.sim._assumptions.RIG_PARTS that state a range."""
    return [(name, float(d["range"][0]), float(d["range"][1])) for name, d in _all_parameters(rig).items()]


def uncertainty_document(rig="realistic") -> list[dict]:
    """The same list with the nominal value and the source of each range (stored with a study)."""
    out = []
    for name, d in _all_parameters(rig).items():
        row = {"name": name, "lo": d["range"][0], "hi": d["range"][1], "nominal": d["nominal"], "source": d["source"]}
        if d["part"] is not None:
            row.update(part=d["part"], unit=d["unit"], estimate=d["estimate"])
        out.append(row)
    return out


def check_overrides(overrides: dict | None, rig="realistic") -> dict[str, float]:
    """Validate ``rig_overrides`` for ``rig``: known names, finite values within the stated ranges
    (a whole number where the parameter is one)."""
    if not overrides:
        return {}
    if not isinstance(overrides, dict):
        raise SimulationError("rig_overrides must be a mapping of parameter name to value")
    known = _all_parameters(rig)
    out = {}
    for name, v in overrides.items():
        if name not in known:
            if name in _all_parameters("realistic"):
                part = _all_parameters("realistic")[name]["part"]
                raise SimulationError(f"rig_overrides: {name} belongs to the rig part {part!r}, which this rig "
                                      f"does not simulate")
            raise SimulationError(f"rig_overrides: unknown parameter {name!r} "
                                  f"(known: {', '.join(known)})")
        lo, hi = known[name]["range"]
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise SimulationError(f"rig_overrides: {name} must be a number, got {v!r}") from None
        if not (np.isfinite(x) and lo <= x <= hi):
            raise SimulationError(f"rig_overrides: {name} = {v} is outside its stated range {lo}–{hi}")
        if known[name].get("integer"):
            if x != round(x):
                raise SimulationError(f"rig_overrides: {name} must be a whole number, got {v!r}")
            x = int(round(x))
        out[name] = x
    return out


def split_overrides(overrides: dict[str, float]) -> tuple[dict[str, float], dict[str, float]]:
    """Checked overrides → (those applied to the built plant here, those of RIG_PARTS parameters,
    which go to the run's gse.sim._assumptions.RigModel as its overrides)."""
    plant = {k: v for k, v in overrides.items() if k in UNCERTAIN}
    return plant, {k: v for k, v in overrides.items() if k not in UNCERTAIN}


def build_value(overrides: dict[str, float], argument: str, default):
    """The plant build argument ``argument`` under the overrides (default when none applies)."""
    for name, v in overrides.items():
        how = UNCERTAIN[name]["how"] if name in UNCERTAIN else ("rig",)
        if how[0] == "build" and how[1] == argument:
            return v
    return default


def apply_to_plant_parameters(pp: np.ndarray, overrides: dict[str, float]) -> None:
    """Apply the ``pp`` overrides in place to a built plant's parameter vector."""
    for name, v in overrides.items():
        how = UNCERTAIN[name]["how"] if name in UNCERTAIN else ("rig",)
        if how[0] != "pp":
            continue
        _, i, mode, n = how
        if mode == "scale":
            pp[i:i + n] *= v
        else:
            pp[i:i + n] = v


def draw_rig_overrides(samples: int, seed: int = 0, method: str = "lhs", rig="realistic") -> list[dict[str, float]]:
    """``samples`` space-filling draws over :func:`uncertain_parameters` of ``rig`` (scipy.stats.qmc
    Latin hypercube, or scrambled Sobol with ``method='sobol'``), seeded; the scale factors are drawn
    uniformly in log, the others uniformly; values kept to 7 significant digits (whole-number
    parameters rounded)."""
    from scipy.stats import qmc

    if samples < 1:
        raise SimulationError("samples must be at least 1")
    params = uncertain_parameters(rig)
    integer = {k for k, d in _all_parameters(rig).items() if d.get("integer")}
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
            draw[name] = int(min(hi, max(lo, round(v)))) if name in integer else min(hi, max(lo, float(f"{v:.7g}")))
        out.append(draw)
    return out
