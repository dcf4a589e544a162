"""Knee, knee–ankle and foot prostheses on the PTSR: the robot replays the residual thigh (or the
shank, for a foot alone) and the prosthesis hangs from the flange (gse.prosthesis._knee).

The socket's pose comes from the capture: pelvis pose, then the prosthetic side's hip flexion (and
knee flexion for the shank) about the hip joint centre. The leg's joint laws are impedances
τ = −k(θ − θeq) − bθ̇ (eq. 1 of the OSL-DNN paper) evaluated at the physics rate in the compiled
loop; a leg controller sets k, b, θeq between chunks at the sensor period (5 ms): the 3R60's
load-switched stance (EBS) / swing hydraulics, the OSL's finite-state impedance controller, or the
OSL driven by two trained networks on the paper's timing (impedance every 15 ms after a 7 ms
inference delay, commands every 25 ms).
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np

import gse
from gse.catalogue import prosthesis as catalogue_entry
from gse.errors import SimulationError
from gse.prosthesis._knee import build_socket_leg
from gse.recording import Recording
from gse.robot import PTSR
from gse.sim import _kernels as K
from gse.sim._assumptions import assumptions, value
from gse.sim._trajectory import PelvicTrajectory, rot_zyx

THIGH_ASSUMPTIONS = {
    "hip_centre_below_pelvis_m": {"value": 0.07, "source": "Bell et al. regression: hip centre 0.30 × ASIS width "
                                  "(≈ 0.23 m) below the ASIS plane, taken as the pelvis centre's height; the lateral "
                                  "offset is left out (the robot's lateral zero is on the leg's line)"},
    "thigh_fraction": {"value": 0.245 / 0.530, "source": "Winter, Biomechanics and Motor Control of Human Movement: "
                       "thigh 0.245 H, leg 0.246 H, ankle height 0.039 H — the thigh's share of hip-centre-to-sole"},
    "sensor_period_s": {"value": 0.005, "source": "OSL-DNN paper II-E: sensor data parsed every 5 ms"},
    "impedance_period_s": {"value": 0.015, "source": "OSL-DNN paper II-E: impedance parameters every 15 ms"},
    "command_period_s": {"value": 0.025, "source": "OSL-DNN paper II-E: parameters reach the OSL every 25 ms"},
    "inference_latency_s": {"value": 0.007, "source": "OSL-DNN paper II-D-2: the two DNNs take about 7 ms"},
    "load_noise_n": {"value": 5.0, "source": "as gse.osl.bypass: load-cell noise (realistic rig only)"},
    "angle_noise_deg": {"value": 0.2, "source": "as gse.osl.bypass: encoder/IMU noise (realistic rig only)"},
    "sensor_latency_periods": {"value": 1, "source": "OSL-DNN paper II-E: the OSL's sensor data are parsed every "
                               "5 ms, so the controller acts on a reading up to one period old; the whole period is "
                               "taken (realistic rig only; the ideal rig reads the present sample)"},
}

# The opensourceleg library's FSM walking example (Neurobionics Lab, knee–ankle OSL), gains as
# published there (k in N·m/rad, b in N·m·s/rad, θeq in degrees; knee flexion, ankle dorsiflexion +)
OSL_FSM = {
    "source": "opensourceleg FSM walking example (Neurobionics Lab, Univ. of Michigan), body weight 60 kg × 9.8",
    "phases": {
        "early_stance": {"knee": (99.372, 3.180, 5.0), "ankle": (19.874, 0.0, -2.0)},
        "late_stance": {"knee": (99.372, 1.272, 8.0), "ankle": (79.498, 0.063, -20.0)},
        "early_swing": {"knee": (39.749, 0.063, 60.0), "ankle": (7.949, 0.0, 25.0)},
        "late_swing": {"knee": (15.899, 3.816, 5.0), "ankle": (7.949, 0.0, 15.0)},
    },
    "load_late_stance_bw": 0.25, "ankle_to_late_stance_deg": 6.0, "load_early_swing_bw": 0.15,
    "knee_to_late_swing_deg": 50.0, "knee_vel_to_late_swing_deg_s": 3.0, "load_early_stance_bw": 0.4,
    "knee_to_early_stance_deg": 30.0, "min_time_in_state_s": 0.05,
}
_c = np.cos
_s = np.sin


def _a(key):
    return THIGH_ASSUMPTIONS[key]["value"]


def _angles_of(R):
    tilt = -np.arcsin(np.clip(R[..., 2, 0], -1, 1))
    return np.stack([np.arctan2(R[..., 2, 1], R[..., 2, 2]), tilt, np.arctan2(R[..., 1, 0], R[..., 0, 0])], axis=-1)


def _ry(a):
    a = np.asarray(a, float)
    R = np.zeros(a.shape + (3, 3))
    R[..., 0, 0] = _c(a); R[..., 0, 2] = _s(a); R[..., 1, 1] = 1.0; R[..., 2, 0] = -_s(a); R[..., 2, 2] = _c(a)
    return R


def capture_angles(recording: Recording, side: str = "left") -> dict:
    """The prosthetic side's sagittal angles (rad, on the pelvis stream's time) from joint_angles or markers."""
    from gse.gait import marker_joint_angles
    sfx = "l" if side == "left" else "r"
    ja = recording.streams.get("joint_angles")
    if ja is None or not ja.has(f"hip_flexion_{sfx}"):
        ja = marker_joint_angles(recording)
    if ja is None or not ja.has(f"hip_flexion_{sfx}"):
        raise SimulationError(f"a knee or foot prosthesis needs the {side} hip flexion (a joint_angles stream or thigh "
                              "markers) to replay the residual thigh; this capture has neither")
    t = recording.stream("pelvis_position").time
    out = {}
    for name in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion"):
        if ja.has(f"{name}_{sfx}"):
            out[name] = np.interp(t, ja.time, ja.channel(f"{name}_{sfx}"))
    return out


def socket_trajectory(recording: Recording, segment: str, *, side: str = "left") -> tuple[PelvicTrajectory, dict]:
    """The socket's pose as a trajectory the robot replays (its flange), and the sized segment lengths.

    segment 'thigh' (knee prostheses): the flange on the thigh, ``knee_to_flange`` above the knee axis;
    'shank' (a foot alone): the flange on the shank, ``ankle_to_flange`` above the ankle axis."""
    pel = PelvicTrajectory.from_recording(recording, side=side)
    ang = capture_angles(recording, side)
    if segment == "shank" and "knee_flexion" not in ang:
        raise SimulationError(f"a foot alone needs the {side} knee flexion to replay the shank; the capture lacks it")
    hs = pel.strides()
    z = pel.position_m[:, 2]
    t = pel.time_s
    peaks = [z[(t >= a) & (t <= a + 0.5 * (b - a))].max() for a, b in zip(hs[:-1], hs[1:])
             if ((t >= a) & (t <= a + 0.5 * (b - a))).sum() > 2]
    hip_to_sole = float(np.mean(peaks)) - _a("hip_centre_below_pelvis_m")
    if not 0.5 < hip_to_sole < 1.2:
        raise SimulationError(f"hip-centre height {hip_to_sole:.3f} m at mid-stance is implausible (the capture's pelvis "
                              "z must be its height above the floor)")
    l_thigh = _a("thigh_fraction") * hip_to_sole
    knee_to_sole = hip_to_sole - l_thigh
    Rp = rot_zyx(pel.orientation_rad)
    Rt = Rp @ _ry(-ang["hip_flexion"])
    hjc = pel.position_m + Rp @ np.array([0.0, 0.0, -_a("hip_centre_below_pelvis_m")])
    return pel, {"Rp": Rp, "Rt": Rt, "hjc": hjc, "angles": ang, "thigh_m": l_thigh, "knee_to_sole_m": knee_to_sole,
                 "hip_to_sole_m": hip_to_sole}


def _segment_traj(pel, geo, segment, flange_offset_m):
    """PelvicTrajectory of the flange: ``flange_offset_m`` above the knee (thigh) or ankle (shank)."""
    down = np.array([0.0, 0.0, -1.0])
    if segment == "thigh":
        R = geo["Rt"]
        p = geo["hjc"] + (R @ down) * (geo["thigh_m"] - flange_offset_m)
    else:
        R = geo["Rt"] @ _ry(geo["angles"]["knee_flexion"])
        knee = geo["hjc"] + (geo["Rt"] @ down) * geo["thigh_m"]
        p = knee + (R @ down) * (geo["knee_to_ankle_m"] - flange_offset_m)
    return PelvicTrajectory(pel.time_s, p, _angles_of(R), pel.heel_strikes_s if pel.heel_strikes_s is not None
                            else pel.strides(), pel.speed_mps, dict(pel.meta, segment=segment))


# ---------------------------------------------------------------- leg controllers (between chunks)

class _Writer:
    """Writes eq. 1 set points (clinical units: θ in rad) of the leg's joints into the plant vector."""

    def __init__(self, pp, leg):
        self.pp, self.leg = pp, leg

    def set(self, role, k, b_flex, b_ext, theta_eq, lo=None, hi=None):
        pp = self.pp
        for i, (r, s) in enumerate(self.leg.joint_roles):
            if r != role:
                continue
            # plant q = s·θ: τ_q = −k(q − sθeq) − b q̇; damping "flexion" is for θ̇ > 0
            if i == 0:
                pp[K.PP_HK] = k; pp[K.PP_HREST] = s * theta_eq
                pp[K.PP_HBF], pp[K.PP_HBE] = (b_flex, b_ext) if s > 0 else (b_ext, b_flex)
                if lo is not None:
                    pp[K.PP_HEXT], pp[K.PP_HFLX] = (lo, hi) if s > 0 else (-hi, -lo)
            else:
                pp[K.PP_KK] = k; pp[K.PP_KREST] = s * theta_eq; pp[K.PP_KB] = 0.5 * (b_flex + b_ext)


