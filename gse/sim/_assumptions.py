"""Every assumed parameter of the GSE simulation that is not a property of one catalogue entry,
and every modelling decision, each with its source or reasoning — the one place to read them.

Per-prosthesis parameters are in the ``sim`` dict of each entry of gse/catalogue.py; the robot's in
gse.robot.PTSR_ASSUMPTIONS; the leg's tubes in gse.prosthesis.LEG_ASSUMPTIONS; the controllers'
open choices in gse.control.CONTROLLER_CHOICES. :func:`assumptions` gathers all of them (with
sources) into one JSON-serialisable document, stored with each run. ``MODELLING`` records the
structural choices (what is modelled and why); ``SIM_ASSUMPTIONS`` the numbers.
"""

from __future__ import annotations

import copy

SIM_ASSUMPTIONS: dict[str, dict] = {
    "physics_dt_s": {"value": 5e-4, "source": "issue: physics step ≤ 0.5 ms (semi-implicit Euler, pinocchio ABA)"},
    "control_dt_s": {"value": 1e-3, "source": "issue: control at 1 kHz; torque held over two physics steps"},
    "preload_m": {"value": -0.007, "source": "calibrated: with the leg-sizing rule (MODELLING['leg_sizing']) the straight "
                                            "leg's sole stays 7 mm above the belt at the mid-stance pelvis height; chosen so the "
                                            "7E7's mean interface fz at 1.0 m/s (ANN, H1 synth) is of Table IV's order (≈ 69 N vs "
                                            "55.6 N) with peak GRF ≈ 0.7 kN. Measured trade-off at 1.0 m/s: −2 mm → fz ≈ 95 N, "
                                            "GRF ≈ 0.8 kN; −9 mm → fz ≈ 42 N, GRF ≈ 0.5 kN, stance 28 %; +2…+5 mm → stance 53–56 % "
                                            "but GRF 0.8–0.9 kN, fz ≈ 170 N and 10–15 % torque saturation"},
    "smoothing_sigma_s": {"value": 0.015, "source": "assumed: Gaussian scale σ (−3 dB ≈ 9 Hz), keeps the gait harmonics"},
    "lead_in_s": {"value": 1.0, "source": "chosen: blend from a lifted rest pose into the trajectory"},
    "loop_blend_s": {"value": 0.25, "source": "chosen: cross-fade before each wrap of a cyclically replayed capture"},
    "lift_m": {"value": 0.03, "source": "chosen: rest pose lifted so the foot starts clear of the belt"},
    "warmup_s": {"value": 4.0, "source": "chosen: metrics start after the lead-in and a settling/learning period, "
                                         "the same window for both controllers"},
    "plant_mass_scale": {"value": 1.15, "source": "model mismatch: real links (cables, brackets) 15 % heavier than Table I; "
                                                  "the controller's M_jd uses Table I"},
    "robot_viscous_friction_nms_per_rad": {"value": [3.0, 3.0, 1.5, 0.4, 0.4, 0.3],
                                           "source": "model mismatch: joint friction in the plant, absent from C_jd"},
    "robot_coulomb_friction_nm": {"value": [4.0, 4.0, 2.0, 0.6, 0.6, 0.4],
                                  "source": "model mismatch: Coulomb friction (tanh, 0.01 rad/s) in the plant only"},
    "leg_model_mismatch": {"value": "nominal: leg rigid at hip 0 (frontal 0); plant: articulated (frontal compliance, "
                                    "hip spring/damper/friction/motor, optional free knee), foot–belt contact",
                           "source": "DESIGN.md: hanging leg as a rigid payload on link 6 in M_jd"},
    "encoder_noise_rad": {"value": 1e-5, "source": "assumed: ≈ 19-bit joint encoders"},
    "velocity_noise_rad_s": {"value": 2e-3, "source": "assumed: differentiated encoder velocity"},
    "force_noise_n": {"value": 0.3, "source": "assumed: M3713B force noise"},
    "torque_noise_nm": {"value": 0.02, "source": "assumed: M3713B torque noise"},
    "stance_threshold_n": {"value": 20.0, "source": "assumed: vertical GRF threshold for stance (treadmill)"},
    "contact_threshold_n": {"value": 1.0, "source": "assumed: any sole contact (reported as contact_percent beside stance_percent)"},
    "speed_range_mps": {"value": [0.1, 2.5], "source": "issue: accepted belt speeds"},
}


