"""Reference data that ships with GSE Lab: the prostheses of the GSE paper's Table II (and the
knee, foot and knee–ankle used with them) and the subjects of its Table III.

Every simulation parameter carries its unit in its key and a ``source``; values the papers do
not state are marked as assumptions, with the reasoning, so a lab can replace them with
measured values (``PATCH /prostheses/{slug}``).
"""

from __future__ import annotations

import copy
from typing import Any

GSE_PAPER = "Li et al., 'A Gait Simulation and Evaluation System for Hip Disarticulation Prostheses', IEEE T-ASE 2020"
OSL_PAPER = "OSL-DNN: 'Direct mapping of benchmark data to impedance parameters for an open-source bionic leg'"

# Table II of the GSE paper, exactly; then the components used with the HDPs in its tests and the
# OSL of the second paper. `sim` holds what the simulation needs (see gse.prosthesis).
_PROSTHESES: list[dict[str, Any]] = [
    {
        "slug": "otto-7e7", "name": "Otto 7E7", "component": "hip", "weight_g": 875.0,
        "motion_range_deg": 130.0, "drive": "passive-spring", "mechanism": "single-axis",
        "max_support_kg": 100.0, "manufacturer": "Otto Bock HealthCare GmbH",
        "source": f"{GSE_PAPER}, Table II",
        "sim": {
            "build_height_m": {"value": 0.07, "source": "assumed: sensor tool face to hip axis, 7E7 with its pelvic-socket adapter plate"},
            "proximal_mass_fraction": {"value": 0.5, "source": "assumed: half of the joint's 875 g (housing and adapter) stays with the sensor"},
            "hip_stiffness_nm_per_rad": {"value": 22.0, "source": "assumed: swing-control extensor spring (as the 7E8 of the same line: 'swing phase control: extensor, spring force adjustable'); with the leg's gravity stiffness (≈ 14 N·m/rad) the locked-knee leg swings through in ≈ 0.45 s, the swing time of a 1 m/s stride"},
            "hip_rest_angle_deg": {"value": 0.0, "source": "assumed: extensor neutral with the leg upright (it resists flexion and ends the swing; a +10° flexion-assist neutral, tried first, sent the foot too far forward to land before mid-stance)"},
            "hip_damping_flexion_nms_per_rad": {"value": 0.5, "source": "assumed: bearing friction and the extensor mechanism's hysteresis (no hydraulics)"},
            "hip_damping_extension_nms_per_rad": {"value": 0.5, "source": "assumed: as flexion"},
            "hip_coulomb_friction_nm": {"value": 0.4, "source": "assumed: Coulomb friction of the hip bearing and the extensor mechanism (every real joint dissipates; without it a nearly conservative spring's stance work had no definite sign)"},
            "extension_stop_deg": {"value": -20.0, "source": "assumed: Table II range 130° split as 20° extension + 110° flexion"},
            "flexion_stop_deg": {"value": 110.0, "source": "assumed: as extension_stop_deg"},
            "stop_stiffness_nm_per_rad": {"value": 800.0, "source": "assumed: rubber bumper end stop"},
            "stop_damping_nms_per_rad": {"value": 5.0, "source": "assumed: bumper damping"},
            "frontal_stiffness_nm_per_rad": {"value": 150.0, "source": "inferred from Table IV: its mean τx (0.26–0.42 N·m) is 2–3 % of its mean fy (11–17 N) in N·m per N, so the mean lateral load passes within ≈ 3 cm of the sensor — impossible for a leg rigid in ab/adduction (τx/fy would be the ≈ 0.9 m leg length). The mounting (pyramid adapters, bearing play, housing) therefore gives the leg a frontal-plane compliance at the hip; stiffness assumed so the shod foot, once planted, does not slide sideways under the pelvic sway and list"},
            "frontal_damping_nms_per_rad": {"value": 8.0, "source": "assumed: damping ratio ≈ 0.5 of the leg's frontal pendulum (I ≈ 0.75 kg·m² about the hip)"},
            "frontal_range_deg": {"value": 12.0, "source": "assumed: stops of that compliance at ±12°"},
            "motor_torque_limit_nm": {"value": 0.0, "source": "Table II: passive (no motor)"},
            "rotor_inertia_kg_m2": {"value": 0.0, "source": "Table II: passive (no motor)"},
        },
    },
    {
        "slug": "helix-3d", "name": "Helix3D", "component": "hip", "weight_g": 990.0,
        "motion_range_deg": 130.0, "drive": "passive-hydraulic", "mechanism": "polycentric",
        "max_support_kg": 100.0, "manufacturer": "Otto Bock HealthCare GmbH",
        "source": f"{GSE_PAPER}, Table II",
        "sim": {
            "build_height_m": {"value": 0.09, "source": "assumed: sensor tool face to the instantaneous centre of rotation of the polycentric linkage"},
            "polycentric_model": {"value": "single revolute at the mid-stance instantaneous centre", "source": "assumed approximation of the Helix3D four-bar hip (Table II: polycentric)"},
            "proximal_mass_fraction": {"value": 0.5, "source": "assumed: half of the 990 g with the sensor side"},
            "hip_stiffness_nm_per_rad": {"value": 15.0, "source": "assumed: the hydraulic unit's spring, weaker than the 7E7's extensor (the Helix3D controls the swing mainly hydraulically)"},
            "hip_rest_angle_deg": {"value": 0.0, "source": "assumed: spring neutral with the leg upright, as otto-7e7 (a +10° neutral with 1.5/3.0 N·m·s/rad hydraulics, tried first, kept the locked leg pinned under the hip: 17° of hip motion and 700–980 N at every pelvic low)"},
            "hip_damping_flexion_nms_per_rad": {"value": 0.5, "source": "assumed: hydraulic swing-flexion resistance, low enough for the passive leg to swing through in a 1 m/s swing phase (Table II: passive-hydraulic)"},
            "hip_damping_extension_nms_per_rad": {"value": 2.0, "source": "assumed: hydraulic stance (extension) resistance, 4× the flexion setting"},
            "hip_coulomb_friction_nm": {"value": 0.4, "source": "assumed: Coulomb friction of the linkage bearings and hydraulic seals"},
            "extension_stop_deg": {"value": -20.0, "source": "assumed: Table II range 130° as 20° + 110°"},
            "flexion_stop_deg": {"value": 110.0, "source": "assumed: as extension_stop_deg"},
            "stop_stiffness_nm_per_rad": {"value": 800.0, "source": "assumed: as otto-7e7"},
            "stop_damping_nms_per_rad": {"value": 5.0, "source": "assumed: as otto-7e7"},
            "frontal_stiffness_nm_per_rad": {"value": 150.0, "source": "inferred from Table IV: its mean τx (0.26–0.42 N·m) is 2–3 % of its mean fy (11–17 N) in N·m per N, so the mean lateral load passes within ≈ 3 cm of the sensor — impossible for a leg rigid in ab/adduction (τx/fy would be the ≈ 0.9 m leg length). The mounting (pyramid adapters, bearing play, housing) therefore gives the leg a frontal-plane compliance at the hip; stiffness assumed so the shod foot, once planted, does not slide sideways under the pelvic sway and list"},
            "frontal_damping_nms_per_rad": {"value": 8.0, "source": "assumed: damping ratio ≈ 0.5 of the leg's frontal pendulum (I ≈ 0.75 kg·m² about the hip)"},
            "frontal_range_deg": {"value": 12.0, "source": "assumed: stops of that compliance at ±12°"},
            "motor_torque_limit_nm": {"value": 0.0, "source": "Table II: passive (no motor)"},
            "rotor_inertia_kg_m2": {"value": 0.0, "source": "Table II: passive (no motor)"},
        },
    },
    {
        "slug": "rcm-hdp", "name": "RCM HDP", "component": "hip", "weight_g": 2460.0,
        "motion_range_deg": 145.0, "drive": "active-motor", "mechanism": "single-axis",
        "max_support_kg": 120.0, "manufacturer": "University of Shanghai for Science and Technology (authors' team)",
        "source": f"{GSE_PAPER}, Table II",
        "sim": {
            "build_height_m": {"value": 0.12, "source": "assumed: motor and gearbox housing between sensor and hip axis"},
            "proximal_mass_fraction": {"value": 0.6, "source": "assumed: motor and gearbox (most of the 2460 g) on the sensor side"},
            "hip_stiffness_nm_per_rad": {"value": 0.0, "source": "Table II: active motor, no spring"},
            "hip_rest_angle_deg": {"value": 0.0, "source": "no spring"},
            "hip_damping_flexion_nms_per_rad": {"value": 0.5, "source": "assumed: gearbox friction"},
            "hip_damping_extension_nms_per_rad": {"value": 0.5, "source": "assumed: gearbox friction"},
            "hip_coulomb_friction_nm": {"value": 0.8, "source": "assumed: Coulomb friction of the gearbox (back-driven)"},
            "extension_stop_deg": {"value": -25.0, "source": "assumed: Table II range 145° as 25° + 120°"},
            "flexion_stop_deg": {"value": 120.0, "source": "assumed: as extension_stop_deg"},
            "stop_stiffness_nm_per_rad": {"value": 800.0, "source": "assumed: as otto-7e7"},
            "stop_damping_nms_per_rad": {"value": 5.0, "source": "assumed: as otto-7e7"},
            "frontal_stiffness_nm_per_rad": {"value": 150.0, "source": "inferred from Table IV: its mean τx (0.26–0.42 N·m) is 2–3 % of its mean fy (11–17 N) in N·m per N, so the mean lateral load passes within ≈ 3 cm of the sensor — impossible for a leg rigid in ab/adduction (τx/fy would be the ≈ 0.9 m leg length). The mounting (pyramid adapters, bearing play, housing) therefore gives the leg a frontal-plane compliance at the hip; stiffness assumed so the shod foot, once planted, does not slide sideways under the pelvic sway and list"},
            "frontal_damping_nms_per_rad": {"value": 8.0, "source": "assumed: damping ratio ≈ 0.5 of the leg's frontal pendulum (I ≈ 0.75 kg·m² about the hip)"},
            "frontal_range_deg": {"value": 12.0, "source": "assumed: stops of that compliance at ±12°"},
            "motor_torque_limit_nm": {"value": 40.0, "source": "assumed: paper's moments reach 0.46 N·m/kg (≈ 33 N·m at 72.5 kg); limit a little above"},
            "rotor_inertia_kg_m2": {"value": 0.02, "source": "assumed: reflected rotor inertia of the hip drive"},
            "stance_extension_moment_nm": {"value": 22.0, "source": "assumed: active extension moment in stance (paper: up to 0.46 N·m/kg extension), ramped in over 60 ms"},
            "stance_load_threshold_n": {"value": 30.0, "source": "assumed: the prosthesis' own load sensor switches stance above this"},
            "swing_target_deg": {"value": 8.0, "source": "assumed: swing target of the hip drive's PD law (slight flexion so the foot comes back to the belt; 25° kept the foot in the air)"},
            "swing_stiffness_nm_per_rad": {"value": 35.0, "source": "assumed: swing PD stiffness"},
            "swing_damping_nms_per_rad": {"value": 1.5, "source": "assumed: swing PD damping"},
            "swing_trigger_deg": {"value": -10.0, "source": "assumed: the drive's state machine starts the swing only when the joint is unloaded and extended past −10° (load alone mistook the locked leg's brief mid-stance unloading for toe-off and swung the leg forward into the next pelvic low)"},
        },
    },
    {
        "slug": "ottobock-3r60", "name": "3R60", "component": "knee", "weight_g": None,
        "motion_range_deg": None, "drive": "passive-hydraulic", "mechanism": "polycentric",
        "max_support_kg": None, "manufacturer": "Otto Bock HealthCare GmbH",
        "source": f"{GSE_PAPER}, sections III-A and III-B (used fixed in the HDP tests)",
        "sim": {
            "mass_kg": {"value": 0.92, "source": "assumed: ≈ 0.9 kg polycentric hydraulic knee (catalogue order of magnitude)"},
            "build_height_m": {"value": 0.10, "source": "assumed: knee axis to the pylon adapter"},
            "knee_free": {"value": False, "source": "GSE paper III-B: knee and ankle fixed during the HDP tests (read as locked). The free option models the swing hydraulics, the extension assist and the extension stop only — not the 3R60's stance control (polycentric locking, EBS stance flexion) — so on the rig the free knee stays flexed (≈ 16–52° at 1.0 m/s)"},
            "flexion_damping_nms_per_rad": {"value": 1.2, "source": "assumed: hydraulic swing resistance, used only when the knee is free"},
            "extension_spring_nm_per_rad": {"value": 2.0, "source": "assumed: extension assist, used only when the knee is free"},
            "extension_stop_stiffness_nm_per_rad": {"value": 1500.0, "source": "assumed: hyperextension stop, used only when the knee is free"},
            # the 3R60 as the tested prosthesis on the thigh rig (gse.prosthesis._knee, issue 14)
            "proximal_build_height_m": {"value": 0.06, "source": "assumed: sensor face (pyramid adapter on the socket) to the knee's instantaneous centre of rotation at full extension"},
            "max_flexion_deg": {"value": 150.0, "source": "assumed: knee flexion stop of a polycentric hydraulic knee (the 3R60's published maximum knee flexion is of this order; not in the seed papers)"},
            "ebs_max_flexion_deg": {"value": 15.0, "source": "assumed: EBS (Ergonomically Balanced Stride) stance flexion of up to ≈ 15° (Otto Bock's description of the 3R60's elastic stance-flexion unit; value not in the seed papers)"},
            "ebs_stiffness_nm_per_rad": {"value": 250.0, "source": "assumed: the EBS elastomer's stiffness; 250 N·m/rad lets a 60–80 kg user's ≈ 0.5 N·m/kg loading-response knee moment flex it by 7–9°, inside its 15° range"},
            "stance_load_threshold_n": {"value": 100.0, "source": "assumed: axial load above which the polycentric linkage is in stance (geometrically locked, EBS active)"},
            "swing_flexion_damping_nms_per_rad": {"value": 1.5, "source": "assumed: hydraulic swing-flexion resistance (3R60: adjustable hydraulic swing phase control), sets peak swing flexion ≈ 60–65° at 1 m/s"},
            "swing_extension_damping_nms_per_rad": {"value": 3.0, "source": "assumed: hydraulic swing-extension resistance (adjustable), ≈ 2× flexion to soften the terminal impact"},
            "coulomb_friction_nm": {"value": 0.3, "source": "assumed: bearing and seal friction of the linkage"},
        },
    },
    {
        "slug": "ottobock-1c10", "name": "1C10 Terion", "component": "foot", "weight_g": None,
        "motion_range_deg": None, "drive": "passive-spring", "mechanism": "single-axis",
        "max_support_kg": None, "manufacturer": "Otto Bock HealthCare GmbH",
        "source": f"{GSE_PAPER}, sections III-A and III-B",
        "sim": {
            "mass_kg": {"value": 0.55, "source": "assumed: carbon foot with foot shell, size ≈ 26 cm"},
            "ankle_height_m": {"value": 0.08, "source": "assumed: ankle adapter to sole"},
            "heel_x_m": {"value": -0.07, "source": "assumed: rear end of the shod sole behind the ankle axis (26 cm foot in a shoe, ankle ≈ 27 % of the length from the heel)"},
            "toe_x_m": {"value": 0.19, "source": "assumed: front end of the shod sole in front of the ankle axis"},
            "rollover_radius_m": {"value": 0.39, "source": "Hansen & Meier 2010 (Clin Biomech 25:248): ankle–foot roll-over shapes are near-circular arcs of radius ≈ 22 % of stature in adults and children; 0.22 × 1.77 m (H1)"},
            "rollover_centre_x_m": {"value": 0.03, "source": "assumed: lowest point of the roll-over arc a few cm in front of the ankle axis (Hansen & Childress)"},
            "ball_x_m": {"value": 0.12, "source": "assumed: ball of the foot (metatarsal heads, ≈ 73 % of the length from the heel), where the loaded roll-over arc ends"},
            "sole_points": {"value": 8, "source": "chosen: contact points evenly in angle on the roll-over arc from heel to ball (≈ 2.7 cm apart; sag between points < 0.3 mm)"},
            "toe_points": {"value": 2, "source": "chosen: contact points on the toe section between the ball and the toe tip"},
            "toe_stiffness_ratio": {"value": 0.1, "source": "assumed: the toes bend at the toe break (foot shell and shoe), so a toe point is ≈ 10× softer than the keel under the arc"},
            "toe_spring_m": {"value": 0.005, "source": "assumed: toe spring (upturn) of the shoe at the tip, beyond the arc's tangent"},
            "contact_stiffness_n_per_m1_5": {"value": 1.5e5, "source": "assumed, per sole point (F = k·δ^1.5): the whole shod foot, flat on the belt, then carries ≈ 120 / 300 / 675 N at 5 / 8 / 12 mm (secant 24–56 N/mm), the range of prosthetic-foot vertical stiffness in series with a shoe (forefoot ≈ 30–70 N/mm in bench tests)"},
            "contact_damping_s_per_m": {"value": 0.5, "source": "assumed: Hunt–Crossley α (F = kδ^1.5(1 + 1.5αδ̇)), restitution ≈ 0.7 at 0.5 m/s"},
            "friction_coefficient": {"value": 0.8, "source": "assumed: static friction of a rubber shoe sole on a treadmill belt"},
            "friction_coefficient_kinetic": {"value": 0.5, "source": "assumed: sliding (kinetic) friction of the sole, below the static value as for rubber on dry surfaces (dynamic COF ≈ 0.4–0.7); acts while a sole point slides, e.g. a toe scuffing in early swing"},
            "tangential_stiffness_n_per_m": {"value": 4.0e4, "source": "assumed: sole shear compliance of the stick–slip (bristle) friction model"},
            "tangential_damping_ns_per_m": {"value": 150.0, "source": "assumed: bristle damping (ζ ≈ 0.4 on the foot's effective mass)"},
            # the keel's sagittal compliance as an equivalent ankle joint (tested alone or below a knee)
            "ankle_stiffness_nm_per_rad": {"value": 400.0, "source": "assumed: equivalent rotational stiffness of a carbon keel about the ankle (≈ 7 N·m/deg, the order of the able-bodied ankle's stance quasi-stiffness for a 70 kg adult)"},
            "ankle_damping_nms_per_rad": {"value": 2.0, "source": "assumed: keel and foot-shell hysteresis"},
            "ankle_plantarflexion_limit_deg": {"value": 15.0, "source": "assumed: heel-spring deflection limit"},
            "ankle_dorsiflexion_limit_deg": {"value": 20.0, "source": "assumed: keel deflection limit"},
            "locked_knee_build_height_m": {"value": 0.06, "source": "assumed: sensor face to the knee line of the rigid knee adapter the foot is tested under (the PTSR's column, 0.3 m at its lowest, cannot bring a flange on the shank down to a transtibial socket, so a foot alone hangs from the replayed thigh on a locked knee, as in the GSE paper's fixed-knee builds)"},
        },
    },
    {
        "slug": "osl-knee-ankle", "name": "Open-Source Leg", "component": "knee-ankle", "weight_g": None,
        "motion_range_deg": None, "drive": "active-motor", "mechanism": "single-axis",
        "max_support_kg": None, "manufacturer": "Open-Source Leg project (University of Michigan)",
        "source": f"{OSL_PAPER}, section II",
        "sim": {
            "mass_kg": {"value": 4.0, "source": "OSL-DNN paper II-B: the OSL has a total mass of ~4 kg"},
            "proximal_build_height_m": {"value": 0.05, "source": "assumed: load cell and pyramid adapter above the knee axis"},
            "knee_housing_mass_kg": {"value": 1.0, "source": "as gse.osl.bypass.OSLLeg (assumed split of the ~4 kg)"},
            "shank_mass_kg": {"value": 2.2, "source": "as gse.osl.bypass.OSLLeg: knee output, pylon and ankle actuator"},
            "foot_mass_kg": {"value": 0.8, "source": "as gse.osl.bypass.OSLLeg: ankle output, carbon foot and shoe"},
            "ankle_height_m": {"value": 0.07, "source": "as gse.osl.bypass.OSLLeg"},
            "knee_gear_ratio": {"value": 41.5, "source": "opensourceleg library's knee transmission 9 × 83/18 (three-stage belt drive, OSL-DNN paper II-B)"},
            "ankle_gear_ratio": {"value": 58.4, "source": "assumed: two-stage belt drive in series with the ankle linkage, ≈ 58:1 near neutral (as gse.osl.bypass)"},
            "knee_reflected_inertia_kg_m2": {"value": 0.12, "source": "as gse.osl.bypass.OSLLeg: rotor inertia ≈ 5e-5 kg·m² × 49²"},
            "ankle_reflected_inertia_kg_m2": {"value": 0.17, "source": "as gse.osl.bypass.OSLLeg: ≈ 5e-5 kg·m² × 58²"},
            "knee_transmission_damping_nms_per_rad": {"value": 1.0, "source": "as gse.osl.bypass.OSLLeg"},
            "ankle_transmission_damping_nms_per_rad": {"value": 1.0, "source": "as gse.osl.bypass.OSLLeg"},
            "knee_torque_limit_nm": {"value": 80.0, "source": "assumed: continuous joint torque of the Dephy actuator through the knee transmission (order of the OSL's published figures; not in the seed papers)"},
            "ankle_torque_limit_nm": {"value": 120.0, "source": "assumed: as knee_torque_limit_nm through the ankle's higher ratio"},
            "max_flexion_deg": {"value": 120.0, "source": "assumed: OSL knee range 0–120°"},
            "ankle_limit_deg": {"value": 30.0, "source": "as gse.osl.bypass.OSLLeg (±30° stops)"},
            "stop_stiffness_nm_per_rad": {"value": 800.0, "source": "as gse.osl.bypass.OSLLeg"},
            "heel_x_m": {"value": -0.06, "source": "as gse.osl.bypass.OSLLeg"},
            "toe_x_m": {"value": 0.17, "source": "as gse.osl.bypass.OSLLeg"},
        },
    },
]