class PassiveKnee:
    """3R60 class: under load the polycentric knee is in stance — the EBS elastomer (k_EBS, θeq 0)
    flexes up to its range; unloaded, the swing hydraulics (flexion/extension damping) and the
    extension assist act. The load is the knee's axial load (the vertical GRF, load-cell noise)."""

    name = "passive-3r60"

    def __init__(self, entry, leg, writer):
        from gse.prosthesis import sim_value
        v = lambda k: float(sim_value(entry, k))  # noqa: E731
        self.w, self.thr = writer, v("stance_load_threshold_n")
        self.ebs = (v("ebs_stiffness_nm_per_rad"), np.deg2rad(v("ebs_max_flexion_deg")))
        self.swing = (v("extension_spring_nm_per_rad"), v("swing_flexion_damping_nms_per_rad"),
                      v("swing_extension_damping_nms_per_rad"), np.deg2rad(v("max_flexion_deg")))
        self.stance = None

    def step(self, t, s):
        st = s["load_n"] > self.thr
        if st != self.stance:
            if st and s["knee"] < self.ebs[1]:
                # stance: EBS spring, flexion blocked beyond its range (the linkage's geometric lock)
                self.w.set("knee", self.ebs[0], 2.0 * self.swing[1], 2.0 * self.swing[1], 0.0, 0.0, self.ebs[1])
                self.stance = True
            elif not st:
                k, bf, be, mx = self.swing
                self.w.set("knee", k, bf, be, 0.0, 0.0, mx)
                self.stance = False
        return None


