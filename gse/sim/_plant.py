"""The plant (PTSR + hanging leg, one pinocchio model) and the controller's nominal model, with
the flat arrays the compiled loop runs on (:mod:`gse.robot._dynamics`, :mod:`gse.sim._kernels`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from gse.errors import SimulationError
from gse.prosthesis import ProstheticLeg, knee_placement
from gse.robot import PTSR
from gse.robot import _dynamics as _dyn
from gse.sim import _kernels as K


def hip_placement_in_joint6(robot: PTSR, leg: ProstheticLeg) -> pin.SE3:
    """Frame H (hip axis) in joint 6's frame: below the sensor face by the build height; z = flange y."""
    c, s = np.cos(-np.pi / 2), np.sin(-np.pi / 2)
    Rx = np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])
    return robot.flange_in_joint6() * pin.SE3(Rx, np.array([0.0, 0.0, robot.sensor_thickness_m + leg.build_height_m]))


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@dataclass
class Plant:
    robot: PTSR
    leg: ProstheticLeg
    model: pin.Model        # plant: 6 robot joints + frontal compliance + hip (+ knee)
    nominal: pin.Model      # controller's model: 6 joints, leg as rigid payload
    base_pos_m: np.ndarray  # D-H base in the world (lab; belt surface z = 0)
    q_home: np.ndarray
    chain: tuple            # (JR, JP, INER, ARM) of the plant
    nominal_chain: tuple    # (JR, JP, INER, ARM) of the nominal model
    CPTS: np.ndarray        # (n, 4) sole points in the last body's frame, and their stiffness factor
    pp: np.ndarray
    payload_mass_kg: float
    payload_com_m: np.ndarray  # in joint-6 frame
    column_height_m: float
    joint_index: dict       # plant joint roles → velocity index ("frontal" may be absent)


def column_height_m(robot: PTSR, leg_length_m: float, *, preload_m: float, stance_height_m: float = 0.0,
                    flange_home_z_m: float | None = None) -> float:
    """The column elevator's height for a leg of ``leg_length_m`` (sensor face → sole): the flange's home
    pose at ``flange_home_z_m`` above the belt when given (the replayed pelvis at its mean height, less
    the preload), else where the straight leg's sole reaches the belt when the flange is
    ``stance_height_m`` above home, less ``preload_m``."""
    if flange_home_z_m is not None:
        z_flange = flange_home_z_m
    else:
        z_flange = robot.sensor_thickness_m + leg_length_m - stance_height_m - preload_m
    return z_flange - robot.home_height_m