MODELLING: dict[str, dict] = {
    "gravity_handling": {
        "value": "nominal G_jd(q) fed forward in BOTH controllers; the baseline is the same law with κ̂ = 0, τ̂_d = 0, τ_HDP = 0",
        "source": "the lead's decision (DESIGN.md 'Controllers': 'the same K1, K2, torque limits and gravity handling'), kept: "
                  "the comparison isolates the network, the observer and τ_HDP. Eq. 14 puts G_j in κ*ᵀψ; here the network and "
                  "observer learn only the gravity mismatch (plant 15 % heavier, leg articulated). "
                  "AdaptiveNNController(gravity='learned') leaves all of G_j to them as eq. 14 writes it (the baseline then has "
                  "no gravity term)."},
    "leg_sizing": {
        "value": "leg length (sensor face → sole, straight leg) = the capture's pelvis-centre height at the prosthetic side's "
                 "mid-stance (mean per-stride peak of the smoothed vertical trajectory in the first half of each stride) − "
                 "the sensor; the robot replays the absolute pelvis height above the belt, less preload_m",
        "source": "chosen: the human stance leg is nearly straight at mid-stance, where the pelvis peaks; the paper sizes the "
                  "legs with thigh tubes and the column elevator (II-A, III-B). Replaces 'sole on the belt at the mean pelvis "
                  "height', which kept the locked leg 17 mm above the belt at every mid-stance at 1.0 m/s (21 % stance)."},
    "locked_knee_geometry": {
        "value": "knee and ankle locked (DESIGN.md reading of 'fixed'); the free 3R60 is an option (knee_free=True)",
        "source": "paper III-B. Consequence, measured: the healthy pelvis drops ≈ 3.5 cm (1.0 m/s) from mid-stance to double "
                  "support, faster than the rigid leg's sole rises as the belt sweeps it (the human absorbs this with 15–20° of "
                  "stance knee flexion), so the locked leg is pressed 1–3 cm into the belt at the pelvic lows and lifts off at "
                  "mid-stance. Continuous 55–65 % stance needs a preload that gives ≈ 0.9 kN and robot saturation. The paper's "
                  "'fixed' may instead mean 'the same knee and ankle for all HDPs' (it follows the component choice)."},
    "frontal_compliance": {
        "value": "an ab/adduction joint at the hip axis with stiffness, damping and stops per HDP (catalogue sim 'frontal_*')",
        "source": "inferred from Table IV: mean τx (0.26–0.42 N·m) ≈ 0.03 m × mean fy (11–17 N), i.e. the lateral load passes "
                  "≈ 3 cm below the sensor — impossible for a leg rigid sideways (τx ≈ 0.9 m × fy). Without it the pelvic sway "
                  "and list (±2.5 cm, ±4°) dragged the planted foot sideways (fy ≈ −26 N, τx ≈ −24 N·m)."},
    "sole_model": {
        "value": "sole = contact points on a roll-over arc from heel to ball (R = 0.39 m) plus two compliant toe points; "
                 "Hunt–Crossley normal force per point, bristle stick–slip friction with static/kinetic coefficients",
        "source": "Hansen & Meier 2010: ankle–foot roll-over shapes are arcs of radius ≈ 22 % of stature; the toes bend at "
                  "the toe break. Replaces two rigid heel/toe points, whose 16 cm toe lever kept the extended leg long and "
                  "pinned it in extension (hip range ≈ 10°, 81 % contact at 0.5 m/s)."},
    "robot_strength": {
        "value": "joint torque limits of a UR10-class arm (gse.robot.PTSR_ASSUMPTIONS['torque_limit_nm'])",
        "source": "the 200 N·m shoulder saturated 15–18 % of ticks under the locked leg's stance loads"},
    "anti_windup": {
        "value": "the adaptive law (eq. 15) is paused on a joint whose torque is saturated",
        "source": "standard conditional integration; the paper's proof assumes no saturation. The observer already uses the "
                  "applied (saturated) torque."},
    "active_hdp_states": {
        "value": "RCM HDP: stance on load > threshold; swing only once unloaded AND extended beyond swing_trigger_deg",
        "source": "a load-only switch mistook the locked leg's mid-stance unloading for toe-off (≈ 1 kN landings)"},
    "cyclic_replay": {
        "value": "a capture shorter than the run is replayed over whole strides between two prosthetic-side heel strikes, "
                 "with a quintic cross-fade of loop_blend_s before each wrap (gse.sim._trajectory.replay)",
        "source": "issue: a 30 s capture must drive a 60 s run; the fade joins two signals at the same gait phase, so "
                  "position, velocity and acceleration stay continuous"},
    "dynamics": {
        "value": "articulated-body algorithm and the nominal model's g, C·w, C·v, M·e compiled with numba in one fused loop "
                 "(gse.robot._dynamics, gse.sim._kernels); pinocchio builds the models and is the reference",
        "source": "tests/unit/sim/test_dynamics.py: equal to pinocchio's aba / computeGeneralizedGravity / "
                  "computeCoriolisMatrix (Christoffel C) / crba to 1e-9; 5× faster than calling pinocchio per step"},
    "realistic_rig": {
        "value": "rig='realistic' (default) adds RIG_PARTS: elastic harmonic drives read by motor-side encoders, the "
                 "law's half-period output latency, the force sensor's bias and filter, encoder quantisation, the "
                 "leg's load path and the treadmill deck as springs under the foot, the belt's speed loop, and "
                 "places the sole on the belt at the mid-stance pelvis height (preload 0); rig='ideal' is the model "
                 "without them (and its preload_m, set against Table IV)",
        "source": "issue 12. Measured (H1 synth, 7E7, 1.0 m/s, position control): at the GRF peaks the foot is "
                  "compressed ≈ 11 mm, the deck ≈ 2.4 mm and the flange sits ≈ 14 mm above its reference (servo and "
                  "drive compliance) — ≈ 2.8 cm of overlap between the replayed pelvis lows and the locked leg at a "
                  "series stiffness of ≈ 20 N/mm, hence GRF peaks of 0.2–1 kN"},
    "interface_convention": {
        "value": "interface_force / interface_torque: the wrench the leg exerts on the robot, about the M3713B sensor origin, "
                 "in the sensor frame (at the home pose x forward, y left, z up)",
        "source": "Table IV's signs are not stated (all positive); compare magnitudes. 'mean' is signed, 'mean_abs' the mean "
                  "magnitude per stride. Mean forces are set by contact alone (the leg's mean momentum change over a "
                  "periodic stride is zero); inertial loads raise only the magnitudes and SDs."},
}