class FootOnly:
    name = "passive-foot"

    def __init__(self, *a):
        pass

    def step(self, t, s):
        return None


class OSLFiniteState:
    """The OSL's standard finite-state impedance controller (OSL_FSM), switched at the sensor rate."""

    name = "osl-fsm"

    def __init__(self, entry, leg, writer, body_weight_n):
        self.w, self.bw = writer, body_weight_n
        self.phase, self.t_in = "early_stance", 0.0
        self.log = []
        self._apply()

    def _apply(self):
        p = OSL_FSM["phases"][self.phase]
        for j in ("knee", "ankle"):
            k, b, eq = p[j]
            self.w.set(j, k, b, b, np.deg2rad(eq))

    def step(self, t, s):
        f, bw = OSL_FSM, self.bw
        kd, kv, ad = np.rad2deg(s["knee"]), np.rad2deg(s["knee_v"]), np.rad2deg(s["ankle"])
        ph, nxt = self.phase, None
        if t - self.t_in >= f["min_time_in_state_s"]:
            if ph == "early_stance" and s["load_n"] > f["load_late_stance_bw"] * bw and ad > f["ankle_to_late_stance_deg"]:
                nxt = "late_stance"
            elif ph == "late_stance" and s["load_n"] < f["load_early_swing_bw"] * bw:
                nxt = "early_swing"
            elif ph == "early_swing" and kd > f["knee_to_late_swing_deg"] and kv < f["knee_vel_to_late_swing_deg_s"]:
                nxt = "late_swing"
            elif ph == "late_swing" and (s["load_n"] > f["load_early_stance_bw"] * bw or kd < f["knee_to_early_stance_deg"]):
                nxt = "early_stance"
        if nxt:
            self.phase, self.t_in = nxt, t
            self.log.append((t, nxt))
            self._apply()
        return None


