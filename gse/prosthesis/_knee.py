"""Legs that hang from a socket: a knee prosthesis (3R60 class) with its foot, the OSL knee–ankle,
and a foot alone (1C10 class). The robot replays the residual thigh (or, for a foot alone, the
shank; gse.sim._thigh), so the flange carries the socket and the leg's first joint sits just below
the sensor.

Frames as in :mod:`gse.prosthesis._leg`: frame H at the first joint's axis (x forward, y up, z to the
right), frame K at the second joint's axis (x forward, y down, z to the left). A knee in frame H
flexes for negative plant angles (foot backward), an ankle in frame K dorsiflexes for negative
plant angles (toes up), an ankle in frame H dorsiflexes for positive ones: ``joint_roles`` carries
these signs.
"""

from __future__ import annotations

import numpy as np

from gse.errors import SimulationError
from gse.prosthesis._leg import Body, ProstheticLeg, _combine, _rod, sim_value, sole_points, LEG_ASSUMPTIONS

SOCKET_COMPONENTS = ("knee", "knee-ankle", "foot")


def _foot_body(foot: dict, down: float):
    """Foot mass, com and inertia about the ankle; ``down`` = +1 in frame K (y down), −1 in frame H."""
    m = float(sim_value(foot, "mass_kg"))
    ah = float(sim_value(foot, "ankle_height_m"))
    com = np.array([0.04, down * (ah - 0.035), 0.0])
    I = np.diag([0.08 ** 2 + 0.05 ** 2, 0.26 ** 2 + 0.09 ** 2, 0.26 ** 2 + 0.05 ** 2]) * m / 12
    return m, com, I


def _joint(k, rest, b_pos, b_neg, lo, hi, stop_k, coulomb=0.0, limit=0.0, inertia=0.0):
    """First-joint (hip-slot) parameters in plant coordinates, in the keys gse.sim._plant reads."""
    return {"stiffness_nm_per_rad": k, "rest_angle_rad": rest, "damping_flexion_nms_per_rad": b_pos,
            "damping_extension_nms_per_rad": b_neg, "coulomb_friction_nm": coulomb, "extension_stop_rad": lo,
            "flexion_stop_rad": hi, "stop_stiffness_nm_per_rad": stop_k, "stop_damping_nms_per_rad": 5.0,
            "motor_torque_limit_nm": limit, "rotor_inertia_kg_m2": inertia, "active": False,
            "frontal_stiffness_nm_per_rad": 0.0, "frontal_damping_nms_per_rad": 0.0, "frontal_range_rad": 0.0}