def assumptions(prosthesis: dict | None = None) -> dict:
    """All assumed parameters with sources: robot, leg, simulation, controllers, and the prosthesis' sim."""
    from gse.control import CONTROLLER_CHOICES
    from gse.prosthesis import LEG_ASSUMPTIONS
    from gse.robot import PTSR_ASSUMPTIONS

    doc = {"modelling": copy.deepcopy(MODELLING), "robot": copy.deepcopy(PTSR_ASSUMPTIONS),
           "leg": copy.deepcopy(LEG_ASSUMPTIONS), "simulation": copy.deepcopy(SIM_ASSUMPTIONS),
           "controller_choices": dict(CONTROLLER_CHOICES), "rig_parts": copy.deepcopy(RIG_PARTS)}
    if prosthesis is not None:
        doc["prosthesis"] = {"slug": prosthesis.get("slug"), "sim": copy.deepcopy(prosthesis.get("sim", {}))}
    return doc


def value(key: str):
    return SIM_ASSUMPTIONS[key]["value"]


# --- the rig -------------------------------------------------------------------------------------
# The imperfections of the real GSE rig as named, switchable parts. ``rig="ideal"`` turns every part
# off (the model as it was before these parts existed); ``rig="realistic"`` (the default) turns them
# all on. Each parameter: value, unit, range [lo, hi] (for an uncertain value: the span a
# sensitivity study draws from), its source, and whether it is an estimate. Joint indices are the
# PTSR's joints 1–6 (1–2 base and shoulder, 3 elbow, 4–6 wrist).