class OSLLearned:
    """The OSL driven by the two OSL-DNN networks (gse.osl.streaming) on the paper's timing."""

    name = "osl-dnn"

    def __init__(self, entry, leg, writer, body_mass_kg, equilibrium, impedance):
        from gse.osl.streaming import StreamingPredictor
        self.w = writer
        self.pred = StreamingPredictor(equilibrium, impedance, body_mass_kg=body_mass_kg)
        self.latest = self.command = None
        self.pending = None
        self.next_imp = _a("impedance_period_s")
        self.next_cmd = 0.0

    def step(self, t, s):
        self.pred.push(s["thigh_deg"], s["load_n"], np.rad2deg(s["knee"]), np.rad2deg(s["ankle"]))
        if self.latest is None:
            self.latest = self.command = self.pred.predict()
            self._apply()
        if t >= self.next_imp - 1e-9:
            self.pending = (t + _a("inference_latency_s"), self.pred.predict())
            self.next_imp += _a("impedance_period_s")
        if self.pending is not None and t >= self.pending[0] - 1e-9:
            self.latest, self.pending = self.pending[1], None
        if t >= self.next_cmd - 1e-9:
            self.command = self.latest
            self.next_cmd += _a("command_period_s")
            self._apply()
        c = self.command
        return (c.k_knee, c.b_knee, c.theta_eq_knee, c.k_ankle, c.b_ankle, c.theta_eq_ankle)

    def _apply(self):
        c, d = self.command, np.pi / 180.0
        # the command in the OSL's units (N·m/deg, N·m·s/deg, deg)
        self.w.set("knee", c.k_knee / d, c.b_knee / d, c.b_knee / d, c.theta_eq_knee * d)
        self.w.set("ankle", c.k_ankle / d, c.b_ankle / d, c.b_ankle / d, c.theta_eq_ankle * d)


def _cycles(x, t, strikes, n=101):
    out = []
    for a, b in zip(strikes[:-1], strikes[1:]):
        m = (t >= a) & (t < b)
        if m.sum() > 10:
            out.append(np.interp(np.linspace(a, b, n), t[m], x[m]))
    return np.array(out)


