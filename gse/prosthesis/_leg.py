"""The tested prosthetic leg hanging from the PTSR flange: HDP hip joint, thigh tube, knee, shank, foot.

A :class:`ProstheticLeg` is a description built once from catalogue entries (their ``sim`` dicts)
and :data:`LEG_ASSUMPTIONS`. Geometry is given in the hip frame H: origin on the hip axis, x
forward, y up along the leg (toward the robot), z the hip axis (to the right), so a positive hip
angle is flexion (foot forward). With a free knee the knee frame K has x forward, y down the
shank and z to the left, so a positive knee angle is flexion (foot backward).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from gse.errors import SimulationError

DRIVES = ("passive-spring", "passive-hydraulic", "active-motor")

LEG_ASSUMPTIONS: dict[str, dict] = {
    "leg_length_m": {"value": 0.92, "source": "assumed default flange-to-sole length when the trajectory gives no "
                                              "pelvis height (≈ pelvis-centre height of a 175 cm adult)"},
    "tube_mass_per_length_kg_per_m": {"value": 0.6, "source": "assumed: 30 mm aluminium tube with clamp adapters"},
    "tube_adapter_mass_kg": {"value": 0.15, "source": "assumed: pyramid adapters at both tube ends"},
    "shank_length_m": {"value": 0.33, "source": "assumed: knee axis to ankle adapter (pylon + knee build height)"},
    "shank_pylon_mass_kg": {"value": 0.30, "source": "assumed: pylon with adapters"},
    "tube_radius_m": {"value": 0.015, "source": "assumed: 30 mm tube"},
    "min_thigh_tube_m": {"value": 0.05, "source": "assumed: shortest customised thigh tube (paper III-B: tubes cut to equalise leg length)"},
}


def sim_value(entry: dict, key: str, default=None):
    """A parameter of a catalogue entry's ``sim`` dict; accepts {'value', 'source'} or a plain value."""
    sim = entry.get("sim") or {}
    if key not in sim:
        if default is None:
            raise SimulationError(f"prosthesis {entry.get('slug')!r}: sim parameter {key!r} is missing")
        return default
    v = sim[key]
    return v["value"] if isinstance(v, dict) and "value" in v else v


def _a(key):
    return LEG_ASSUMPTIONS[key]["value"]


@dataclass(frozen=True)
class Body:
    """A rigid segment: mass (kg), com (3,) and rotational inertia (3, 3) about the com, in its frame."""

    name: str
    mass_kg: float
    com_m: np.ndarray
    inertia_kg_m2: np.ndarray

    def pin_inertia(self) -> pin.Inertia:
        return pin.Inertia(self.mass_kg, np.asarray(self.com_m, float), np.asarray(self.inertia_kg_m2, float))


@dataclass(frozen=True)
class ProstheticLeg:
    """Description of the hanging leg. Units SI; joint parameters in N·m, rad, s."""

    hip_slug: str
    drive: str
    build_height_m: float          # sensor tool face → hip axis
    leg_length_m: float            # sensor tool face → sole, leg straight
    thigh_length_m: float          # hip axis → knee axis
    shank_length_m: float          # knee axis → ankle
    ankle_height_m: float          # ankle → sole
    proximal: Body                 # rigid with the sensor, in frame H (not rotating)
    thigh: Body                    # rotates with the hip, in frame H
    shank: Body | None             # only with a free knee, in frame K
    knee_free: bool
    contact_points_m: np.ndarray   # (n, 3) sole points (roll-over arc, then toes), heel first, in the last body's frame
    contact_stiffness_scale: np.ndarray  # (n,) per-point factor on the foot's contact stiffness
    hip: dict                      # passive/active hip joint parameters (SI)
    knee: dict
    foot_contact: dict
    parameters: dict               # every parameter used, with its source (JSON-serialisable)
    # "hip" (the HDP leg), or a leg hanging from a socket (gse.prosthesis._knee): "knee" (a knee and
    # the foot's ankle compliance), "knee-ankle" (the OSL), "foot" (a foot alone). joint_roles names
    # what the plant's first and second leg joints are, with the sign from plant angle to the joint's
    # clinical angle (knee flexion, ankle dorsiflexion positive)
    layout: str = "hip"
    joint_roles: tuple = (("hip", 1.0), ("knee", 1.0))

    @property
    def mass_kg(self) -> float:
        return self.proximal.mass_kg + self.thigh.mass_kg + (self.shank.mass_kg if self.shank else 0.0)

    def rigid_payload(self) -> pin.Inertia:
        """The whole leg locked at hip (and knee) angle 0, as one inertia in frame H."""
        I = self.proximal.pin_inertia() + self.thigh.pin_inertia()
        if self.shank is not None:
            I += knee_placement(self).act(self.shank.pin_inertia())
        return I