RIG_PARTS: dict[str, dict] = {
    "drive_compliance": {
        "description": "harmonic-drive joint elasticity between motor and link (Spong's flexible-joint model): "
                       "τ_link = K·(θ_m − q) + D·(θ̇_m − q̇); the reflected rotor inertia (gse.robot armature) moves "
                       "to the motor side; joint friction acts on the motor side",
        "parameters": {
            "drive_stiffness_nm_per_rad": {
                "value": [5.4e4, 5.4e4, 2.0e4, 0.67e4, 0.67e4, 0.67e4], "unit": "N·m/rad",
                "range": [[5.4e4, 1.0e5], [5.4e4, 1.0e5], [1.3e4, 4.4e4], [0.47e4, 1.3e4], [0.47e4, 1.3e4], [0.47e4, 1.3e4]],
                "estimate": True,
                "source": "Harmonic Drive CSF/CSG component-set catalogues: torsional stiffness K1 (below T1) … K3 (above T2) "
                          "of the size a UR10-class arm of these rated torques uses — size 32 at the base and shoulder "
                          "(K1 ≈ 5.4×10⁴ N·m/rad), 25 at the elbow (≈ 2×10⁴), 17 in the wrist (≈ 0.67×10⁴); the "
                          "low-load K1 is the nominal because the rig's joint torques stay far below the rated T2. The "
                          "RT-Sim robot's drives are not published: the size class is an estimate"},
            "drive_damping_ratio": {
                "value": 0.1, "unit": "1", "range": [0.03, 0.2], "estimate": True,
                "source": "estimate: structural damping of a harmonic drive's flexspline, ζ of the motor–link mode "
                          "(identified flexible-joint robots report ζ ≈ 0.05–0.2); D = 2ζ√(K·J_m)"},
        },
    },
    "control_loop": {
        "description": "the robot controller's sample-and-hold and its latency: the law runs every control period "
                       "on measurements that are `latency` old; its torque is held over the period",
        "parameters": {
            "control_latency_ms": {
                "value": 0.5, "unit": "ms", "range": [0.5, 1.0], "estimate": True,
                "source": "estimate: the law samples at the start of each 1 ms period and its torque reaches the drives "
                          "after the computation, within the period (a synchronous real-time loop: half a period "
                          "here, rounded to physics steps); the 6-axis sensor's acquisition box (SRI M8128 class) "
                          "streams at ≥ 1 kHz. Measured: with the drive compliance on, a whole period (1 ms) or more "
                          "makes the controllers' K2 (K2/J_m ≈ 1000 s⁻¹ at joints 3–5) chatter at ≈ 185 Hz against "
                          "the torque limits (27–35 % saturation at joints 3–5, 7E7, 1.0 m/s, position control)"},
        },
    },
    "force_sensor": {
        "description": "M3713B six-axis force/torque sensor: white noise, a tare bias (constant per run, drawn "
                       "from the seed) and the acquisition box's first-order low-pass filter",
        "parameters": {
            "force_noise_n": {"value": 0.3, "unit": "N", "range": [0.1, 1.0], "estimate": True,
                              "source": "estimate: SRI M37-series strain-gauge sensor, noise ≈ 0.05–0.1 % of a "
                                        "several-hundred-newton range (the existing rig value, kept)"},
            "torque_noise_nm": {"value": 0.02, "unit": "N·m", "range": [0.005, 0.05], "estimate": True,
                                "source": "estimate: as force_noise_n for a tens-of-N·m moment range"},
            "force_bias_sd_n": {"value": 1.0, "unit": "N", "range": [0.2, 3.0], "estimate": True,
                                "source": "estimate: zero offset left after taring and thermal drift, ≈ 0.1–0.5 % "
                                          "of range (strain-gauge F/T sensors specify zero drift of this order)"},
            "torque_bias_sd_nm": {"value": 0.05, "unit": "N·m", "range": [0.01, 0.15], "estimate": True,
                                  "source": "estimate: as force_bias_sd_n"},
            "sensor_filter_hz": {"value": 200.0, "unit": "Hz", "range": [50.0, 500.0], "estimate": True,
                                 "source": "estimate: −3 dB frequency of the acquisition box's digital low-pass "
                                           "(SRI M8128-class boxes offer selectable filters of tens to hundreds of Hz)"},
        },
    },
    "encoders": {
        "description": "the controller reads motor-side encoders, quantised (the drive's deflection is not seen)",
        "parameters": {
            "encoder_bits": {"value": 17, "unit": "bit/motor rev", "range": [13, 20], "estimate": True,
                             "source": "estimate: 17-bit absolute motor encoders, common on servo motors of this "
                                       "power class"},
            "gear_ratio": {"value": 100.0, "unit": "1", "range": [80.0, 160.0], "estimate": True,
                           "source": "estimate: harmonic-drive ratio of a UR10-class arm (the armature values assume ≈ 100)"},
        },
    },
    "joint_friction": {
        "description": "Coulomb (tanh, 0.01 rad/s) + viscous joint friction (the ideal rig has it too, at the link; "
                       "the realistic rig applies it on the motor side of the drive)",
        "parameters": {
            "robot_viscous_friction_nms_per_rad": {
                "value": [3.0, 3.0, 1.5, 0.4, 0.4, 0.3], "unit": "N·m·s/rad", "range": None, "estimate": True,
                "source": "SIM_ASSUMPTIONS['robot_viscous_friction_nms_per_rad']: order of the viscous friction "
                          "identified on harmonic-drive arms of this size"},
            "robot_coulomb_friction_nm": {
                "value": [4.0, 4.0, 2.0, 0.6, 0.6, 0.4], "unit": "N·m", "range": None, "estimate": True,
                "source": "SIM_ASSUMPTIONS['robot_coulomb_friction_nm']: ≈ 1–2 % of the rated torque, the no-load "
                          "running torque order of Harmonic Drive component sets at output speed"},
        },
    },
    "leg_structure": {
        "description": "axial compliance of the locked leg's load path (thigh tube, pyramid adapters, the locked "
                       "knee's structure, pylon) in series with the foot; lumped with the treadmill deck",
        "parameters": {
            "tube_axial_stiffness_n": {"value": 1.25e7, "unit": "N (E·A)", "range": [0.9e7, 1.6e7], "estimate": False,
                                       "source": "30 × 2 mm aluminium tube: E ≈ 71 GPa (7075-T6) × A = 176 mm²; "
                                                 "k = E·A / length for the thigh tube and the pylon"},
            "adapter_stiffness_n_per_m": {"value": 5.0e6, "unit": "N/m", "range": [2.0e6, 2.0e7], "estimate": True,
                                          "source": "estimate: pyramid adapter clamp contact compliance, per "
                                                    "adapter (4 in the load path: HDP–tube, tube–knee, knee–pylon, "
                                                    "pylon–foot); ISO 10328 static tests load these to kN with mm-order "
                                                    "deflection of the whole leg"},
            "locked_knee_stiffness_n_per_m": {"value": 2.0e6, "unit": "N/m", "range": [0.5e6, 5.0e6], "estimate": True,
                                              "source": "estimate: axial stiffness of a polycentric knee held in "
                                                        "extension (its linkage and bumpers); the 3R60's EBS stance-flexion "
                                                        "unit is taken as locked ('knee and ankle fixed', paper III-B)"},
        },
    },
    "foot": {
        "description": "the 1C10-class foot's keel/heel compliance: the catalogue foot's Hunt–Crossley sole points "
                       "(both rigs) — listed here with their source",
        "parameters": {
            "foot_flat_stiffness_n_per_mm": {"value": [24.0, 56.0], "unit": "N/mm (secant at 5 / 12 mm)", "range": None,
                                             "estimate": False,
                                             "source": "catalogue ottobock-1c10 contact_stiffness_n_per_m1_5: the shod "
                                                       "foot's secant stiffness, within published bench tests of "
                                                       "carbon prosthetic feet (forefoot ≈ 30–70 N/mm; heel softer)"},
            "foot_width_m": {"value": 0.085, "unit": "m", "range": [0.07, 0.10], "estimate": True,
                             "source": "estimate: width of a size-26 foot shell's sole (the contact patch of each sole "
                                       "point is its share of the sole length × this width; gives the peak plantar "
                                       "pressure in N/cm²)"},
        },
    },
    "treadmill": {
        "description": "the treadmill deck's vertical compliance (a mass–spring–damper under the belt) and the belt "
                       "drive's speed regulation (the foot's friction decelerates the belt, a first-order speed loop "
                       "restores it)",
        "parameters": {
            "deck_stiffness_n_per_m": {"value": 5.0e5, "unit": "N/m", "range": [7.5e4, 9.5e5], "estimate": True,
                                       "source": "Kerdok et al. 2002 (J Appl Physiol 92:469): treadmill surfaces of "
                                                 "75.4–945.7 kN/m, the stiffest a standard deck; the zebris FDM "
                                                 "pressure mat under the belt adds compliance: nominal an estimate "
                                                 "within that range"},
            "deck_mass_kg": {"value": 10.0, "unit": "kg", "range": [5.0, 30.0], "estimate": True,
                             "source": "estimate: the part of the deck and belt that moves under one foot"},
            "deck_damping_ratio": {"value": 0.3, "unit": "1", "range": [0.1, 0.6], "estimate": True,
                                   "source": "estimate: deck elastomer mounts"},
            "belt_inertia_kg": {"value": 300.0, "unit": "kg (translational equivalent)", "range": [100.0, 1000.0],
                                "estimate": True,
                                "source": "estimate: belt, rollers, flywheel and motor rotor reflected to the belt surface, "
                                          "with belt_regulation_s sized to measured behaviour: Willwacher et al. 2021 "
                                          "(Sci Rep 11:2244) found walking belt-speed dips of a few % of target and mean "
                                          "speeds 98–103 %; a walker's ≈ 150 N braking force then needs a speed loop of "
                                          "m/τ ≈ 6 kN·s/m (2.5 % at 1 m/s)"},
            "belt_regulation_s": {"value": 0.05, "unit": "s", "range": [0.02, 0.2], "estimate": True,
                                  "source": "estimate: time constant of the belt speed loop, see belt_inertia_kg"},
        },
    },
    "placement": {
        "description": "how the column elevator places the leg: the sole reaches the belt surface at the mid-stance "
                       "pelvis height (preload 0), as the human stance leg does; replaces the ideal rig's preload_m, "
                       "which was set against Table IV",
        "parameters": {
            "preload_m": {"value": 0.0, "unit": "m", "range": [-0.01, 0.01], "estimate": True,
                          "source": "chosen (physical rule, not fitted): the leg's sole touches the belt at the "
                                    "mid-stance pelvis height; ± 1 cm of set-up error (tube cut, elevator setting)"},
        },
    },
}