def build_plant(robot: PTSR, leg: ProstheticLeg, *, speed_mps: float, preload_m: float, mass_scale: float,
                viscous, coulomb, physics_dt_s: float, stance_height_m: float = 0.0,
                noise_sd=(0.0, 0.0, 0.0, 0.0), flange_home_z_m: float | None = None, rig=None,
                sensor_bias=None) -> Plant:
    """The plant for ``leg`` hanging from ``robot``. The column elevator puts the flange's home
    pose at ``flange_home_z_m`` above the belt (the replayed pelvis at its mean height, less
    ``preload_m``); without it, so that the straight leg's sole reaches the belt surface (z = 0)
    when the flange is ``stance_height_m`` above home, less ``preload_m``."""
    q_home = robot.home_configuration()
    column = column_height_m(robot, leg.leg_length_m, preload_m=preload_m, stance_height_m=stance_height_m,
                             flange_home_z_m=flange_home_z_m)
    lo, hi = robot.column_range_m
    if not lo <= column <= hi:
        raise SimulationError(f"column elevator height {column:.3f} m for a {leg.leg_length_m:.3f} m leg is outside "
                              f"its stroke {lo}–{hi} m")
    base = np.array([-robot.home_reach_m, 0.0, column])
    M6H = hip_placement_in_joint6(robot, leg)
    model = robot.build_model(pin.SE3(np.eye(3), base), mass_scale=mass_scale)
    model.appendBodyToJoint(6, M6H.act(leg.proximal.pin_inertia()), pin.SE3.Identity())
    roles = {f"joint_{i + 1}": i for i in range(6)}
    parent, parent_to_H = 6, M6H
    if leg.hip["frontal_stiffness_nm_per_rad"] > 0:
        # frontal-plane compliance: an RZ joint whose axis is frame H's x (forward), at the hip axis
        fr = model.addJoint(6, pin.JointModelRZ(), M6H * pin.SE3(_ry(np.pi / 2), np.zeros(3)), "hdp_frontal")
        model.appendBodyToJoint(fr, pin.Inertia.Zero(), pin.SE3.Identity())
        roles["frontal"] = fr - 1
        parent, parent_to_H = fr, pin.SE3(_ry(-np.pi / 2), np.zeros(3))
    hip = model.addJoint(parent, pin.JointModelRZ(), parent_to_H, "hdp_hip")
    model.appendBodyToJoint(hip, leg.thigh.pin_inertia(), pin.SE3.Identity())
    model.armature[hip - 1] = leg.hip["rotor_inertia_kg_m2"]
    roles["hip"] = hip - 1
    last = hip
    if leg.knee_free:
        knee = model.addJoint(hip, pin.JointModelRZ(), knee_placement(leg), "knee")
        model.appendBodyToJoint(knee, leg.shank.pin_inertia(), pin.SE3.Identity())
        roles["knee"] = knee - 1
        last = knee
    for i, pt in enumerate(leg.contact_points_m):
        model.addFrame(pin.Frame(f"sole_{i}", last, 0, pin.SE3(np.eye(3), pt), pin.FrameType.OP_FRAME))
    if rig.on("drive_compliance"):
        model.armature[:6] = 0.0  # the reflected rotor inertia is on the motor side of the elastic drive
    nominal = robot.build_model(pin.SE3(np.eye(3), base), mass_scale=1.0)
    payload = M6H.act(leg.rigid_payload())
    nominal.appendBodyToJoint(6, payload, pin.SE3.Identity())
    if len(leg.contact_points_m) > K.NC_MAX:
        raise SimulationError(f"at most {K.NC_MAX} sole points, got {len(leg.contact_points_m)}")
    pp = np.zeros(K.PP_SIZE)
    pp[K.PP_DT] = physics_dt_s
    pp[K.PP_SPEED] = speed_mps
    pp[K.PP_NV] = model.nv
    pp[K.PP_ABD] = roles.get("frontal", -1)
    pp[K.PP_HIP] = hip - 1
    pp[K.PP_KNEE] = (last - 1) if leg.knee_free else -1
    pp[K.PP_LAST] = last - 1
    pp[K.PP_NC] = len(leg.contact_points_m)
    fc = leg.foot_contact
    pp[K.PP_CK] = fc["stiffness_n_per_m1_5"]; pp[K.PP_CALPHA] = fc["damping_s_per_m"]
    pp[K.PP_MU] = fc["friction_coefficient"]; pp[K.PP_KT] = fc["tangential_stiffness_n_per_m"]
    pp[K.PP_MUK] = fc["friction_coefficient_kinetic"]
    pp[K.PP_CT] = fc["tangential_damping_ns_per_m"]
    h = leg.hip
    pp[K.PP_HK] = h["stiffness_nm_per_rad"]; pp[K.PP_HREST] = h["rest_angle_rad"]
    pp[K.PP_HBF] = h["damping_flexion_nms_per_rad"]; pp[K.PP_HBE] = h["damping_extension_nms_per_rad"]
    pp[K.PP_HCF] = h["coulomb_friction_nm"]
    pp[K.PP_HEXT] = h["extension_stop_rad"]; pp[K.PP_HFLX] = h["flexion_stop_rad"]
    pp[K.PP_HKS] = h["stop_stiffness_nm_per_rad"]; pp[K.PP_HBS] = h["stop_damping_nms_per_rad"]
    pp[K.PP_MLIM] = h["motor_torque_limit_nm"]; pp[K.PP_ACTIVE] = float(h["active"])
    if h["active"]:
        pp[K.PP_STM] = h["stance_extension_moment_nm"]; pp[K.PP_THR] = h["stance_load_threshold_n"]
        pp[K.PP_SWT] = h["swing_target_rad"]; pp[K.PP_SWK] = h["swing_stiffness_nm_per_rad"]
        pp[K.PP_SWB] = h["swing_damping_nms_per_rad"]
        pp[K.PP_SWTRIG] = h["swing_trigger_rad"]
    pp[K.PP_AK] = h["frontal_stiffness_nm_per_rad"]; pp[K.PP_AB] = h["frontal_damping_nms_per_rad"]
    pp[K.PP_ASTOP] = h["frontal_range_rad"]
    kn = leg.knee
    pp[K.PP_KB] = kn["damping_nms_per_rad"]; pp[K.PP_KK] = kn["spring_nm_per_rad"]; pp[K.PP_KKS] = kn["stop_stiffness_nm_per_rad"]
    pp[K.PP_RB:K.PP_RB + 6] = viscous
    pp[K.PP_RC:K.PP_RC + 6] = coulomb
    pp[K.PP_DT0] = np.inf
    pp[K.PP_RHOME:K.PP_RHOME + 9] = robot.flange_pose(q_home)[:3, :3].ravel()
    S = robot.flange_in_joint6() * robot.sensor_offset()
    pp[K.PP_SENS_R:K.PP_SENS_R + 9] = S.rotation.ravel()
    pp[K.PP_SENS_P:K.PP_SENS_P + 3] = S.translation
    F = robot.flange_in_joint6()
    pp[K.PP_FL_R:K.PP_FL_R + 9] = F.rotation.ravel()
    pp[K.PP_FL_P:K.PP_FL_P + 3] = F.translation
    prox = M6H.act(leg.proximal.pin_inertia())
    pp[K.PP_PROX] = prox.mass
    pp[K.PP_PROX + 1:K.PP_PROX + 4] = prox.lever
    pp[K.PP_PROX + 4:K.PP_PROX + 13] = prox.inertia.ravel()
    pp[K.PP_NSD:K.PP_NSD + 4] = noise_sd
    rig_pp(pp, rig, robot, leg, sensor_bias)
    return Plant(robot, leg, model, nominal, base, q_home, _dyn.chain_arrays(model), _dyn.chain_arrays(nominal),
                 np.ascontiguousarray(np.column_stack([leg.contact_points_m, leg.contact_stiffness_scale]), dtype=float),
                 pp, float(payload.mass),
                 payload.lever.copy(), float(column), roles)