def build_socket_leg(entry: dict, foot: dict, *, shank_length_m: float | None = None) -> ProstheticLeg:
    """The leg of a ``knee``/``knee-ankle``/``foot`` catalogue entry. ``shank_length_m``: knee axis to
    ankle axis (sized from the capture by gse.sim._thigh; LEG_ASSUMPTIONS' shank length otherwise)."""
    comp = entry.get("component")
    if comp not in SOCKET_COMPONENTS:
        raise SimulationError(f"{entry.get('slug')!r} is not a knee, knee-ankle or foot prosthesis")
    deg = np.deg2rad
    sv = lambda e, key, d=None: float(sim_value(e, key, d))  # noqa: E731
    if comp == "foot":
        foot = entry
    if foot is None or foot.get("component") != "foot":
        raise SimulationError("a knee prosthesis needs a foot entry (component 'foot')")
    ah = sv(foot, "ankle_height_m")
    sole = sole_points(foot)
    kf = sv(foot, "ankle_stiffness_nm_per_rad")
    bf = sv(foot, "ankle_damping_nms_per_rad")
    pf_lim, df_lim = deg(sv(foot, "ankle_plantarflexion_limit_deg")), deg(sv(foot, "ankle_dorsiflexion_limit_deg"))
    r = LEG_ASSUMPTIONS["tube_radius_m"]["value"]
    pylon_m = LEG_ASSUMPTIONS["shank_pylon_mass_kg"]["value"]
    if comp == "foot":
        shank_len = float(shank_length_m if shank_length_m is not None else LEG_ASSUMPTIONS["shank_length_m"]["value"] + 0.1)
        build = sv(foot, "locked_knee_build_height_m") + shank_len
        pm, pc, pI = _rod(pylon_m, build, build, 0.0, r)
        prox = Body("pylon", pm, pc, pI)
        m, c, I = _foot_body(foot, -1.0)
        thigh = Body("foot", m, c, I)
        pts = np.column_stack([sole[:, 0], -ah + sole[:, 1], np.zeros(len(sole))])
        # ankle in frame H: dorsiflexion = +q
        hip = _joint(kf, 0.0, bf, bf, -pf_lim, df_lim, 800.0)
        kneep = {"damping_nms_per_rad": 0.0, "spring_nm_per_rad": 0.0, "stop_stiffness_nm_per_rad": 0.0}
        shank, free, roles = None, False, (("ankle", 1.0),)
        leg_len = build + ah
    else:
        shank_len = float(shank_length_m if shank_length_m is not None else LEG_ASSUMPTIONS["shank_length_m"]["value"] + 0.1)
        if not 0.2 < shank_len < 0.6:
            raise SimulationError(f"knee-to-ankle length {shank_len:.3f} m is outside 0.2–0.6 m")
        build = sv(entry, "proximal_build_height_m")
        if comp == "knee":
            mk = sv(entry, "mass_kg")
            prox = Body("knee_upper", 0.5 * mk, np.array([0.0, 0.02, 0.0]), np.eye(3) * 0.5 * mk * 0.04 ** 2 / 3)
            parts = [(0.5 * mk, np.array([0.0, -0.04, 0.0]), np.eye(3) * 0.5 * mk * 0.04 ** 2 / 3),
                     _rod(pylon_m, shank_len, 0.0, -shank_len, r)]
            knee_lim = deg(sv(entry, "max_flexion_deg"))
            # knee in frame H (flexion = −q); the swing values, the controller switches stance/swing
            hip = _joint(sv(entry, "extension_spring_nm_per_rad"), 0.0, sv(entry, "swing_extension_damping_nms_per_rad"),
                         sv(entry, "swing_flexion_damping_nms_per_rad"), -knee_lim, 0.0,
                         sv(entry, "extension_stop_stiffness_nm_per_rad"), sv(entry, "coulomb_friction_nm"))
            kneep = {"damping_nms_per_rad": bf, "spring_nm_per_rad": kf, "stop_stiffness_nm_per_rad": 800.0,
                     "lo_rad": -df_lim, "hi_rad": pf_lim, "limit_nm": 0.0, "inertia_kg_m2": 0.0}
            m, c, I = _foot_body(foot, 1.0)
        else:  # the OSL: two motors, impedance set by its controller
            prox = Body("osl_knee_housing", sv(entry, "knee_housing_mass_kg"), np.array([0.0, 0.02, 0.0]),
                        np.eye(3) * sv(entry, "knee_housing_mass_kg") * 0.05 ** 2 / 3)
            ms = sv(entry, "shank_mass_kg")
            parts = [(ms, np.array([0.0, -0.15, 0.0]), np.diag([ms * shank_len ** 2 / 12, 2e-3, ms * shank_len ** 2 / 12]))]
            knee_lim = deg(sv(entry, "max_flexion_deg"))
            alim = deg(sv(entry, "ankle_limit_deg"))
            bt = sv(entry, "knee_transmission_damping_nms_per_rad")
            hip = _joint(0.0, 0.0, bt, bt, -knee_lim, 0.0, sv(entry, "stop_stiffness_nm_per_rad"),
                         limit=sv(entry, "knee_torque_limit_nm"), inertia=sv(entry, "knee_reflected_inertia_kg_m2"))
            kneep = {"damping_nms_per_rad": sv(entry, "ankle_transmission_damping_nms_per_rad"), "spring_nm_per_rad": 0.0,
                     "stop_stiffness_nm_per_rad": sv(entry, "stop_stiffness_nm_per_rad"), "lo_rad": -alim, "hi_rad": alim,
                     "limit_nm": sv(entry, "ankle_torque_limit_nm"),
                     "inertia_kg_m2": sv(entry, "ankle_reflected_inertia_kg_m2")}
            mf = sv(entry, "foot_mass_kg")
            _, c, I = _foot_body(foot, 1.0)
            m, I = mf, I * mf / sv(foot, "mass_kg")
        mm, cc, II = _combine(parts)
        thigh = Body("shank", mm, cc, II)
        shank = Body("foot", m, c, I)
        pts = np.column_stack([sole[:, 0], ah - sole[:, 1], np.zeros(len(sole))])
        free, roles = True, (("knee", -1.0), ("ankle", -1.0))
        leg_len = build + shank_len + ah
    fc = {
        "n_points": len(sole),
        "stiffness_n_per_m1_5": sv(foot, "contact_stiffness_n_per_m1_5"),
        "damping_s_per_m": sv(foot, "contact_damping_s_per_m"),
        "friction_coefficient": sv(foot, "friction_coefficient"),
        "friction_coefficient_kinetic": sv(foot, "friction_coefficient_kinetic", sv(foot, "friction_coefficient")),
        "tangential_stiffness_n_per_m": sv(foot, "tangential_stiffness_n_per_m"),
        "tangential_damping_ns_per_m": sv(foot, "tangential_damping_ns_per_m"),
    }
    params = {"prosthesis": {"slug": entry.get("slug"), "component": comp, "sim": entry.get("sim", {})},
              "foot": {"slug": foot.get("slug"), "sim": foot.get("sim", {})},
              "derived": {"layout": comp, "knee_to_ankle_m": shank_len, "build_height_m": build,
                          "leg_length_m": leg_len}}
    return ProstheticLeg(hip_slug=entry.get("slug"), drive=entry.get("drive"), build_height_m=build,
                         leg_length_m=leg_len, thigh_length_m=shank_len if free else 0.0, shank_length_m=0.0,
                         ankle_height_m=ah, proximal=prox, thigh=thigh, shank=shank, knee_free=free,
                         contact_points_m=pts, contact_stiffness_scale=sole[:, 2], hip=hip, knee=kneep,
                         foot_contact=fc, parameters=params, layout=comp, joint_roles=roles)
