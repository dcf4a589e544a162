"""Metrics of a simulated run (per reference stride, then mean and SD) and its Recording."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gse.errors import SimulationError
from gse.gait import symmetry_index
from gse.recording import GaitEvent, Recording, Stream
from gse.sim import _kernels as K
from gse.sim._assumptions import value
from gse.sim._trajectory import rot_zyx

AXES = ("x", "y", "z")
WRENCH = ("fx_n", "fy_n", "fz_n", "tx_nm", "ty_nm", "tz_nm")


@dataclass(frozen=True)
class ReferenceGait:
    """Per-cycle summaries of the able-bodied reference's intact (right) side, the X_R of eq. 23.

    Arrays per cycle: hip angle range (rad), hip velocity range (rad/s), hip moment peak (N·m/kg),
    vertical GRF peak (N/kg); any may be None when the capture lacks the stream."""

    hip_angle_range_rad: np.ndarray | None = None
    hip_velocity_range_rad_s: np.ndarray | None = None
    hip_moment_peak_nm_per_kg: np.ndarray | None = None
    grf_peak_n_per_kg: np.ndarray | None = None

    @classmethod
    def from_recording(cls, recording: Recording, side: str = "right", mass_kg: float | None = None) -> "ReferenceGait":
        events = recording.events
        if not events:
            from gse.gait import detect_events
            events = detect_events(recording)
        hs = np.sort([e.heel_strike_s for e in events if e.side == side and e.heel_strike_s is not None])
        if len(hs) < 2:
            raise SimulationError(f"the reference recording has fewer than 2 {side} heel strikes")
        mass = mass_kg or recording.meta.get("subject_mass_kg")
        sfx = "r" if side == "right" else "l"
        out = {}

        def per_cycle(t, x, fn):
            vals = [fn(x[(t >= a) & (t < b)]) for a, b in zip(hs[:-1], hs[1:])]
            vals = [v for v in vals if np.isfinite(v)]
            return np.array(vals) if vals else None

        angles = recording.streams.get("joint_angles")
        if angles is None or not angles.has(f"hip_flexion_{sfx}"):
            from gse.gait import marker_joint_angles  # captures with markers only (C3D, TRC)

            angles = marker_joint_angles(recording)
        if angles is not None and angles.has(f"hip_flexion_{sfx}"):
            s = angles
            x = s.channel(f"hip_flexion_{sfx}")
            out["hip_angle_range_rad"] = per_cycle(s.time, x, lambda a: np.ptp(a) if len(a) else np.nan)
            xv = np.gradient(x, 1.0 / s.rate_hz)
            out["hip_velocity_range_rad_s"] = per_cycle(s.time, xv, lambda a: np.ptp(a) if len(a) else np.nan)
        if mass and recording.has("joint_moments") and recording.stream("joint_moments").has(f"hip_flexion_moment_{sfx}"):
            s = recording.stream("joint_moments")
            out["hip_moment_peak_nm_per_kg"] = per_cycle(s.time, s.channel(f"hip_flexion_moment_{sfx}") / mass,
                                                         lambda a: np.abs(a).max() if len(a) else np.nan)
        if mass and recording.has(f"grf_{side}"):
            s = recording.stream(f"grf_{side}")
            out["grf_peak_n_per_kg"] = per_cycle(s.time, s.channel("fz") / mass, lambda a: a.max() if len(a) else np.nan)
        return cls(**out)


GAIT_DEFINITIONS = {
    "cycle": "from one prosthetic-side heel strike of the replayed capture to the next (its percent of the cycle)",
    "stance_percent": "share of the cycle with vertical GRF above stance_threshold_n (contact_percent: above "
                      "contact_threshold_n)",
    "swing_initiation_percent": "end of the cycle's longest stance interval (toe-off): when swing starts",
    "max_extension_percent": "when the hip angle is most extended (its minimum, flexion positive)",
    "early_stance_hip_acceleration_rad_s2": "peak |hip angular acceleration| in the first 10 % of the cycle after the "
                                            "stance interval begins (the paper's Fig. 8 comparison)",
    "peak_pressure_n_per_cm2": "peak over the cycle of the largest sole point's normal force over its contact patch "
                               "(its share of the sole length × the foot width, RIG_PARTS['foot'])",
}


def _nanmean(x) -> float | None:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(x.mean()) if len(x) else None


def gait_timing(tc, period, stance, hip, hipv, pmax) -> dict:
    """The paper's plausibility figures of one cycle (tc: time from its start; stance: bool)."""
    out = {"swing_initiation_percent": np.nan, "early_stance_hip_acceleration_rad_s2": np.nan,
           "max_extension_percent": float(100.0 * tc[int(np.argmin(hip))] / period),
           "peak_pressure_n_per_cm2": float(np.max(pmax) / 1e4)}
    if stance.any():
        d = np.diff(np.concatenate([[0], stance.astype(int), [0]]))
        on, off = np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]
        i = int(np.argmax(off - on))
        if off[i] < len(tc):
            out["swing_initiation_percent"] = float(100.0 * tc[off[i]] / period)
        dt = tc[1] - tc[0]
        acc = np.gradient(hipv, dt)
        w = (tc >= tc[on[i]]) & (tc < tc[on[i]] + 0.1 * period)
        if w.any():
            out["early_stance_hip_acceleration_rad_s2"] = float(np.abs(acc[w]).max())
    return out