def joint_metrics(sim_deg, t_sim, hs_sim, ref_deg, t_ref, hs_ref, stance_frac=0.6) -> dict:
    """Range, peak swing flexion and RMSD between the median cycles (as the bypass test)."""
    cs, cr = _cycles(sim_deg, t_sim, hs_sim), _cycles(ref_deg, t_ref, hs_ref) if ref_deg is not None else None
    if len(cs) == 0:
        raise SimulationError("the run holds no complete gait cycle after the warm-up")
    med = np.median(cs, axis=0)
    sw = int(stance_frac * (cs.shape[1] - 1))
    out = {"angle_range_deg": float(np.mean(np.ptp(cs, axis=1))),
           "peak_flexion_swing_deg": float(np.mean(cs[:, sw:].max(axis=1))),
           "stance_flexion_deg": float(np.mean(cs[:, :sw].max(axis=1) - cs[:, 0])),
           "n_cycles": int(len(cs)), "median_cycle_deg": [round(float(v), 3) for v in med],
           "rmsd_vs_reference_deg": None}
    if cr is not None and len(cr):
        mr = np.median(cr, axis=0)
        out["rmsd_vs_reference_deg"] = float(np.sqrt(np.mean((med - mr) ** 2)))
        out["reference_range_deg"] = float(np.mean(np.ptp(cr, axis=1)))
        out["reference_median_cycle_deg"] = [round(float(v), 3) for v in mr]
    return out