# Table III of the GSE paper. Codes only: GSE Lab stores no names.
_SUBJECTS: list[dict[str, Any]] = [
    {"code": "HD", "group": "amputee", "amputation": "hip-disarticulation", "amputated_side": "left",
     "sex": "M", "age_years": 31, "height_cm": 175.0, "mass_kg": 60.0, "mean_si_percent": 29.75},
    {"code": "H1", "group": "able-bodied", "amputation": "none", "amputated_side": None,
     "sex": "M", "age_years": 26, "height_cm": 177.0, "mass_kg": 72.5, "mean_si_percent": 15.31},
    {"code": "H2", "group": "able-bodied", "amputation": "none", "amputated_side": None,
     "sex": "M", "age_years": 27, "height_cm": 176.0, "mass_kg": 79.0, "mean_si_percent": 17.64},
]


def prostheses() -> list[dict[str, Any]]:
    """A fresh copy of the shipped prosthesis catalogue."""
    return copy.deepcopy(_PROSTHESES)


def prosthesis(slug: str) -> dict[str, Any]:
    for p in _PROSTHESES:
        if p["slug"] == slug:
            return copy.deepcopy(p)
    known = ", ".join(p["slug"] for p in _PROSTHESES)
    raise KeyError(f"unknown prosthesis {slug!r} (known: {known})")


def demo_subjects() -> list[dict[str, Any]]:
    """Table III's subjects (HD, H1, H2)."""
    return copy.deepcopy(_SUBJECTS)