def leg_axial_stiffness_n_per_m(rig, leg: ProstheticLeg) -> float:
    """Series axial stiffness of the locked leg's load path: thigh tube and pylon (E·A/L), four
    pyramid adapters and the locked knee's structure (RIG_PARTS['leg_structure'])."""
    ea = float(rig.value("tube_axial_stiffness_n"))
    compliance = (leg.thigh_length_m + leg.shank_length_m) / ea + 4.0 / float(rig.value("adapter_stiffness_n_per_m")) \
        + 1.0 / float(rig.value("locked_knee_stiffness_n_per_m"))
    return 1.0 / compliance


def rig_pp(pp: np.ndarray, rig, robot: PTSR, leg: ProstheticLeg, sensor_bias=None) -> None:
    """Write the rig's parts into the plant parameters (zeros: the ideal rig)."""
    dtc = 2.0 * pp[K.PP_DT]
    n = len(leg.contact_points_m)
    heel = float(np.min(leg.contact_points_m[:, 0])); toe = float(np.max(leg.contact_points_m[:, 0]))
    pp[K.PP_PAREA] = (toe - heel) / max(n - 1, 1) * float(rig.value("foot_width_m"))
    if rig.on("drive_compliance"):
        kd = np.asarray(rig.value("drive_stiffness_nm_per_rad"), float)
        jm = np.asarray(robot.armature_kg_m2, float)
        pp[K.PP_DRIVE] = 1.0
        pp[K.PP_DK:K.PP_DK + 6] = kd
        pp[K.PP_DD:K.PP_DD + 6] = 2.0 * float(rig.value("drive_damping_ratio")) * np.sqrt(kd * jm)
        pp[K.PP_JM:K.PP_JM + 6] = jm
    if rig.on("control_loop"):
        steps = int(round(float(rig.value("control_latency_ms")) * 1e-3 / pp[K.PP_DT]))  # in physics steps
        lat, half = divmod(steps, 2)
        if not 0 <= lat < K.NBUF:
            raise SimulationError(f"control latency of {lat} control periods is outside 0–{K.NBUF - 1}")
        pp[K.PP_LAT] = lat
        pp[K.PP_LATH] = float(half)
    if rig.on("encoders"):
        pp[K.PP_QRES] = 2.0 * np.pi / (2.0 ** float(rig.value("encoder_bits")) * float(rig.value("gear_ratio")))
        pp[K.PP_NSD] = 0.0  # quantisation replaces the ideal rig's Gaussian encoder noise
    if rig.on("force_sensor"):
        pp[K.PP_NSD + 2] = float(rig.value("force_noise_n"))
        pp[K.PP_NSD + 3] = float(rig.value("torque_noise_nm"))
        pp[K.PP_FLT] = 1.0 - np.exp(-2.0 * np.pi * float(rig.value("sensor_filter_hz")) * dtc)
        if sensor_bias is not None:
            pp[K.PP_BIAS:K.PP_BIAS + 6] = sensor_bias
    k_support, m_support, zeta = 0.0, 0.0, 0.0
    if rig.on("treadmill"):
        k_support = float(rig.value("deck_stiffness_n_per_m"))
        m_support = float(rig.value("deck_mass_kg"))
        zeta = float(rig.value("deck_damping_ratio"))
        pp[K.PP_BELT_M] = float(rig.value("belt_inertia_kg"))
        pp[K.PP_BELT_TAU] = float(rig.value("belt_regulation_s"))
    if rig.on("leg_structure"):
        kl = leg_axial_stiffness_n_per_m(rig, leg)
        k_support = kl if k_support == 0.0 else 1.0 / (1.0 / k_support + 1.0 / kl)
        if m_support == 0.0:
            m_support, zeta = 0.5, 0.1  # the foot's own mass on the leg's axial spring
    if k_support > 0.0:
        pp[K.PP_DECK] = 1.0
        pp[K.PP_DECK_K] = k_support
        pp[K.PP_DECK_M] = m_support
        pp[K.PP_DECK_C] = 2.0 * zeta * np.sqrt(k_support * m_support)