# Shipped values of the frontal-compliance keys (see the HDP entries of gse/catalogue.py), used for
# prosthesis records stored before the keys existed.
FRONTAL_DEFAULTS = {"frontal_stiffness_nm_per_rad": 150.0, "frontal_damping_nms_per_rad": 8.0, "frontal_range_deg": 12.0}
SOLE_DEFAULTS = {"rollover_radius_m": 0.30, "rollover_centre_x_m": 0.04, "sole_points": 9}


def sole_points(foot: dict) -> np.ndarray:
    """Contact points of the foot's sole, (n, 3): x forward of the ankle axis, height above the
    sole's lowest point, and a stiffness factor. Points lie evenly in angle on the roll-over arc
    (radius R, lowest point at x = rollover_centre_x_m) from the heel to the ball of the foot;
    beyond the ball the toe section rises along the arc's tangent plus the toe spring, with its
    contact stiffness scaled by toe_stiffness_ratio (the toes bend at the toe break). R ≤ 0 gives
    the heel and toe end points of a flat, uniform sole."""
    heel, toe = float(sim_value(foot, "heel_x_m")), float(sim_value(foot, "toe_x_m"))
    R = float(sim_value(foot, "rollover_radius_m", SOLE_DEFAULTS["rollover_radius_m"]))
    xc = float(sim_value(foot, "rollover_centre_x_m", SOLE_DEFAULTS["rollover_centre_x_m"]))
    n = int(sim_value(foot, "sole_points", SOLE_DEFAULTS["sole_points"]))
    ball = float(sim_value(foot, "ball_x_m", toe))
    n_toe = int(sim_value(foot, "toe_points", 0)) if ball < toe else 0
    ratio = float(sim_value(foot, "toe_stiffness_ratio", 1.0))
    spring = float(sim_value(foot, "toe_spring_m", 0.0))
    if R <= 0 or n < 2:
        return np.array([[heel, 0.0, 1.0], [toe, 0.0, 1.0]])
    if not (heel < xc < ball <= toe) or max(xc - heel, ball - xc) >= R:
        raise SimulationError(f"foot {foot.get('slug')!r}: roll-over arc (R = {R} m, lowest at x = {xc} m) does not "
                              f"span heel {heel} m … ball {ball} m")
    a = np.linspace(np.arcsin((heel - xc) / R), np.arcsin((ball - xc) / R), n)
    pts = [np.column_stack([xc + R * np.sin(a), R * (1.0 - np.cos(a)), np.ones(n)])]
    if n_toe:
        xt = ball + (toe - ball) * np.arange(1, n_toe + 1) / n_toe
        slope = np.tan(a[-1])
        ht = R * (1.0 - np.cos(a[-1])) + slope * (xt - ball) + spring * ((xt - ball) / (toe - ball)) ** 2
        pts.append(np.column_stack([xt, ht, np.full(n_toe, ratio)]))
    return np.vstack(pts)


def knee_placement(leg: ProstheticLeg) -> pin.SE3:
    """Frame K in frame H (knee angle 0): below the hip by the thigh length, z flipped."""
    R = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
    return pin.SE3(R, np.array([0.0, -leg.thigh_length_m, 0.0]))


def _rod(mass, length, y_top, y_bot, r):
    """Uniform rod along y from y_top down to y_bot (y_bot < y_top)."""
    it = mass * (3 * r * r + length * length) / 12.0
    return mass, np.array([0.0, 0.5 * (y_top + y_bot), 0.0]), np.diag([it, 0.5 * mass * r * r, it])


def _combine(parts):
    """Combine (mass, com, I_com) parts into one Body-like tuple."""
    I = pin.Inertia.Zero()
    for m, c, Ic in parts:
        if m > 0:
            I += pin.Inertia(m, c, Ic)
    return I.mass, I.lever.copy(), I.inertia.copy()


