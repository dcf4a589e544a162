"""Simulated bypass test (paper sections II-C, II-D-3, II-E): the two networks drive eq.-1
impedance control of a knee–ankle leg whose thigh follows a benchmark thigh trajectory.

The leg (sagittal plane, x forward, z up) is a pinocchio chain
``hip height (prismatic z) → thigh (revolute, flexion +) → knee (flexion +) → ankle (dorsiflexion +)``.
The thigh angle is prescribed (the benchmark's hip flexion with its amplitude about the mean scaled
by the step factor; pelvis taken upright). Heel and toe touch the ground through a penalty contact
(linear spring–damper, normal force ≥ 0); the ground is frictionless apart from light viscous drag
toward the belt's speed (a stiff Coulomb law needs an implicit contact solver).

The tester. The hip height is free. The tester carries the leg's weight (feed-forward) and leans on
it with the benchmark's vertical load, W·F_z(t). In swing they also hold the hip on the benchmark
leg's path with a PD grip; under load the grip gives way in proportion to F_z (none left at one
body weight, ``stance_hold_fraction``), because a person standing on the leg sits on it rather than
holding their hip at a fixed height. The path is the hip height at which the benchmark leg, in its
own posture (the knee as eq. 2–3 straighten it), carries the benchmark's load on the contact springs,
sinking into them as much as that load needs; through swing it is bridged between stances.

The actuators. Knee and ankle torques come from eq. 1 with the latest command, integrated implicitly
in the joint stiffness and damping at a 0.5 ms physics step. Each joint also carries what a geared
motor adds behind it: the rotor's inertia reflected through the transmission (armature) and the
viscous losses of belts and bearings (values and assumptions in :class:`OSLLeg`).

Timing as on the OSL: sensors are read every 5 ms (thigh angle, vertical load, knee, ankle), the
networks start every 15 ms and their result is ready 7 ms later (the paper's execution time), the
leg receives the latest ready parameters every 25 ms.

RMSD (Table II): median gait-cycle trajectories of the simulated thigh, knee and ankle against the
benchmark trial's thigh (hip flexion) and its equilibrium angles (the converted knee, and the
negated converted ankle, as the paper's Fig. 6 plots them) at the same instant, both cut into
cycles at the benchmark's right heel strikes (the simulated thigh is time-locked to them).
``rmsd_vs_equilibrium_deg`` compares knee and ankle with the networks' targets instead, the same
converted angles 100 ms later: eq. 1 pulls the leg toward an angle that lies that far ahead, so a leg
that follows its command leads the benchmark by about the horizon.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d

import gse
from gse.errors import ModelError, SimulationError
from gse.osl.conversion import GRAVITY, PAPER_BYPASS_RMSD_DEG, RATE_HZ, heel_strikes_from_load, osl_signals
from gse.osl.evaluation import gait_cycles
from gse.osl.streaming import StreamingPredictor
from gse.osl.training import Cancelled, EquilibriumModel, ImpedanceModel
from gse.recording import GaitEvent, Recording, Stream

STEP_FACTORS = {"self": 1.0, "long": 1.2, "short": 0.8}
# Table II of the paper: RMSD [deg] against the benchmark for bypass subjects AB1, AB2, AB3
PAPER_RMSD_DEG = PAPER_BYPASS_RMSD_DEG
SENSOR_PERIOD_S = 0.005
IMPEDANCE_PERIOD_S = 0.015
COMMAND_PERIOD_S = 0.025
PHYSICS_DT_S = 0.0005
INFERENCE_LATENCY_S = 0.007  # section II-D-2: "the overall execution time for the two DNNs is about 7 ms"


@dataclass(frozen=True)
class OSLLeg:
    """An OSL-like knee–ankle leg on a bypass adapter. Masses sum to the paper's ~4 kg OSL
    (section II-B) plus the adapter; the split between knee, shank and foot, the lengths and the
    contact points are assumptions of this model (uniform-rod / box inertias)."""

    thigh_length_m: float = 0.42         # hip to knee axis
    adapter_mass_kg: float = 1.5         # bypass adapter and socket on the tester's thigh
    knee_housing_mass_kg: float = 1.0    # knee actuator part rigid with the thigh
    shank_mass_kg: float = 2.2           # knee output, pylon and ankle actuator
    shank_length_m: float = 0.40         # knee to ankle axis
    shank_com_m: float = 0.15            # below the knee
    foot_mass_kg: float = 0.8            # ankle output, carbon foot and shoe
    ankle_height_m: float = 0.07         # ankle axis above the sole
    heel_x_m: float = -0.06              # contact points relative to the ankle axis
    toe_x_m: float = 0.17
    tester_mass_kg: float = 5.0          # part of the tester that moves with the hip height
    contact_stiffness_n_per_m: float = 1.0e5
    contact_damping_ns_per_m: float = 1.0e3
    belt_drag_ns_per_m: float = 30.0
    hold_stiffness_n_per_m: float = 2.0e4   # tester's grip on the hip height (in swing)
    hold_damping_ns_per_m: float = 1.5e3
    stance_hold_fraction: float = 0.0       # grip left under a full body weight of benchmark load
    knee_stop_nm_per_rad: float = 800.0     # end stops: knee at full extension, ankle at ±30°
    ankle_stop_nm_per_rad: float = 800.0
    stop_damping_nms_per_rad: float = 5.0
    ankle_limit_deg: float = 30.0
    # the actuators seen from the joints (assumed): rotor inertia ≈ 5e-5 kg·m² times the squared
    # transmission ratio (knee ≈ 49:1, ankle ≈ 58:1), and viscous losses of belts and bearings
    knee_reflected_inertia_kgm2: float = 0.12
    ankle_reflected_inertia_kgm2: float = 0.17
    knee_transmission_damping_nms_per_rad: float = 1.0
    ankle_transmission_damping_nms_per_rad: float = 1.0

    @property
    def total_mass_kg(self) -> float:
        return (self.adapter_mass_kg + self.knee_housing_mass_kg + self.shank_mass_kg + self.foot_mass_kg
                + self.tester_mass_kg)


def leg_model(leg: OSLLeg = OSLLeg()) -> pin.Model:
    """The pinocchio model; q = (hip height, thigh flexion, knee flexion, ankle dorsiflexion)."""
    model = pin.Model()
    model.gravity.linear = np.array([0.0, 0.0, -GRAVITY])
    hip = model.addJoint(0, pin.JointModelPZ(), pin.SE3.Identity(), "hip_height")
    model.appendBodyToJoint(hip, pin.Inertia.FromSphere(leg.tester_mass_kg, 0.1), pin.SE3.Identity())
    thigh = model.addJoint(hip, pin.JointModelRevoluteUnaligned(np.array([0.0, -1.0, 0.0])),
                           pin.SE3.Identity(), "thigh")
    lt = leg.thigh_length_m
    adapter = pin.Inertia(leg.adapter_mass_kg, np.array([0.0, 0.0, -lt / 2]),
                          np.diag([leg.adapter_mass_kg * lt ** 2 / 12] * 2 + [1e-3]))
    model.appendBodyToJoint(thigh, adapter, pin.SE3.Identity())
    model.appendBodyToJoint(thigh, pin.Inertia.FromSphere(leg.knee_housing_mass_kg, 0.05),
                            pin.SE3(np.eye(3), np.array([0.0, 0.0, -lt])))
    knee = model.addJoint(thigh, pin.JointModelRevoluteUnaligned(np.array([0.0, 1.0, 0.0])),
                          pin.SE3(np.eye(3), np.array([0.0, 0.0, -lt])), "knee")
    ls, ms = leg.shank_length_m, leg.shank_mass_kg
    model.appendBodyToJoint(knee, pin.Inertia(ms, np.array([0.0, 0.0, -leg.shank_com_m]),
                                              np.diag([ms * ls ** 2 / 12, ms * ls ** 2 / 12, 2e-3])),
                            pin.SE3.Identity())
    ankle = model.addJoint(knee, pin.JointModelRevoluteUnaligned(np.array([0.0, -1.0, 0.0])),
                           pin.SE3(np.eye(3), np.array([0.0, 0.0, -ls])), "ankle")
    mf, lf, hf = leg.foot_mass_kg, leg.toe_x_m - leg.heel_x_m, leg.ankle_height_m
    model.appendBodyToJoint(ankle, pin.Inertia(mf, np.array([(leg.toe_x_m + leg.heel_x_m) / 2, 0.0, -hf / 2]),
                                               np.diag([mf * (0.1 ** 2 + hf ** 2) / 12, mf * (lf ** 2 + hf ** 2) / 12,
                                                        mf * (lf ** 2 + 0.1 ** 2) / 12])),
                            pin.SE3.Identity())
    model.armature = np.array([0.0, 0.0, leg.knee_reflected_inertia_kgm2, leg.ankle_reflected_inertia_kgm2])
    for name, x in (("heel", leg.heel_x_m), ("toe", leg.toe_x_m)):
        model.addFrame(pin.Frame(name, ankle, pin.SE3(np.eye(3), np.array([x, 0.0, -hf])), pin.FrameType.OP_FRAME))
    return model


@dataclass
class BypassResult:
    """The simulated trial, RMSD against the benchmark, and the median cycles behind it (deg, 0–100 %)."""

    recording: Recording
    rmsd_deg: dict[str, float]
    median_cycles: dict[str, dict[str, list[float]]]
    step: str
    amplitude_factor: float
    simulated_time_s: float
    wall_time_s: float
    paper_rmsd_deg: dict[str, tuple[float, ...]] = field(default_factory=lambda: dict(PAPER_RMSD_DEG))
    rmsd_vs_equilibrium_deg: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"rmsd_deg": self.rmsd_deg, "rmsd_vs_equilibrium_deg": self.rmsd_vs_equilibrium_deg,
                "step": self.step, "amplitude_factor": self.amplitude_factor,
                "simulated_time_s": self.simulated_time_s, "wall_time_s": self.wall_time_s,
                "paper_rmsd_deg": {k: list(v) for k, v in self.paper_rmsd_deg.items()},
                "median_cycles": self.median_cycles}


def _contact_heights(model, data, hip_flex, knee, ankle, frames) -> np.ndarray:
    """Heights of heel and toe below the hip for each sample, (n, 2) in m (negative)."""
    out = np.empty((len(hip_flex), len(frames)))
    q = np.zeros(model.nq)
    for i in range(len(hip_flex)):
        q[1:] = hip_flex[i], knee[i], ankle[i]
        pin.framesForwardKinematics(model, data, q)
        out[i] = [data.oMf[f].translation[2] for f in frames]
    return out


def _support_height(heights: np.ndarray, load_n: np.ndarray, stiffness_n_per_m: float) -> np.ndarray:
    """Hip height at which heel and toe, in the given posture, carry ``load_n`` on the penalty contact.

    The lower point sinks δ into the ground; the other one joins once δ passes the height gap e
    between them, so δ = L/k while L ≤ k·e and δ = (L + k·e)/(2k) beyond.
    """
    low = heights.min(axis=1)
    gap = heights.max(axis=1) - low
    load = np.maximum(load_n, 0.0)
    k = stiffness_n_per_m
    sink = np.where(load <= k * gap, load / k, (load + k * gap) / (2 * k))
    return -low - sink


def bypass(equilibrium: EquilibriumModel, impedance: ImpedanceModel, trial: Recording, *, step: str = "self",
           duration_s: float | None = None, seed: int = 0, leg: OSLLeg = OSLLeg(),
           progress: Callable[[float, float], None] | None = None,
           should_stop: Callable[[], bool] | None = None) -> BypassResult:
    """Walk the simulated leg along one benchmark trial's thigh trajectory.

    ``step``: "self" (factor 1.0), "long" (1.2) or "short" (0.8), the scale of the thigh angle's
    amplitude about its mean. ``seed`` draws the sensor noise (0.2° angles, 5 N load).
    ``progress(simulated_s, duration_s)`` is called and ``should_stop()`` polled every simulated second.
    """
    if not isinstance(equilibrium, EquilibriumModel):
        raise ModelError(f"bypass needs an equilibrium model first, got {getattr(equilibrium, 'kind', type(equilibrium).__name__)}")
    if not isinstance(impedance, ImpedanceModel):
        raise ModelError(f"bypass needs an impedance model second, got {getattr(impedance, 'kind', type(impedance).__name__)}")
    if step not in STEP_FACTORS:
        raise ModelError(f"step must be one of {', '.join(STEP_FACTORS)}, got {step!r}")
    factor = STEP_FACTORS[step]
    started = time.perf_counter()
    sig = osl_signals(trial)
    eq_norm = equilibrium.normalization_
    knee_all, ankle_all = eq_norm.osl_angles(sig)
    # start at the first heel strike, so the leg begins planted where the benchmark leg is
    first = int(sig.heel_strikes[0]) if len(sig.heel_strikes) else 0
    n_avail = sig.n_samples - first
    if duration_s is None:
        duration_s = (n_avail - 1) / RATE_HZ
    if not duration_s > 0:
        raise ModelError(f"duration_s must be positive, got {duration_s!r}")
    n = min(n_avail, int(round(duration_s * RATE_HZ)) + 1)
    if n < 2 * RATE_HZ:
        raise ModelError(f"the benchmark trial gives {n / RATE_HZ:.2f} s of walking; the bypass needs at least 2 s")
    seg = slice(first, first + n)
    hip_flex_bench, fz_bench = -sig.thigh_deg[seg], sig.fz[seg]
    bench_knee, bench_ankle, raw_ankle = knee_all[seg], ankle_all[seg], sig.ankle_deg[seg]
    bench_strikes = sig.heel_strikes[(sig.heel_strikes >= first) & (sig.heel_strikes < first + n)] - first
    t_grid = np.arange(n) / RATE_HZ
    duration = t_grid[-1]
    thigh_mean = hip_flex_bench.mean()
    hip_flex = np.radians(thigh_mean + factor * (hip_flex_bench - thigh_mean))

    model = leg_model(leg)
    data = model.createData()
    frames = [model.getFrameId("heel"), model.getFrameId("toe")]
    # hip height at which the benchmark leg, in its posture (the knee as the OSL will hold it: eq. 2–3,
    # straight under load), carries the benchmark load on the contact springs; through swing, bridged
    heights = _contact_heights(model, data, hip_flex, np.radians(bench_knee), np.radians(raw_ankle), frames)
    weight = sig.body_mass_kg * GRAVITY
    z_support = _support_height(heights, weight * fz_bench, leg.contact_stiffness_n_per_m)
    stance = fz_bench > 0.05
    if not stance.any():
        raise ModelError("the benchmark trial has no stance phase (vertical load never above 5 % body weight)")
    z_ref = np.interp(t_grid, t_grid[stance], z_support[stance])
    z_ref = gaussian_filter1d(z_ref, 4.0)
    thigh_spline = CubicSpline(t_grid, gaussian_filter1d(hip_flex, 1.0))
    z_spline = CubicSpline(t_grid, z_ref)

    predictor = StreamingPredictor(equilibrium, impedance, body_mass_kg=sig.body_mass_kg)
    rng = np.random.default_rng(seed)
    hold_ff = leg.total_mass_kg * GRAVITY

    q = np.array([z_ref[0], hip_flex[0], np.radians(bench_knee[0]), np.radians(raw_ankle[0])])
    v = np.array([z_spline(0.0, 1), thigh_spline(0.0, 1), 0.0, 0.0])
    free = np.array([0, 2, 3])
    per_physics = {"sensor": int(round(SENSOR_PERIOD_S / PHYSICS_DT_S)),
                   "impedance": int(round(IMPEDANCE_PERIOD_S / PHYSICS_DT_S)),
                   "command": int(round(COMMAND_PERIOD_S / PHYSICS_DT_S))}
    n_steps = int(round(duration / PHYSICS_DT_S))
    record_every = int(round(0.001 / PHYSICS_DT_S))
    deg = np.pi / 180.0

    def read_sensors(load):
        return (-np.degrees(q[1]) + 0.2 * rng.standard_normal(), load + 5.0 * rng.standard_normal(),
                np.degrees(q[2]) + 0.2 * rng.standard_normal(), np.degrees(q[3]) + 0.2 * rng.standard_normal())

    predictor.push(*read_sensors(0.0))
    latest = command = predictor.predict()
    pending = None
    latency_steps = int(round(INFERENCE_LATENCY_S / PHYSICS_DT_S))
    angles_1k, grf_1k, torque_1k = [], [], []
    command_log = []
    a_ref = np.zeros(model.nv)
    load = 0.0
    for k in range(n_steps):
        t = k * PHYSICS_DT_S
        q[1] = thigh_spline(t)
        v[1] = thigh_spline(t, 1)
        a_ref[1] = thigh_spline(t, 2)
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        mass = pin.crba(model, data, q)
        bias = pin.rnea(model, data, q, v, a_ref)
        tau = np.zeros(model.nv)
        fx_total = fz_total = 0.0
        for f in frames:
            p = data.oMf[f].translation
            if p[2] < 0.0:
                vel = pin.getFrameVelocity(model, data, f, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED).linear
                fn = max(0.0, -leg.contact_stiffness_n_per_m * p[2] - leg.contact_damping_ns_per_m * vel[2])
                ft = -leg.belt_drag_ns_per_m * (vel[0] + sig.speed_mps) if fn > 0 else 0.0
                jac = pin.computeFrameJacobian(model, data, q, f, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:3]
                tau += jac.T @ np.array([ft, 0.0, fn])
                fx_total += ft
                fz_total += fn
        load = fz_total
        if k % per_physics["sensor"] == 0 and k > 0:
            predictor.push(*read_sensors(load))
        if k % per_physics["impedance"] == 0 and k > 0:
            pending = (k + latency_steps, predictor.predict())
        if pending is not None and k >= pending[0]:
            latest, pending = pending[1], None
        if k % per_physics["command"] == 0 and k > 0:
            command = latest
        i_ref = min(int(t * RATE_HZ), n - 1)
        # eq. 1 in the OSL's units (deg, N·m/deg); stiffness and damping act implicitly below
        kk, ka = command.k_knee / deg, command.k_ankle / deg
        bk, ba = command.b_knee / deg, command.b_ankle / deg
        qk_eq, qa_eq = command.theta_eq_knee * deg, command.theta_eq_ankle * deg
        grip = 1.0 - (1.0 - leg.stance_hold_fraction) * min(max(fz_bench[i_ref], 0.0), 1.0)
        stiff = np.array([leg.hold_stiffness_n_per_m * grip, kk, ka])
        damp = np.array([leg.hold_damping_ns_per_m * grip, bk + leg.knee_transmission_damping_nms_per_rad,
                         ba + leg.ankle_transmission_damping_nms_per_rad])
        target = np.array([z_spline(t), qk_eq, qa_eq])
        target_v = np.array([z_spline(t, 1), 0.0, 0.0])
        tau[0] += hold_ff - weight * fz_bench[i_ref]
        if q[2] < 0.0:
            tau[2] += -leg.knee_stop_nm_per_rad * q[2] - leg.stop_damping_nms_per_rad * v[2]
        lim = np.radians(leg.ankle_limit_deg)
        if abs(q[3]) > lim:
            tau[3] += -leg.ankle_stop_nm_per_rad * (q[3] - np.sign(q[3]) * lim) - leg.stop_damping_nms_per_rad * v[3]
        qf, vf = q[free], v[free]
        rhs = tau[free] - bias[free] - stiff * (qf + PHYSICS_DT_S * vf - target) - damp * (vf - target_v)
        lhs = mass[np.ix_(free, free)] + np.diag(PHYSICS_DT_S * damp + PHYSICS_DT_S ** 2 * stiff)
        acc = np.linalg.solve(lhs, rhs)
        v[free] += PHYSICS_DT_S * acc
        q[free] += PHYSICS_DT_S * v[free]
        if not np.all(np.isfinite(q)):
            raise SimulationError(f"the bypass simulation became unstable at t = {t:.3f} s")
        if k % record_every == 0:
            motor = (-kk * (q[2] - qk_eq) - bk * v[2], -ka * (q[3] - qa_eq) - ba * v[3])
            angles_1k.append((q[1], q[2], q[3]))
            grf_1k.append((fx_total, 0.0, fz_total))
            torque_1k.append(motor)
        if k % per_physics["sensor"] == 0:
            command_log.append(command)
        if k % int(round(1.0 / PHYSICS_DT_S)) == 0 and k > 0:
            if progress is not None:
                progress(t, duration)
            if should_stop is not None and should_stop():
                raise Cancelled(f"bypass cancelled at {t:.1f} s of {duration:.1f} s")

    angles_1k = np.array(angles_1k)
    cmd = np.array(command_log, dtype=float)
    rec = Recording(meta={"source": "simulated", "controller": "osl-dnn", "subject": sig.subject,
                          "subject_mass_kg": sig.body_mass_kg, "speed_mps": sig.speed_mps,
                          "benchmark_trial": f"{sig.subject}/{sig.trial}", "step": step,
                          "amplitude_factor": factor, "seed": seed, "leg": asdict(leg),
                          "code_version": gse.code_version()})
    rec.add(Stream("joint_angles", angles_1k, ["hip_flexion_r", "knee_flexion_r", "ankle_dorsiflexion_r"],
                   1000.0, "rad", "joint"))
    rec.add(Stream("joint_moments", np.array(torque_1k),
                   ["knee_flexion_moment_r", "ankle_dorsiflexion_moment_r"], 1000.0, "N·m", "joint"))
    rec.add(Stream("grf_right", np.array(grf_1k), ["fx", "fy", "fz"], 1000.0, "N"))
    rec.add(Stream("impedance_stiffness", cmd[:, :2] / deg, ["k_knee", "k_ankle"], RATE_HZ, "N·m/rad", "joint"))
    rec.add(Stream("impedance_damping", cmd[:, 2:4] / deg, ["b_knee", "b_ankle"], RATE_HZ, "N·m·s/rad", "joint"))
    rec.add(Stream("equilibrium_angles", cmd[:, 4:6] * deg, ["theta_eq_knee", "theta_eq_ankle"], RATE_HZ,
                   "rad", "joint"))

    # gait cycles on the 200 Hz grid. The thigh is time-locked to the benchmark trajectory, so both
    # sides are cut at the benchmark's heel strikes; the leg's own contacts become the trial's events.
    sim_deg = np.degrees(angles_1k[::5][:n])
    sim_fz = np.array(grf_1k)[::5, 2][:n] / weight
    sim_strikes = heel_strikes_from_load(sim_fz, RATE_HZ)
    rec.events = [GaitEvent("right", float(i / RATE_HZ), None) for i in sim_strikes]
    rec.notes.append(f"starts at {sig.time_s[first]:.3f} s of benchmark trial {sig.subject}/{sig.trial} "
                     "(its first right heel strike)")
    m = len(sim_deg)
    idx = np.arange(m)
    pairs = {"thigh": (sim_deg[:, 0], hip_flex_bench[:m]), "knee": (sim_deg[:, 1], bench_knee[:m]),
             "ankle": (sim_deg[:, 2], -bench_ankle[:m])}
    rmsd, medians = {}, {}
    for name, (simulated, benchmark) in pairs.items():
        cs = gait_cycles(simulated, idx, bench_strikes)
        cb = gait_cycles(benchmark, idx, bench_strikes)
        if len(cs) == 0:
            raise SimulationError("the bypass run holds no complete gait cycle to compare with the benchmark")
        ms, mb = np.median(cs, axis=0), np.median(cb, axis=0)
        rmsd[name] = float(np.sqrt(np.mean((ms - mb) ** 2)))
        medians[name] = {"simulated": ms.tolist(), "benchmark": mb.tolist()}
    # The other reading of Fig. 6's "equilibrium angles": the networks' targets, the converted angles
    # one horizon (100 ms) later, against which a leg that tracks its command is compared in time
    h = eq_norm.horizon_samples
    ahead = slice(first + h, first + h + m)
    k_ahead = min(m, len(knee_all[ahead]))
    vs_eq = {}
    for name, (simulated, benchmark) in {"knee": (sim_deg[:k_ahead, 1], knee_all[ahead][:k_ahead]),
                                         "ankle": (sim_deg[:k_ahead, 2], -ankle_all[ahead][:k_ahead])}.items():
        cs = gait_cycles(simulated, idx[:k_ahead], bench_strikes)
        cb = gait_cycles(benchmark, idx[:k_ahead], bench_strikes)
        if len(cs):
            vs_eq[name] = float(np.sqrt(np.mean((np.median(cs, axis=0) - np.median(cb, axis=0)) ** 2)))
    return BypassResult(recording=rec, rmsd_deg=rmsd, median_cycles=medians, step=step, amplitude_factor=factor,
                        simulated_time_s=float(duration), wall_time_s=time.perf_counter() - started,
                        rmsd_vs_equilibrium_deg=vs_eq)