RIGS = ("ideal", "realistic")


class RigModel:
    """The rig a run simulates: ``RigModel("realistic")`` (every part of :data:`RIG_PARTS` on),
    ``RigModel("ideal")`` (none), or a selection (``parts``) with parameter overrides (``overrides``:
    {parameter: value}, e.g. a sensitivity draw within the stated ranges)."""

    def __init__(self, name: str = "realistic", *, parts=None, overrides: dict | None = None):
        from gse.errors import SimulationError

        if name not in RIGS:
            raise SimulationError(f"rig must be one of {', '.join(RIGS)}, got {name!r}")
        self.name = name
        if parts is None:
            parts = tuple(RIG_PARTS) if name == "realistic" else ()
        unknown = [p for p in parts if p not in RIG_PARTS]
        if unknown:
            raise SimulationError(f"unknown rig part(s) {unknown}; known: {', '.join(RIG_PARTS)}")
        self.parts = tuple(p for p in RIG_PARTS if p in parts)
        known = {k for p in RIG_PARTS.values() for k in p["parameters"]}
        bad = [k for k in (overrides or {}) if k not in known]
        if bad:
            raise SimulationError(f"unknown rig parameter(s) {bad}")
        self.overrides = dict(overrides or {})

    @classmethod
    def of(cls, rig) -> "RigModel":
        if isinstance(rig, RigModel):
            return rig
        if rig is None:
            return cls("realistic")
        return cls(str(rig))

    def on(self, part: str) -> bool:
        return part in self.parts

    def value(self, key: str):
        if key in self.overrides:
            return self.overrides[key]
        for p in RIG_PARTS.values():
            if key in p["parameters"]:
                return p["parameters"][key]["value"]
        raise KeyError(key)

    def assumptions(self) -> list[dict]:
        """The result's ``assumptions`` list: one entry per rig parameter, with whether its part is on."""
        out = []
        for part, spec in RIG_PARTS.items():
            for key, p in spec["parameters"].items():
                out.append({"part": part, "name": key, "enabled": self.on(part), "value": copy.deepcopy(self.value(key)),
                            "unit": p["unit"], "range": copy.deepcopy(p["range"]), "estimate": bool(p["estimate"]),
                            "source": p["source"], "overridden": key in self.overrides})
        return out
