"""One GSE test run: trajectory × prosthesis × speed × controller → streams and metrics."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

import gse
from gse.catalogue import prosthesis as catalogue_entry
from gse.control import controller_from_name
from gse.control import _law as law
from gse.errors import SimulationError
from gse.prosthesis import build_leg
from gse.recording import Recording
from gse.robot import PTSR
from gse.sim import _kernels as K
from gse.sim._assumptions import RigModel, assumptions, value
from gse.sim._plant import Plant, build_plant
from gse.sim._uncertainty import apply_to_plant_parameters, build_value, check_overrides, split_overrides
from gse.sim._trajectory import JointReference, PelvicTrajectory, joint_reference, replay


class SimulationCancelled(Exception):
    """Raised by :func:`simulate` when ``should_stop()`` returned True; nothing is returned."""


@dataclass
class StepDisturbance:
    """A test hook: a constant joint-torque disturbance (6,) N·m added to the plant from ``start_s``."""

    torque_nm: tuple
    start_s: float


@dataclass
class SimulationRun:
    metrics: dict
    recording: Recording
    reference: JointReference
    records: np.ndarray = field(repr=False)   # (n, N_REC) raw 1 kHz record (columns: gse.sim._kernels.R_*)
    kappa: np.ndarray = field(repr=False)     # final network weights (l, 6)


@dataclass
class _Loop:
    """Everything the compiled loop needs, assembled once."""

    plant: Plant
    x: np.ndarray
    ax: np.ndarray
    ref: np.ndarray
    cp: np.ndarray
    cs: np.ndarray
    kappa: np.ndarray
    centres: np.ndarray
    zscale: np.ndarray
    lws: np.ndarray
    rng: np.random.Generator
    rec: np.ndarray
    k: int = 0              # next control tick to run
    rig: Any = None         # the RigModel the plant was built with
    preload_m: float = 0.0  # the replay's preload (positive: the sole pressed into the belt at mid-stance)


def default_leg_length_m(trajectory, duration_s: float = 25.0) -> float | None:
    """The leg length (sensor face → sole) a run sizes from this trajectory: the pelvis-centre
    height at the prosthetic side's mid-stance. A study sizes one leg from its 1.0 m/s capture and
    keeps it for every speed, as the paper's tests kept one set of thigh tubes."""
    rp = replay(trajectory, duration_s, dt_s=value("control_dt_s"), smoothing_sigma_s=value("smoothing_sigma_s"),
                blend_s=value("loop_blend_s"))
    return sized_leg_length_m(float(rp.offset_mean_m[2]), rp.stance_height_m)


def sized_leg_length_m(pelvis_height_m: float, stance_height_m: float = 0.0, robot: PTSR | None = None) -> float | None:
    """The leg-sizing rule (MODELLING['leg_sizing']): the leg length (sensor face → sole) from the replayed
    pelvis centre's mean height above the belt and its rise at the prosthetic side's mid-stance; None
    for a height that is not a pelvis above the belt (outside 0.6–1.3 m). The column elevator that
    holds such a leg is :func:`gse.sim.column_height_m`'s."""
    if not 0.6 < pelvis_height_m < 1.3:
        return None
    robot = PTSR() if robot is None else robot
    return pelvis_height_m + stance_height_m - robot.sensor_thickness_m