def _stats(x) -> tuple[float, float]:
    x = np.asarray(x, float)
    return float(np.mean(x)), float(np.std(x, ddof=1)) if len(x) > 1 else 0.0


def _contacts(t, fz, thr, min_s=0.05):
    on = fz > thr
    d = np.diff(on.astype(int))
    starts = list(np.nonzero(d == 1)[0] + 1)
    ends = list(np.nonzero(d == -1)[0] + 1)
    if on[0]:
        starts = [0] + starts
    if on[-1]:
        ends = ends + [len(on)]
    ev = []
    for a, b in zip(starts, ends):
        if t[min(b, len(t) - 1)] - t[a] >= min_s:
            ev.append(GaitEvent("left", None if a == 0 else float(t[a]), None if b >= len(on) else float(t[b])))
    return ev


def evaluate(lp, ref, *, prosthesis, controller, speed_mps, seed, subject_mass_kg, reference, wall_time_s,
             assumptions) -> tuple[dict, Recording]:
    rec = lp.rec
    t = ref.time_s
    dt = t[1] - t[0]
    thr = value("stance_threshold_n")
    warm = value("warmup_s")
    hs = ref.heel_strikes_s
    hs = hs[(hs >= warm) & (hs <= t[-1])]
    if len(hs) < 4:
        raise SimulationError(f"only {max(len(hs) - 1, 0)} complete strides after the {warm} s warm-up; "
                              "simulate longer (≥ 3 strides needed, ≥ 10 for the paired statistics)")
    ep = rec[:, K.R_POS:K.R_POS + 3] - ref.flange_pos_m
    ev = rec[:, K.R_VEL:K.R_VEL + 3] - ref.flange_vel_mps
    grf = rec[:, K.R_GRF:K.R_GRF + 3]
    hip, hipv, hipm = rec[:, K.R_HIP], rec[:, K.R_HIPV], rec[:, K.R_HIPM]
    ws = rec[:, K.R_WS:K.R_WS + 6]
    m = subject_mass_kg
    stance = grf[:, 2] > thr
    stance_definition = f"vertical GRF > {thr:g} N"
    ps = {k: [] for k in ("pos", "vel", "wr", "wa", "hr", "hv", "mp", "mext", "mflx", "work", "gp", "st", "ar")}
    for a, b in zip(hs[:-1], hs[1:]):
        s = (t >= a) & (t < b)
        ps["pos"].append(np.sqrt((ep[s] ** 2).mean(0)))
        ps["vel"].append(np.sqrt((ev[s] ** 2).mean(0)))
        ps["wr"].append(ws[s].mean(0))
        ps["wa"].append(np.abs(ws[s]).mean(0))
        ps["ar"].append(np.rad2deg(np.ptp(rec[s, K.R_ABD])))
        ps["hr"].append(np.rad2deg(np.ptp(hip[s])))
        ps["hv"].append(np.ptp(hipv[s]))
        ps["mp"].append(np.abs(hipm[s]).max() / m)
        # paper's sign: extension moment positive; ours is flexion-positive
        ps["mext"].append(max(0.0, -hipm[s].min()) / m)
        ps["mflx"].append(max(0.0, hipm[s].max()) / m)
        st = stance[s]
        ps.setdefault("ct", []).append(100.0 * (grf[s, 2] > value("contact_threshold_n")).mean())
        ps["work"].append(float(np.sum(hipm[s][st] * hipv[s][st]) * dt) / m)
        ps["gp"].append(grf[s, 2].max())
        ps["st"].append(100.0 * st.mean())
        g = gait_timing(t[s] - a, b - a, st, hip[s], hipv[s], rec[s, K.R_PMAX])
        for key, val in g.items():
            ps.setdefault(key, []).append(val)
    P = np.array(ps["pos"]); V = np.array(ps["vel"]); W = np.array(ps["wr"]); WA = np.array(ps["wa"])
    wmask = (t >= hs[0]) & (t < hs[-1])
    pos_rmse = np.sqrt((ep[wmask] ** 2).mean(0))
    vel_rmse = np.sqrt((ev[wmask] ** 2).mean(0))

    def ms(key, scale=1.0):
        mu, sd = _stats(np.asarray(ps[key]) * scale)
        return mu, sd

    hr = ms("hr"); mp = ms("mp"); wk = ms("work"); gp = ms("gp"); gpk = ms("gp", 1.0 / m); st = ms("st")
    # symmetry against the able-bodied reference (prosthetic side X_L, reference X_R)
    symmetry = []
    if reference is not None:
        if isinstance(reference, Recording):
            reference = ReferenceGait.from_recording(reference, mass_kg=reference.meta.get("subject_mass_kg") or m)
        pairs = [("hip_angle", "range", reference.hip_angle_range_rad, np.deg2rad(ps["hr"]), "rad"),
                 ("hip_velocity", "range", reference.hip_velocity_range_rad_s, np.asarray(ps["hv"]), "rad/s"),
                 ("hip_moment", "peak", reference.hip_moment_peak_nm_per_kg, np.asarray(ps["mp"]), "N·m/kg"),
                 ("grf_vertical", "peak", reference.grf_peak_n_per_kg, np.asarray(ps["gp"]) / m, "N/kg")]
        for name, summ, xr, xl, units in pairs:
            if xr is None or len(xr) == 0:
                continue
            si = np.asarray(symmetry_index(np.full(len(xl), float(np.mean(xr))), xl), float)
            ok = si[np.isfinite(si)]
            symmetry.append({"parameter": name, "summary": summ,
                             "si_percent_mean": float(ok.mean()) if len(ok) else None,
                             "si_percent_sd": float(ok.std(ddof=1)) if len(ok) > 1 else None,
                             "n_cycles": int(len(ok)), "reference_value": float(np.mean(xr)),
                             "prosthetic_value": float(np.mean(xl)), "units": units})
    tau = rec[:, K.R_TAU:K.R_TAU + 6]
    lim = lp.cp[12:18]
    metrics = {
        "prosthesis": prosthesis.get("slug"), "speed_mps": float(speed_mps), "controller": controller.name,
        "tracking": {"position_rmse_m": dict(zip(AXES, map(float, pos_rmse))),
                     "velocity_rmse_mps": dict(zip(AXES, map(float, vel_rmse)))},
        "interface": {"mean": dict(zip(WRENCH, map(float, W.mean(0)))),
                      "sd": dict(zip(WRENCH, map(float, W.std(0, ddof=1)))),
                      "frame": "sensor", "statistic": "per-stride means; mean and SD across strides",
                      "within_stride_sd": dict(zip(WRENCH, map(float, ws[wmask].std(0)))),
                      "mean_abs": dict(zip(WRENCH, map(float, WA.mean(0)))),
                      "mean_abs_sd": dict(zip(WRENCH, map(float, WA.std(0, ddof=1)))),
                      "convention": "wrench the leg exerts on the robot, in the M3713B sensor frame (at the home "
                                    "pose x forward, y left, z up); 'mean' is signed, 'mean_abs' the mean magnitude"},
        "hip": {"angle_range_deg": hr[0], "angle_range_deg_sd": hr[1],
                "moment_peak_nm_per_kg": mp[0], "moment_peak_nm_per_kg_sd": mp[1],
                "extension_moment_peak_nm_per_kg": ms("mext")[0], "flexion_moment_peak_nm_per_kg": ms("mflx")[0],
                "stance_work_j_per_kg": wk[0], "stance_work_j_per_kg_sd": wk[1],
                "frontal_range_deg": ms("ar")[0]},
        "grf": {"peak_n": gp[0], "peak_n_sd": gp[1], "peak_n_per_kg": gpk[0], "peak_n_per_kg_sd": gpk[1],
                "peak_pressure_n_per_cm2": _nanmean(ps["peak_pressure_n_per_cm2"]),
                "leg_weight_n": float(lp.plant.leg.mass_kg * K.G),
                "mean_belt_speed_mps": float(rec[wmask, K.R_BELTV].mean()),
                "min_belt_speed_mps": float(rec[wmask, K.R_BELTV].min())},
        "stance_percent": st[0], "stance_percent_sd": st[1],
        "gait": {"stance_percent": st[0], "swing_initiation_percent": _nanmean(ps["swing_initiation_percent"]),
                 "max_extension_percent": _nanmean(ps["max_extension_percent"]),
                 "early_stance_hip_acceleration_rad_s2": _nanmean(ps["early_stance_hip_acceleration_rad_s2"]),
                 "stance_definition": stance_definition, "definitions": GAIT_DEFINITIONS},
        "contact_percent": ms("ct")[0],
        "symmetry": symmetry,
        "n_strides": int(len(P)),
        "per_stride": {"start_s": [float(x) for x in hs[:-1]],
                       "position_rmse_m": {a: P[:, i].tolist() for i, a in enumerate(AXES)},
                       "velocity_rmse_mps": {a: V[:, i].tolist() for i, a in enumerate(AXES)},
                       "interface_mean": {w: W[:, i].tolist() for i, w in enumerate(WRENCH)},
                       "hip_angle_range_deg": [float(x) for x in ps["hr"]],
                       "hip_velocity_range_rad_s": [float(x) for x in ps["hv"]],
                       "hip_moment_peak_nm_per_kg": [float(x) for x in ps["mp"]],
                       "stance_work_j_per_kg": [float(x) for x in ps["work"]],
                       "grf_peak_n": [float(x) for x in ps["gp"]],
                       "stance_percent": [float(x) for x in ps["st"]]},
        "evaluation_window_s": [float(hs[0]), float(hs[-1])],
        "replay": {k: (int(v) if isinstance(v, (int, np.integer)) else float(v)) for k, v in ref.loop.items()},
        "torque_saturation_percent": float(100.0 * np.mean(np.any(np.abs(tau) >= lim - 1e-9, axis=1))),
        "min_joint_limit_margin_deg": [float(x) for x in np.rad2deg(ref.min_margin_rad)],
        "network_weight_norm": float(np.linalg.norm(lp.kappa)),
        "simulated_time_s": float(t[-1]), "wall_time_s": float(wall_time_s), "seed": int(seed),
        "controller_description": controller.describe(),
        "assumptions": assumptions,
        "leg": lp.plant.leg.parameters["derived"] | {"column_height_m": lp.plant.column_height_m},
    }
    return metrics, _recording(lp, ref, metrics, prosthesis, controller, speed_mps, seed, subject_mass_kg)