def build_leg(hip: dict, knee: dict, foot: dict, *, leg_length_m: float | None = None,
              knee_free: bool | None = None) -> ProstheticLeg:
    """Build the leg from catalogue entries (hip: a Table II HDP; knee: 3R60; foot: 1C10). A
    ``knee``, ``knee-ankle`` or ``foot`` entry as the first argument builds the leg that hangs from
    a socket on the thigh (or shank) the robot replays (gse.prosthesis._knee)."""
    if hip.get("component") in ("knee", "knee-ankle", "foot"):
        from gse.prosthesis._knee import build_socket_leg
        return build_socket_leg(hip, foot, shank_length_m=leg_length_m)
    if hip.get("component") != "hip":
        raise SimulationError(f"{hip.get('slug')!r} is not a hip prosthesis (component {hip.get('component')!r})")
    drive = hip.get("drive")
    if drive not in DRIVES:
        raise SimulationError(f"{hip.get('slug')!r}: drive {drive!r} is not simulated (known: {', '.join(DRIVES)})")
    L = float(leg_length_m if leg_length_m is not None else _a("leg_length_m"))
    sv = lambda key, d=None: float(sim_value(hip, key, d))  # noqa: E731
    build = sv("build_height_m")
    m_hdp = float(hip["weight_g"]) / 1000.0
    f_prox = sv("proximal_mass_fraction")
    m_knee = float(sim_value(knee, "mass_kg"))
    m_foot = float(sim_value(foot, "mass_kg"))
    ankle_h = float(sim_value(foot, "ankle_height_m"))
    shank_len = float(_a("shank_length_m"))
    thigh_len = L - build - shank_len - ankle_h
    if thigh_len < _a("min_thigh_tube_m"):
        raise SimulationError(f"leg length {L:.3f} m is too short for {hip['slug']} (thigh tube would be "
                              f"{thigh_len:.3f} m; at least {_a('min_thigh_tube_m')} m)")
    free = bool(sim_value(knee, "knee_free", False)) if knee_free is None else bool(knee_free)
    r = _a("tube_radius_m")
    rho = _a("tube_mass_per_length_kg_per_m")
    m_tube = rho * thigh_len + _a("tube_adapter_mass_kg")
    # proximal HDP part: a block 6 cm tall above the axis
    mp = m_hdp * f_prox
    prox = Body("hdp_proximal", mp, np.array([0.0, 0.03, 0.0]), np.diag([1.0, 0.5, 1.0]) * mp * 0.05 ** 2 / 3)
    md = m_hdp - mp
    thigh_parts = [(md, np.array([0.0, -0.02, 0.0]), np.eye(3) * md * 0.04 ** 2 / 3),
                   _rod(m_tube, thigh_len, 0.0, -thigh_len, r),
                   (m_knee, np.array([0.0, -thigh_len, 0.0]), np.diag([1.0, 0.6, 1.0]) * m_knee * 0.05 ** 2 / 2)]
    foot_com_local = np.array([0.04, -ankle_h + 0.035, 0.0])  # relative to the ankle, frame H orientation
    foot_I = np.diag([0.08 ** 2 + 0.05 ** 2, 0.26 ** 2 + 0.09 ** 2, 0.26 ** 2 + 0.05 ** 2]) * m_foot / 12
    sole = sole_points(foot)  # (n, 3): x forward of the ankle, height above the lowest point, stiffness factor
    if not free:
        ya = -thigh_len - shank_len  # ankle in H
        thigh_parts += [_rod(_a("shank_pylon_mass_kg"), shank_len, -thigh_len, ya, r),
                        (m_foot, foot_com_local + [0.0, ya, 0.0], foot_I)]
        m, c, I = _combine(thigh_parts)
        thigh = Body("thigh_shank_foot", m, c, I)
        shank = None
        ys = ya - ankle_h
        pts = np.column_stack([sole[:, 0], ys + sole[:, 1], np.zeros(len(sole))])
    else:
        m, c, I = _combine(thigh_parts)
        thigh = Body("thigh", m, c, I)
        # frame K is H turned by π about x: +y points down the shank, +x forward
        pm, _, pI = _rod(_a("shank_pylon_mass_kg"), shank_len, 0.0, -shank_len, r)
        pc = np.array([0.0, shank_len / 2, 0.0])
        fc = np.array([foot_com_local[0], shank_len + ankle_h - 0.035, 0.0])
        m2, c2, I2 = _combine([(pm, pc, pI), (m_foot, fc, foot_I)])
        shank = Body("shank_foot", m2, c2, I2)
        ys = shank_len + ankle_h
        pts = np.column_stack([sole[:, 0], ys - sole[:, 1], np.zeros(len(sole))])
    deg = np.deg2rad
    hipp = {
        "stiffness_nm_per_rad": sv("hip_stiffness_nm_per_rad"),
        "rest_angle_rad": deg(sv("hip_rest_angle_deg")),
        "damping_flexion_nms_per_rad": sv("hip_damping_flexion_nms_per_rad"),
        "damping_extension_nms_per_rad": sv("hip_damping_extension_nms_per_rad"),
        "coulomb_friction_nm": sv("hip_coulomb_friction_nm", 0.0),
        "extension_stop_rad": deg(sv("extension_stop_deg")),
        "flexion_stop_rad": deg(sv("flexion_stop_deg")),
        "stop_stiffness_nm_per_rad": sv("stop_stiffness_nm_per_rad"),
        "stop_damping_nms_per_rad": sv("stop_damping_nms_per_rad"),
        "motor_torque_limit_nm": sv("motor_torque_limit_nm"),
        "rotor_inertia_kg_m2": sv("rotor_inertia_kg_m2"),
        "active": drive == "active-motor",
        # frontal-plane (ab/adduction) compliance of the HDP and its mounting; entries stored
        # before these keys existed get the shipped defaults
        "frontal_stiffness_nm_per_rad": sv("frontal_stiffness_nm_per_rad", FRONTAL_DEFAULTS["frontal_stiffness_nm_per_rad"]),
        "frontal_damping_nms_per_rad": sv("frontal_damping_nms_per_rad", FRONTAL_DEFAULTS["frontal_damping_nms_per_rad"]),
        "frontal_range_rad": deg(sv("frontal_range_deg", FRONTAL_DEFAULTS["frontal_range_deg"])),
    }
    if hipp["active"]:
        hipp.update({
            "stance_extension_moment_nm": sv("stance_extension_moment_nm"),
            "stance_load_threshold_n": sv("stance_load_threshold_n"),
            "swing_target_rad": deg(sv("swing_target_deg")),
            "swing_stiffness_nm_per_rad": sv("swing_stiffness_nm_per_rad"),
            "swing_damping_nms_per_rad": sv("swing_damping_nms_per_rad"),
            "swing_trigger_rad": deg(sv("swing_trigger_deg", 90.0)),
        })
    motion_range = deg(float(hip["motion_range_deg"]))
    if abs((hipp["flexion_stop_rad"] - hipp["extension_stop_rad"]) - motion_range) > 1e-6:
        raise SimulationError(f"{hip['slug']}: end stops span {np.rad2deg(hipp['flexion_stop_rad'] - hipp['extension_stop_rad']):.1f}°"
                              f" but Table II's motion range is {hip['motion_range_deg']}°")
    kneep = {
        "damping_nms_per_rad": float(sim_value(knee, "flexion_damping_nms_per_rad")),
        "spring_nm_per_rad": float(sim_value(knee, "extension_spring_nm_per_rad")),
        "stop_stiffness_nm_per_rad": float(sim_value(knee, "extension_stop_stiffness_nm_per_rad")),
    }
    fc_ = {
        "n_points": len(sole),
        "stiffness_n_per_m1_5": float(sim_value(foot, "contact_stiffness_n_per_m1_5")),
        "damping_s_per_m": float(sim_value(foot, "contact_damping_s_per_m")),
        "friction_coefficient": float(sim_value(foot, "friction_coefficient")),
        "friction_coefficient_kinetic": float(sim_value(foot, "friction_coefficient_kinetic",
                                                        sim_value(foot, "friction_coefficient"))),
        "tangential_stiffness_n_per_m": float(sim_value(foot, "tangential_stiffness_n_per_m")),
        "tangential_damping_ns_per_m": float(sim_value(foot, "tangential_damping_ns_per_m")),
    }
    params = {
        "hip": {"slug": hip["slug"], "weight_g": hip["weight_g"], "motion_range_deg": hip["motion_range_deg"],
                "drive": drive, "mechanism": hip.get("mechanism"), "sim": hip.get("sim", {})},
        "knee": {"slug": knee.get("slug"), "sim": knee.get("sim", {}), "knee_free": free},
        "foot": {"slug": foot.get("slug"), "sim": foot.get("sim", {})},
        "leg": {k: dict(v) for k, v in LEG_ASSUMPTIONS.items()},
        "derived": {"leg_length_m": L, "thigh_tube_m": thigh_len, "leg_mass_kg": prox.mass_kg + thigh.mass_kg
                    + (shank.mass_kg if shank else 0.0)},
    }
    params["leg"]["leg_length_m"] = {"value": L, "source": "flange-sensor face to sole; from the trajectory's mean "
                                                          "pelvis height when it has one"}
    return ProstheticLeg(hip_slug=hip["slug"], drive=drive, build_height_m=build, leg_length_m=L,
                         thigh_length_m=thigh_len, shank_length_m=shank_len, ankle_height_m=ankle_h,
                         proximal=prox, thigh=thigh, shank=shank, knee_free=free, contact_points_m=pts,
                         contact_stiffness_scale=sole[:, 2].copy(),
                         hip=hipp, knee=kneep, foot_contact=fc_, parameters=params)