def prepare(trajectory, prosthesis, speed_mps: float, controller, duration_s: float, seed: int,
            subject_mass_kg: float, *, knee=None, foot=None, knee_free=None, disturbance=None,
            preload_m=None, leg_length_m=None, rig="realistic", ann_parts=None, rig_overrides=None,
            reference_cache: dict | None = None, leg=None) -> tuple[_Loop, JointReference, Any]:
    """Validate the request and build plant, reference, controller arrays (no stepping).
    ``reference_cache``: a dict the caller keeps across runs of one trajectory; the joint
    reference (the robot's inverse kinematics) is reused when the plant's base and home pose match."""
    rig = RigModel.of(rig)
    if isinstance(prosthesis, str):
        prosthesis = catalogue_entry(prosthesis)
    lo, hi = value("speed_range_mps")
    if not (np.isfinite(speed_mps) and lo <= speed_mps <= hi):
        raise SimulationError(f"speed_mps = {speed_mps} is outside {lo}–{hi} m/s")
    if not (np.isfinite(subject_mass_kg) and subject_mass_kg > 0):
        raise SimulationError(f"subject_mass_kg must be positive, got {subject_mass_kg}")
    ms = prosthesis.get("max_support_kg")
    if ms is not None and subject_mass_kg > ms:
        raise SimulationError(f"subject of {subject_mass_kg} kg exceeds {prosthesis.get('name', prosthesis.get('slug'))}'s "
                              f"max support of {ms} kg (Table II)")
    if not (np.isfinite(duration_s) and duration_s > value("warmup_s") + 2.0):
        raise SimulationError(f"duration_s = {duration_s} s is too short (warm-up {value('warmup_s')} s + ≥ 2 s)")
    if isinstance(trajectory, Recording):
        trajectory = PelvicTrajectory.from_recording(trajectory)
    if not isinstance(trajectory, PelvicTrajectory):
        raise ValueError("trajectory must be a PelvicTrajectory or a Recording with a pelvis_position stream")
    trajectory.strides()  # fails at once for a trajectory without gait
    ctrl = controller_from_name(controller, ann_parts)
    overrides, rig_part_overrides = split_overrides(check_overrides(rig_overrides, rig))
    if rig_part_overrides:  # RIG_PARTS parameters: the rig model builds the plant with them
        rig = RigModel(rig.name, parts=rig.parts, overrides={**rig.overrides, **rig_part_overrides})
    knee = catalogue_entry("ottobock-3r60") if knee is None else knee
    foot = catalogue_entry("ottobock-1c10") if foot is None else foot
    robot = PTSR()
    dtp, dtc = value("physics_dt_s"), value("control_dt_s")
    rp = replay(trajectory, duration_s, dt_s=dtc, smoothing_sigma_s=value("smoothing_sigma_s"),
                blend_s=value("loop_blend_s"))
    zmean = float(rp.offset_mean_m[2])
    # the capture gives the pelvis height above the belt; a socket trajectory (gse.sim._thigh) sizes
    # the column from its prebuilt leg instead
    absolute = 0.6 < zmean < 1.3 and leg is None
    if preload_m is not None:
        preload = preload_m
    elif rig.on("placement"):
        preload = float(rig.value("preload_m"))
    else:
        preload = value("preload_m")
    bias = None
    if rig.on("force_sensor"):
        # the sensor's tare bias: constant over the run, drawn from the seed (apart from the noise stream)
        brng = np.random.default_rng([int(seed), 12])
        bias = brng.standard_normal(6) * np.repeat([float(rig.value("force_bias_sd_n")),
                                                    float(rig.value("torque_bias_sd_nm"))], 3)
    # leg length (sensor face → sole): given (one leg for every speed, as the paper's tests), or the
    # pelvis-centre height at the prosthetic side's mid-stance (MODELLING['leg_sizing'])
    if leg_length_m is not None:
        if not (np.isfinite(leg_length_m) and 0.5 < leg_length_m < 1.3):
            raise SimulationError(f"leg_length_m = {leg_length_m} m is outside 0.5–1.3 m")
        leg_len = float(leg_length_m)
    else:
        leg_len = sized_leg_length_m(zmean, rp.stance_height_m, robot) if absolute else None
    if leg is None:
        leg = build_leg(prosthesis, knee, foot, leg_length_m=leg_len, knee_free=knee_free)
    plant = build_plant(robot, leg, speed_mps=speed_mps, preload_m=preload,
                        mass_scale=build_value(overrides, "mass_scale", value("plant_mass_scale")),
                        viscous=value("robot_viscous_friction_nms_per_rad"),
                        coulomb=value("robot_coulomb_friction_nm"), physics_dt_s=dtp,
                        stance_height_m=rp.stance_height_m if absolute else 0.0,
                        noise_sd=(value("encoder_noise_rad"), value("velocity_noise_rad_s"), value("force_noise_n"),
                                  value("torque_noise_nm")),
                        flange_home_z_m=zmean - preload if absolute else None, rig=rig, sensor_bias=bias)
    apply_to_plant_parameters(plant.pp, overrides)
    key = (id(trajectory), float(duration_s), tuple(np.round(plant.base_pos_m, 12)), tuple(np.round(plant.q_home, 12)))
    hit = reference_cache.get(key) if reference_cache is not None else None
    if hit is not None and hit[0] is trajectory:  # the cache holds the trajectory, so its id is not reused
        ref = hit[1]
    else:
        ref = joint_reference(trajectory, robot, plant.base_pos_m, plant.q_home, duration_s, dt_s=dtc,
                              lead_in_s=value("lead_in_s"), lift_m=value("lift_m"), replayed=rp)
        if reference_cache is not None:
            reference_cache[key] = (trajectory, ref)
    hs = ref.heel_strikes_s
    first = hs[hs >= ref.lead_in_s]
    if len(first) < 2:
        raise SimulationError("the trajectory has no complete stride after the lead-in")
    centres, zscale, inv2b2 = ctrl.network_layout(ref, (first[0], first[1]))
    cp = ctrl.kernel_parameters(robot.torque_limit_nm, plant.payload_mass_kg, plant.payload_com_m, dtc, inv2b2)
    S = robot.flange_in_joint6() * robot.sensor_offset()
    cp[law.CP_SENS_R:law.CP_SENS_R + 9] = S.rotation.ravel()
    cp[law.CP_SENS_P:law.CP_SENS_P + 3] = S.translation
    if disturbance is not None:
        plant.pp[K.PP_DT0] = disturbance.start_s
        plant.pp[K.PP_DIST:K.PP_DIST + 6] = disturbance.torque_nm
    n = len(ref.time_s)
    nv = plant.model.nv
    x = np.zeros(2 * nv)
    x[:6] = ref.q_rad[0]
    x[nv:nv + 6] = ref.qd_rad_s[0]
    loop = _Loop(plant, x, np.zeros(K.AX_SIZE), np.ascontiguousarray(np.hstack([ref.q_rad, ref.qd_rad_s, ref.qdd_rad_s2])),
                 cp, np.zeros(law.CS_SIZE), np.zeros((centres.shape[0], 6)), np.ascontiguousarray(centres),
                 np.ascontiguousarray(zscale), law.law_workspace(centres.shape[0]), np.random.default_rng(seed),
                 np.zeros((n, K.N_REC)), rig=rig, preload_m=float(preload))
    return loop, ref, (prosthesis, ctrl, trajectory, knee, foot)