def _recording(lp, ref, metrics, prosthesis, controller, speed_mps, seed, mass) -> Recording:
    rec = lp.rec
    rate = 1.0 / (ref.time_s[1] - ref.time_s[0])
    r = Recording(meta={"source": "simulated", "speed_mps": float(speed_mps), "subject_mass_kg": float(mass),
                        "prosthesis": prosthesis.get("slug"), "controller": controller.name, "seed": int(seed),
                        "prosthetic_side": "left"})
    off = ref.pelvis_offset_m
    r.add(Stream("pelvis_position", rec[:, K.R_POS:K.R_POS + 3] + off, list(AXES), rate, "m", "lab"))
    r.add(Stream("pelvis_position_reference", ref.flange_pos_m + off, list(AXES), rate, "m", "lab"))
    Rh = lp.plant.robot.flange_pose(lp.plant.q_home)[:3, :3]
    Rd = ref.flange_rot @ Rh.T[None] @ rot_zyx(ref.pelvis_mean_angles_rad)[None]
    ang_ref = np.column_stack([np.arctan2(Rd[:, 2, 1], Rd[:, 2, 2]), -np.arcsin(np.clip(Rd[:, 2, 0], -1, 1)),
                               np.arctan2(Rd[:, 1, 0], Rd[:, 0, 0])])
    r.add(Stream("pelvis_orientation", rec[:, K.R_ORI:K.R_ORI + 3] + ref.pelvis_mean_angles_rad,
                 ["list", "tilt", "rotation"], rate, "rad", "lab"))
    r.add(Stream("pelvis_orientation_reference", ang_ref, ["list", "tilt", "rotation"], rate, "rad", "lab"))
    jn = [f"joint_{i + 1}" for i in range(6)]
    r.add(Stream("robot_joint_reference", ref.q_rad, jn, rate, "rad", "joint"))
    r.add(Stream("robot_joint_positions", rec[:, K.R_Q:K.R_Q + 6], jn, rate, "rad", "joint"))
    r.add(Stream("robot_joint_torques", rec[:, K.R_TAU:K.R_TAU + 6], jn, rate, "N·m", "joint"))
    knee = lp.plant.leg.knee_free
    frontal = "frontal" in lp.plant.joint_index
    ch = ["hip_flexion_l"] + (["knee_flexion_l"] if knee else []) + (["hip_adduction_l"] if frontal else [])
    sign = np.array([1.0] + ([1.0] if knee else []) + ([-1.0] if frontal else []))
    cols = [K.R_HIP] + ([K.R_KNEE] if knee else []) + ([K.R_ABD] if frontal else [])
    r.add(Stream("joint_angles", rec[:, cols] * sign, ch, rate, "rad", "joint"))
    cols = [K.R_HIPV] + ([K.R_KNEEV] if knee else []) + ([K.R_ABDV] if frontal else [])
    r.add(Stream("joint_velocities", rec[:, cols] * sign, ch, rate, "rad/s", "joint"))
    chm = [c.replace("_l", "_moment_l") for c in ch]
    cols = [K.R_HIPM] + ([K.R_KNEEM] if knee else []) + ([K.R_ABDM] if frontal else [])
    r.add(Stream("joint_moments", rec[:, cols] * sign, chm, rate, "N·m", "joint"))
    r.add(Stream("grf_left", rec[:, K.R_GRF:K.R_GRF + 3], ["fx", "fy", "fz"], rate, "N", "lab"))
    r.add(Stream("cop_left", np.nan_to_num(rec[:, K.R_COP:K.R_COP + 3]), list(AXES), rate, "m", "lab"))
    r.add(Stream("interface_force", rec[:, K.R_WS:K.R_WS + 3], ["fx", "fy", "fz"], rate, "N", "sensor"))
    r.add(Stream("interface_torque", rec[:, K.R_WS + 3:K.R_WS + 6], ["tx", "ty", "tz"], rate, "N·m", "sensor"))
    if controller.name == "ann":
        names = [f"tau_d_hat_{i + 1}" for i in range(6)] + [f"network_{i + 1}" for i in range(6)] + \
                [f"tau_hdp_{i + 1}" for i in range(6)]
        r.add(Stream("ann_terms", rec[:, K.R_TAUD:K.R_TAUD + 18], names, rate, "N·m", "joint"))
    r.events = _contacts(ref.time_s, rec[:, K.R_GRF + 2], value("stance_threshold_n"))
    r.notes.append("simulated by gse.sim.simulate; pelvis positions are the flange's, progression removed")
    return r