def simulate_socket(recording, prosthesis, speed_mps, duration_s, seed, subject_mass_kg, *, reference=None,
                    progress=None, should_stop=None, foot=None, preload_m=None, rig="realistic",
                    controller="position", model_equilibrium=None, model_impedance=None, side="left"):
    """One run of a knee, knee–ankle or foot prosthesis on the PTSR (see the module docstring)."""
    from gse.sim._metrics import evaluate
    from gse.sim._run import prepare, run_loop
    from gse.gait import symmetry_index

    wall0 = time.perf_counter()
    entry = catalogue_entry(prosthesis) if isinstance(prosthesis, str) else prosthesis
    comp = entry.get("component")
    if not isinstance(recording, Recording):
        raise SimulationError(f"a {comp} prosthesis needs the capture itself (pelvis pose and the {side} hip angle), "
                              "not a pelvic trajectory")
    if (model_equilibrium is None) != (model_impedance is None):
        raise SimulationError("the OSL needs both model_equilibrium and model_impedance, or neither")
    if model_equilibrium is not None and comp != "knee-ankle":
        raise SimulationError(f"model_equilibrium/model_impedance drive the OSL knee–ankle only, not a {comp}")
    foot = catalogue_entry("ottobock-1c10") if foot is None else foot
    segment = "thigh"  # a foot alone hangs on a locked knee (see the 1C10's locked_knee_build_height_m)
    pel, geo = socket_trajectory(recording, segment, side=side)
    knee_to_ankle = geo["knee_to_sole_m"] - float(foot["sim"]["ankle_height_m"]["value"]
                                                  if isinstance(foot["sim"]["ankle_height_m"], dict)
                                                  else foot["sim"]["ankle_height_m"])
    geo["knee_to_ankle_m"] = knee_to_ankle
    leg = build_socket_leg(entry, foot, shank_length_m=knee_to_ankle)
    robot = PTSR()
    knee_build = leg.build_height_m - (knee_to_ankle if comp == "foot" else 0.0)
    traj = _segment_traj(pel, geo, segment, knee_build + robot.sensor_thickness_m)
    lp, ref, (entry, ctrl, _, _, _) = prepare(traj, entry, speed_mps, controller, duration_s, seed, subject_mass_kg,
                                              foot=foot, preload_m=preload_m, rig=rig, leg=leg)
    pp = lp.plant.pp
    # the second joint's laws (written by build_plant as the free knee's) and the OSL's motors
    if leg.knee_free:
        kn = leg.knee
        pp[K.PP_KLO], pp[K.PP_KHI] = kn["lo_rad"], kn["hi_rad"]
        pp[K.PP_KLIM] = kn["limit_nm"]
        pp[K.PP_HLIM] = leg.hip["motor_torque_limit_nm"]
        if kn["inertia_kg_m2"] > 0:
            from gse.robot import _dynamics as _dyn
            lp.plant.model.armature[lp.plant.joint_index["knee"]] = kn["inertia_kg_m2"]
            lp.plant.chain = _dyn.chain_arrays(lp.plant.model)
    w = _Writer(pp, leg)
    if comp == "knee":
        lc = PassiveKnee(entry, leg, w)
    elif comp == "foot":
        lc = FootOnly()
    elif model_equilibrium is None:
        lc = OSLFiniteState(entry, leg, w, subject_mass_kg * K.G)
    else:
        lc = OSLLearned(entry, leg, w, subject_mass_kg, model_equilibrium, model_impedance)
    dtc = value("control_dt_s")
    every = int(round(_a("sensor_period_s") / dtc))
    n = lp.rec.shape[0]
    rng = np.random.default_rng([int(seed), 14])
    roles = dict((r, (i, s)) for i, (r, s) in enumerate(leg.joint_roles))
    cols = {0: (K.R_HIP, K.R_HIPV), 1: (K.R_KNEE, K.R_KNEEV)}
    # the OSL's thigh angle (its IMU) is the socket's pitch from vertical, θ_thigh = −(hip flexion in the
    # lab), the sign of gse.osl.conversion
    tcap = pel.time_s - pel.time_s[0]
    cmd_log = []
    real_sensors = lp.rig.name == "realistic" or bool(lp.rig.parts)
    noise_scale = 1.0 if real_sensors else 0.0
    lag = int(_a("sensor_latency_periods")) if real_sensors else 0
    noise_a = noise_scale * np.deg2rad(_a("angle_noise_deg"))
    readings: deque = deque(maxlen=lag + 1)  # the last lag + 1 sensor readings
    lc.step(0.0, {"load_n": 0.0, "knee": 0.0, "knee_v": 0.0, "ankle": 0.0, "thigh_deg": 0.0})
    k = 0
    while k < n:
        k1 = min(n, k + every)
        run_loop(lp, progress if k % 1000 == 0 else None, should_stop if k % 50 == 0 else None, poll_every=every, until=k1)
        k = k1
        r = lp.rec[k - 1]
        s = {"load_n": float(r[K.R_GRF + 2]) + noise_scale * _a("load_noise_n") * rng.standard_normal()}
        for role, (i, sg) in roles.items():
            s[role] = sg * float(r[cols[i][0]]) + noise_a * rng.standard_normal()
            s[role + "_v"] = sg * float(r[cols[i][1]])
        s.setdefault("knee", 0.0); s.setdefault("knee_v", 0.0); s.setdefault("ankle", 0.0)
        # the socket's measured pitch (the flange's, as the recording's orientation stream)
        s["thigh_deg"] = float(np.rad2deg(r[K.R_ORI + 1] + ref.pelvis_mean_angles_rad[1])) \
            + noise_scale * _a("angle_noise_deg") * rng.standard_normal()
        readings.append(s)
        # the controller acts on the reading ``lag`` sensor periods old (the OSL's parse period)
        c = lc.step(k * dtc, readings[0])
        if c is not None:
            cmd_log.append((k * dtc,) + tuple(float(x) for x in c))
    wall = time.perf_counter() - wall0
    metrics, rec = evaluate(lp, ref, prosthesis=entry, controller=ctrl, speed_mps=speed_mps, seed=seed,
                            subject_mass_kg=subject_mass_kg, reference=None, wall_time_s=wall,
                            assumptions=assumptions(entry))
    # the leg's joints, in clinical angles, per cycle of the replayed capture after the warm-up
    t = lp.rec[:, K.R_T]
    warm = value("warmup_s")
    hs = ref.heel_strikes_s[ref.heel_strikes_s >= warm]
    hs_cap = pel.strides() - pel.time_s[0]
    ang_cap = geo["angles"]
    refmap = {"knee": ang_cap.get("knee_flexion"), "ankle": ang_cap.get("ankle_dorsiflexion")}
    ref_side = {}
    if reference is not None and isinstance(reference, Recording):
        try:
            rs = capture_angles(reference, "right")
            ref_side = {"knee": rs.get("knee_flexion"), "ankle": rs.get("ankle_dorsiflexion"),
                        "t": reference.stream("pelvis_position").time,
                        "hs": np.sort([e.heel_strike_s for e in (reference.events or []) if e.side == "right"
                                       and e.heel_strike_s is not None])}
        except SimulationError:
            ref_side = {}
    metrics["leg_layout"] = comp
    metrics["leg_controller"] = lc.name
    metrics["leg_sensors"] = {"period_s": _a("sensor_period_s"), "latency_s": lag * _a("sensor_period_s"),
                              "load_noise_n": noise_scale * _a("load_noise_n"),
                              "angle_noise_deg": noise_scale * _a("angle_noise_deg")}
    metrics["leg_joints"] = [r for r, _ in leg.joint_roles]
    metrics["symmetry"] = [row for row in metrics.get("symmetry", []) if not row["parameter"].startswith("hip")]
    for role, (i, sg) in roles.items():
        x = np.rad2deg(sg * lp.rec[:, cols[i][0]])
        rd = refmap.get(role)
        m = joint_metrics(x, t, hs, None if rd is None else np.rad2deg(rd), tcap, hs_cap)
        metrics[role] = m
        rr = ref_side.get(role)
        if rr is not None and len(ref_side.get("hs", [])) > 2:
            cr = _cycles(np.rad2deg(rr), ref_side["t"], ref_side["hs"])
            if len(cr):
                xr = np.ptp(cr, axis=1)
                cs = _cycles(x, t, hs)
                si = np.asarray(symmetry_index(np.full(len(cs), float(xr.mean())), np.ptp(cs, axis=1)), float)
                ok = si[np.isfinite(si)]
                metrics["symmetry"].append({"parameter": f"{role}_angle", "summary": "range",
                                            "si_percent_mean": float(ok.mean()) if len(ok) else None,
                                            "si_percent_sd": float(ok.std(ddof=1)) if len(ok) > 1 else None,
                                            "n_cycles": int(len(ok)), "reference_value": float(np.deg2rad(xr.mean())),
                                            "prosthetic_value": float(np.deg2rad(np.ptp(cs, axis=1).mean())),
                                            "units": "rad"})
    if getattr(lc, "log", None) is not None:
        metrics["fsm_transitions"] = [(round(a, 3), b) for a, b in lc.log[:400]]
    if cmd_log:
        cl = np.array(cmd_log)
        # the commanded impedance as the OSL received it, at the sensor rate (as gse.osl.bypass stores it)
        from gse.recording import Stream
        d = np.pi / 180.0
        rate = 1.0 / _a("sensor_period_s")
        rec.add(Stream("impedance_stiffness", cl[:, [1, 4]] / d, ["k_knee", "k_ankle"], rate, "N·m/rad", "joint",
                       float(cl[0, 0])))
        rec.add(Stream("impedance_damping", cl[:, [2, 5]] / d, ["b_knee", "b_ankle"], rate, "N·m·s/rad", "joint",
                       float(cl[0, 0])))
        rec.add(Stream("equilibrium_angles", cl[:, [3, 6]] * d, ["theta_eq_knee", "theta_eq_ankle"], rate, "rad",
                       "joint", float(cl[0, 0])))
        metrics["osl_commands"] = {"n": int(len(cl)), "columns": ["t_s", "k_knee", "b_knee", "theta_eq_knee",
                                                                  "k_ankle", "b_ankle", "theta_eq_ankle"],
                                   "mean": [float(v) for v in cl[:, 1:].mean(axis=0)]}
    if model_equilibrium is not None:
        metrics["models"] = {"equilibrium": getattr(model_equilibrium, "model_id", None),
                             "impedance": getattr(model_impedance, "model_id", None)}
    metrics["socket"] = {"segment": segment, "hip_to_sole_m": geo["hip_to_sole_m"], "thigh_m": geo["thigh_m"],
                         "knee_to_ankle_m": knee_to_ankle, "assumptions": {k: dict(v) for k, v in THIGH_ASSUMPTIONS.items()}}
    metrics["rig"] = lp.rig.name
    metrics["rig_parts"] = list(lp.rig.parts)
    metrics["code_version"] = gse.code_version()
    from gse.sim._run import SimulationRun
    return SimulationRun(metrics, rec, ref, lp.rec, lp.kappa.copy())