def run_loop(lp: _Loop, progress: Callable | None = None, should_stop: Callable | None = None,
             poll_every: int = 50, until: int | None = None) -> None:
    """Step the prepared loop to tick ``until`` (default: the end) in compiled chunks of
    ``poll_every`` control ticks, polling ``should_stop`` and reporting progress between them."""
    p = lp.plant
    JR, JP, INER, ARM = p.chain
    JRn, JPn, INERn, ARMn = p.nominal_chain
    n = lp.rec.shape[0] if until is None else min(until, lp.rec.shape[0])
    dtc = lp.cp[law.CP_DT]
    report = max(1, lp.rec.shape[0] // 50)
    next_report = lp.k
    while lp.k < n:
        k0 = lp.k
        if should_stop is not None and should_stop():
            raise SimulationCancelled(f"cancelled at t = {k0 * dtc:.3f} s")
        if progress is not None and k0 >= next_report:
            progress(k0 / lp.rec.shape[0], f"simulated {k0 * dtc:.1f} of {lp.rec.shape[0] * dtc:.1f} s")
            next_report = k0 + report
        k1 = min(n, k0 + poll_every)
        noise = lp.rng.standard_normal((k1 - k0, K.N_NOISE))
        bad = K.run_chunk(k0, k1, lp.x, lp.ax, JR, JP, INER, ARM, JRn, JPn, INERn, ARMn, p.pp, p.CPTS, lp.ref,
                          lp.cp, lp.cs, lp.kappa, lp.centres, lp.zscale, noise, lp.lws, lp.rec)
        lp.k = k1
        if bad >= 0:
            raise SimulationError(f"the simulation became unstable at t = {bad * dtc:.3f} s")


def simulate(trajectory, prosthesis, speed_mps: float, controller, duration_s: float, seed: int,
             subject_mass_kg: float, reference=None, progress: Callable | None = None,
             should_stop: Callable | None = None, *, knee=None, foot=None, knee_free: bool | None = None,
             disturbance: StepDisturbance | None = None, preload_m: float | None = None,
             leg_length_m: float | None = None, rig="realistic", ann_parts=None,
             rig_overrides: dict[str, float] | None = None, reference_cache: dict | None = None) -> SimulationRun:
    """Simulate one GSE test run and evaluate it.

    ``trajectory``: PelvicTrajectory (or a Recording with pelvis streams); ``prosthesis``: a
    catalogue dict (or slug); ``controller``: 'position' | 'ann' | a controller description;
    ``reference``: the able-bodied reference for SI (a ReferenceGait, a Recording, or None → the
    SI list is empty). ``progress(fraction, message)`` is called every 2 %; ``should_stop()`` is
    polled every 50 ms of simulated time and True raises :class:`SimulationCancelled`.
    Deterministic for a seed (sensor noise is drawn from it). ``leg_length_m`` (sensor face to
    sole) fixes the leg, as the paper's tests did across speeds; by default it is sized from the
    capture (gse.sim._assumptions.MODELLING['leg_sizing']). ``preload_m`` lowers the robot's
    replay of the pelvis height (negative: the sole clears the belt at mid-stance).
    ``rig``: 'realistic' (default: drive compliance, loop latency, sensor noise/bias/filter, encoder
    quantisation, the leg's and the treadmill's compliance, belt speed regulation — every value in
    gse.sim._assumptions.RIG_PARTS with its source), 'ideal' (the rig without those parts), or a
    :class:`gse.sim._assumptions.RigModel` (a selection of parts, parameter overrides).
    ``ann_parts``: the ANN's parts switched on (subset of gse.control.ANN_PARTS; default all).
    ``rig_overrides``: {name: value} of gse.sim.uncertain_parameters(rig), within their ranges (a
    RIG_PARTS parameter becomes an override of the run's RigModel).
    ``reference_cache``: for batches of runs of one trajectory (see :func:`prepare`).
    """
    from gse.sim._metrics import evaluate

    if (prosthesis if isinstance(prosthesis, dict) else catalogue_entry(prosthesis)).get("component") in (
            "knee", "knee-ankle", "foot"):
        from gse.sim._thigh import simulate_socket
        return simulate_socket(trajectory, prosthesis, speed_mps, duration_s, seed, subject_mass_kg,
                               reference=reference, progress=progress, should_stop=should_stop, foot=foot,
                               preload_m=preload_m, rig=rig, controller=controller)
    wall0 = time.perf_counter()
    lp, ref, (prosthesis, ctrl, trajectory, knee, foot) = prepare(
        trajectory, prosthesis, speed_mps, controller, duration_s, seed, subject_mass_kg, knee=knee, foot=foot,
        knee_free=knee_free, disturbance=disturbance, preload_m=preload_m, leg_length_m=leg_length_m, rig=rig,
        ann_parts=ann_parts, rig_overrides=rig_overrides, reference_cache=reference_cache)
    run_loop(lp, progress, should_stop)
    wall = time.perf_counter() - wall0
    if progress is not None:
        progress(1.0, "evaluating")
    metrics, recording = evaluate(lp, ref, prosthesis=prosthesis, controller=ctrl, speed_mps=speed_mps,
                                  seed=seed, subject_mass_kg=subject_mass_kg, reference=reference,
                                  wall_time_s=wall, assumptions=assumptions(prosthesis))
    metrics["grf"]["preload_m"] = lp.preload_m
    metrics["rig"] = lp.rig.name
    metrics["rig_parts"] = list(lp.rig.parts)
    metrics["assumption_details"] = metrics["assumptions"]
    metrics["assumptions"] = lp.rig.assumptions()
    metrics["code_version"] = gse.code_version()
    if ctrl.name == "ann":
        metrics["ann_parts"] = ctrl.parts
    if rig_overrides:
        metrics["rig_overrides"] = check_overrides(rig_overrides, lp.rig)
    return SimulationRun(metrics, recording, ref, lp.rec, lp.kappa.copy())


def static_belt_load(trajectory, prosthesis, subject_mass_kg: float, *, rig="realistic", leg_length_m=None,
                     preload_m=None, hold_s: float = 2.0, seed: int = 0) -> dict:
    """The leg's static load on the (stopped) belt at the mid-stance pose, preload included: the robot
    moves from the lifted rest pose to the capture's highest pelvis pose (mid-stance, where the leg is
    sized) in 1 s, holds it ``hold_s`` s under position control, and the vertical GRF of the last
    0.5 s is read. The done-when bound of issue 12 is 3 × this load."""
    dur = value("warmup_s") + 4.0
    lp, ref, _ = prepare(trajectory, prosthesis, 0.1, "position", dur, seed, subject_mass_kg, rig=rig,
                         leg_length_m=leg_length_m, preload_m=preload_m)
    dtc = lp.cp[law.CP_DT]
    t = ref.time_s
    first = ref.heel_strikes_s[ref.heel_strikes_s >= ref.lead_in_s]
    win = (t >= first[0]) & (t < first[1])
    k = int(np.nonzero(win)[0][np.argmax(ref.flange_pos_m[win, 2])])
    n = int(round((1.0 + hold_s) / dtc))
    q0, qk = ref.q_rad[0], ref.q_rad[k]
    s = np.clip(np.arange(n) * dtc / 1.0, 0.0, 1.0)
    s = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)  # quintic blend, zero velocity and acceleration at both ends
    q = q0 + np.outer(s, qk - q0)
    qd = np.gradient(q, dtc, axis=0)
    qdd = np.gradient(qd, dtc, axis=0)
    lp.ref[:n] = np.hstack([q, qd, qdd])
    lp.plant.pp[K.PP_SPEED] = 0.0
    run_loop(lp, until=n)
    last = slice(n - int(round(0.5 / dtc)), n)
    fz = lp.rec[last, K.R_GRF + 2]
    return {"static_load_n": float(fz.mean()), "leg_weight_n": float(lp.plant.leg.mass_kg * K.G),
            "preload_m": lp.preload_m, "mid_stance_time_s": float(t[k])}
