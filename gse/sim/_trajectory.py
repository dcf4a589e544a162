"""Pelvic trajectory → Gaussian scale-space smoothing → workspace mapping → DLS IK → joint reference."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d

from gse.errors import GaitDataError, NoGaitError, SimulationError
from gse.recording import Recording
from gse.robot import PTSR
from gse.robot import _kinematics as kin


def rot_zyx(angles) -> np.ndarray:
    """R = Rz(rotation)·Ry(tilt)·Rx(list) for angles (..., 3) = (list, tilt, rotation)."""
    a = np.asarray(angles, float)
    cx, sx = np.cos(a[..., 0]), np.sin(a[..., 0])
    cy, sy = np.cos(a[..., 1]), np.sin(a[..., 1])
    cz, sz = np.cos(a[..., 2]), np.sin(a[..., 2])
    R = np.empty(a.shape[:-1] + (3, 3))
    R[..., 0, 0] = cz * cy; R[..., 0, 1] = cz * sy * sx - sz * cx; R[..., 0, 2] = cz * sy * cx + sz * sx
    R[..., 1, 0] = sz * cy; R[..., 1, 1] = sz * sy * sx + cz * cx; R[..., 1, 2] = sz * sy * cx - cz * sx
    R[..., 2, 0] = -sy; R[..., 2, 1] = cy * sx; R[..., 2, 2] = cy * cx
    return R


def _log_batch(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (n, 3) of rotation matrices (n, 3, 3) (angles < π)."""
    tr = np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)
    th = np.arccos(tr)
    w = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    f = np.where(th < 1e-8, 0.5, th / (2 * np.sin(np.maximum(th, 1e-12))))
    return w * f[:, None]


def _exp_batch(w: np.ndarray) -> np.ndarray:
    th = np.linalg.norm(w, axis=1)
    k = w / np.maximum(th, 1e-12)[:, None]
    K = np.zeros((len(w), 3, 3))
    K[:, 0, 1] = -k[:, 2]; K[:, 0, 2] = k[:, 1]; K[:, 1, 0] = k[:, 2]
    K[:, 1, 2] = -k[:, 0]; K[:, 2, 0] = -k[:, 1]; K[:, 2, 1] = k[:, 0]
    s, c = np.sin(th)[:, None, None], np.cos(th)[:, None, None]
    return np.eye(3)[None] + s * K + (1 - c) * (K @ K)


@dataclass(frozen=True)
class PelvicTrajectory:
    """A pelvis pose over time: time (n,) s, position (n, 3) m and orientation (n, 3) rad
    (list, tilt, rotation as in gse.recording) in the lab frame; optional prosthetic-side (left)
    heel strikes and the walking speed."""

    time_s: np.ndarray
    position_m: np.ndarray
    orientation_rad: np.ndarray
    heel_strikes_s: np.ndarray | None = None
    speed_mps: float | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        t = np.asarray(self.time_s, float)
        p = np.asarray(self.position_m, float)
        o = np.zeros_like(p) if self.orientation_rad is None else np.asarray(self.orientation_rad, float)
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "position_m", p)
        object.__setattr__(self, "orientation_rad", o)
        if t.ndim != 1 or len(t) < 10:
            raise GaitDataError(f"pelvic trajectory: time must be 1-D with ≥ 10 samples, got shape {t.shape}")
        if p.shape != (len(t), 3) or o.shape != (len(t), 3):
            raise GaitDataError(f"pelvic trajectory: position and orientation must be ({len(t)}, 3), "
                                f"got {p.shape} and {o.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p)) and np.all(np.isfinite(o))):
            raise GaitDataError("pelvic trajectory: non-finite samples (fill gaps before simulating)")
        if np.any(np.diff(t) <= 0):
            raise GaitDataError("pelvic trajectory: time is not strictly increasing")
        if self.heel_strikes_s is not None:
            object.__setattr__(self, "heel_strikes_s", np.sort(np.asarray(self.heel_strikes_s, float)))

    @property
    def rate_hz(self) -> float:
        return float(1.0 / np.median(np.diff(self.time_s)))

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    @classmethod
    def from_recording(cls, recording: Recording, side: str = "left") -> "PelvicTrajectory":
        """From a recording's ``pelvis_position`` (and ``pelvis_orientation`` when present); heel
        strikes of ``side`` (the prosthetic side) from its events or its GRF when it has them."""
        ps = recording.stream("pelvis_position")
        pos = ps.columns(["x", "y", "z"])
        t = ps.time
        if recording.has("pelvis_orientation"):
            os_ = recording.stream("pelvis_orientation")
            ori = os_.columns(["list", "tilt", "rotation"])
            if os_.n_samples != ps.n_samples or abs(os_.rate_hz - ps.rate_hz) > 1e-9:
                ori = np.column_stack([np.interp(t, os_.time, ori[:, k]) for k in range(3)])
        else:
            ori = np.zeros_like(pos)
        hs = None
        events = recording.events
        if "lab_frame" in recording.meta:  # a lab's C3D: plate contacts first, then kinematics (issue 11)
            try:
                from gse.gait import detect_events
                events = detect_events(recording) or events
            except Exception:
                pass
        if not events:
            try:
                from gse.gait import detect_events
                events = detect_events(recording)
            except Exception:  # no GRF or undetectable: fall back to the pelvis' lateral sway
                events = None
        if events:
            hs = np.array([e.heel_strike_s for e in events if e.side == side and e.heel_strike_s is not None])
            if len(hs) < 2:  # two heel strikes are one whole stride: enough for an overground capture
                hs = None
        return cls(t, pos, ori, hs, recording.meta.get("speed_mps"),
                   {"source": recording.meta.get("source"), "subject": recording.meta.get("subject")})

    def strides(self) -> np.ndarray:
        """Prosthetic-side heel strikes (s); from the lateral sway when none are given.

        The pelvis sways toward the stance leg, so the upward zero crossings of the detrended,
        smoothed lateral position mark the left stances' start (y is left in the lab frame).
        """
        if self.heel_strikes_s is not None:
            return self.heel_strikes_s
        y = self.position_m[:, 1]
        t = self.time_s
        y = y - np.polyval(np.polyfit(t - t[0], y, 1), t - t[0])
        ys = gaussian_filter1d(y, 0.08 * self.rate_hz, mode="nearest")
        up = np.nonzero((ys[:-1] < 0) & (ys[1:] >= 0))[0]
        hs = t[up] - ys[up] * (t[up + 1] - t[up]) / (ys[up + 1] - ys[up])
        if len(hs) < 3 or np.ptp(ys) < 0.005:
            raise NoGaitError("pelvic trajectory shows no gait: no periodic lateral sway (need ≥ 3 strides "
                              f"and ≥ 5 mm sway; got {len(hs)} crossings, {1000 * np.ptp(ys):.1f} mm)")
        d = np.diff(hs)
        if np.any(d < 0.5) or np.any(d > 3.0):
            raise NoGaitError(f"pelvic trajectory shows no regular gait: stride times {d.min():.2f}–{d.max():.2f} s "
                              "(expected 0.5–3 s)")
        return hs


@dataclass(frozen=True)
class JointReference:
    """The robot's reference at the control rate: flange pose targets and joint references."""

    time_s: np.ndarray        # (n,)
    flange_pos_m: np.ndarray  # (n, 3) world
    flange_vel_mps: np.ndarray
    flange_rot: np.ndarray    # (n, 3, 3)
    flange_omega: np.ndarray  # (n, 3)
    q_rad: np.ndarray         # (n, 6)
    qd_rad_s: np.ndarray
    qdd_rad_s2: np.ndarray
    min_margin_rad: np.ndarray  # (6,) smallest distance to each joint limit
    pelvis_offset_m: np.ndarray  # added back to map flange positions to pelvis positions
    pelvis_mean_angles_rad: np.ndarray
    heel_strikes_s: np.ndarray  # in simulation time
    lead_in_s: float
    loop: dict = field(default_factory=dict)  # cyclic replay details (empty: the capture was long enough)
    stance_height_m: float = 0.0  # pelvis height at the prosthetic side's mid-stance above its mean


def _smoothstep(x):
    x = np.clip(x, 0, 1)
    return x ** 3 * (10 - 15 * x + 6 * x * x)


@dataclass(frozen=True)
class Replay:
    """The smoothed, progression-free pelvic trajectory as the robot replays it, in simulation
    time (0 = the capture's first sample), looped over whole strides when the run outlasts it."""

    time_s: np.ndarray            # (n,)
    rel_m: np.ndarray             # (n, 3) pelvis position less the progression / mean height
    angles_rad: np.ndarray        # (n, 3) (list, tilt, rotation)
    offset_mean_m: np.ndarray     # (3,) mean of the removed progression (x, y) and mean height (z)
    mean_angles_rad: np.ndarray   # (3,)
    heel_strikes_s: np.ndarray    # prosthetic-side heel strikes in simulation time
    stance_height_m: float        # mean per-stride peak of rel z in the first half of the stride
    loop: dict                    # how the capture was looped (empty when it was long enough)


def replay(traj: PelvicTrajectory, duration_s: float, *, dt_s: float = 1e-3, smoothing_sigma_s: float = 0.015,
           blend_s: float = 0.25) -> Replay:
    """Smooth (Gaussian scale space), remove the progression (linear trend in x and y, mean in z)
    and resample at dt_s over [0, duration_s]. A capture shorter than the run is replayed
    cyclically: whole strides between two prosthetic-side heel strikes hs_a…hs_b are repeated,
    and the last ``blend_s`` before each wrap cross-fades (quintic smoothstep, so position,
    velocity and acceleration stay continuous) from the end of the loop into the signal just
    before hs_a, which continues at the same gait phase."""
    rate = traj.rate_hz
    t0 = traj.time_s[0]
    t_in = traj.time_s - t0
    sig = smoothing_sigma_s * rate
    pos = gaussian_filter1d(traj.position_m, sig, axis=0, mode="nearest") if sig > 0 else traj.position_m
    ori = gaussian_filter1d(traj.orientation_rad, sig, axis=0, mode="nearest") if sig > 0 else traj.orientation_rad
    offset = np.empty((len(t_in), 3))
    for k in (0, 1):
        offset[:, k] = np.polyval(np.polyfit(t_in, pos[:, k], 1), t_in)
    offset[:, 2] = pos[:, 2].mean()
    rel = pos - offset
    hs_src = traj.strides() - t0
    n = int(round(duration_s / dt_s)) + 1
    t = np.arange(n) * dt_s
    f_rel = CubicSpline(t_in, rel, axis=0)
    f_ang = CubicSpline(t_in, ori, axis=0)
    # stance height: per stride, the highest pelvis point in the prosthetic side's half of the stride
    peaks = []
    for a, b in zip(hs_src[:-1], hs_src[1:]):
        m = (t_in >= a) & (t_in <= a + 0.5 * (b - a))
        if m.sum() > 2:
            peaks.append(rel[m, 2].max())
    stance_h = float(np.mean(peaks)) if peaks else float(np.ptp(rel[:, 2]) / 2)
    t_end = t_in[-1]
    loop = {}
    if t[-1] <= t_end + 1e-9:
        src = t
        w = np.zeros(n)
        period = 0.0
        hs = hs_src
    else:
        strides = np.diff(hs_src)
        blend = min(blend_s, 0.4 * float(np.median(strides))) if len(strides) else blend_s
        usable = hs_src[(hs_src >= blend + 3 * smoothing_sigma_s) & (hs_src <= t_end - 3 * smoothing_sigma_s)]
        inside = hs_src[(hs_src >= 0.0) & (hs_src <= t_end)]
        if len(usable) < 3 and len(inside) >= 2:
            return _replay_one_stride(t, t_in, rel, ori, inside, t0, offset, stance_h)
        if len(usable) < 3:
            raise SimulationError(f"the trajectory lasts {traj.duration_s:.2f} s, shorter than duration_s = {duration_s} s, "
                                  f"and has {max(len(usable) - 1, 0)} whole strides to replay cyclically (at least 2 needed)")
        hs_a, hs_b = float(usable[0]), float(usable[-1])
        period = hs_b - hs_a
        src = np.where(t < hs_b, t, hs_a + np.mod(t - hs_b, period))
        # cross-fade over the last `blend` before every wrap (not before the run's end)
        last_wrap = hs_b + period * np.floor((t[-1] - hs_b) / period)
        pass_end = np.where(t < hs_b, hs_b, hs_b + period * (np.floor((t - hs_b) / period) + 1))
        w = _smoothstep((src - (hs_b - blend)) / blend) * (pass_end <= last_wrap + 1e-9)
        loop = {"loop_start_s": hs_a + t0, "loop_end_s": hs_b + t0, "period_s": period, "blend_s": blend,
                "strides_per_loop": int(np.sum((hs_src >= hs_a) & (hs_src < hs_b))),
                "strides_in_capture": int(np.sum((hs_src >= 0.0) & (hs_src <= t_end)) - 1)}
        inner = hs_src[(hs_src >= hs_a) & (hs_src < hs_b)]
        reps = int(np.ceil((t[-1] - hs_b) / period)) + 1
        hs = np.concatenate([hs_src[hs_src < hs_b]] + [hs_b + r * period + (inner - hs_a) for r in range(reps)])
    rel_s = f_rel(src)
    ang_s = f_ang(src)
    if np.any(w > 0):
        back = np.clip(src - period, 0.0, None)
        rel_s = (1 - w)[:, None] * rel_s + w[:, None] * f_rel(back)
        ang_s = (1 - w)[:, None] * ang_s + w[:, None] * f_ang(back)
    hs = hs[hs <= t[-1]]
    return Replay(t, rel_s, ang_s, offset.mean(axis=0), ori.mean(axis=0), hs, stance_h, loop)


def _replay_one_stride(t, t_in, rel, ori, hs_src, t0, offset, stance_h) -> Replay:
    """An overground capture with fewer than two whole strides (a walkway, not a treadmill): the
    progression is already removed; take its best whole stride (the one whose end meets its start
    most closely), spread the residual end-to-start mismatch linearly over it, and replay it with a
    periodic spline, so the seam is continuous in position, velocity and acceleration."""
    best, best_gap = None, np.inf
    for a, b in zip(hs_src[:-1], hs_src[1:]):
        if not 0.5 <= b - a <= 3.0:
            continue
        ia, ib = np.searchsorted(t_in, [a, b])
        gap = float(np.linalg.norm(CubicSpline(t_in, rel, axis=0)(b) - CubicSpline(t_in, rel, axis=0)(a)))
        if ib - ia >= 10 and gap < best_gap:
            best, best_gap = (a, b), gap
    if best is None:
        raise SimulationError("the capture has no whole stride (two prosthetic-side heel strikes 0.5–3 s apart) "
                              "to replay cyclically")
    a, b = best
    period = b - a
    phase = np.linspace(0.0, period, max(20, int(round(period * 200))) + 1)
    f_rel, f_ang = CubicSpline(t_in, rel, axis=0), CubicSpline(t_in, ori, axis=0)
    r, g = f_rel(a + phase), f_ang(a + phase)
    ramp = (phase / period)[:, None]
    r, g = r - ramp * (r[-1] - r[0]), g - ramp * (g[-1] - g[0])
    r[-1], g[-1] = r[0], g[0]
    p_rel, p_ang = CubicSpline(phase, r, axis=0, bc_type="periodic"), CubicSpline(phase, g, axis=0, bc_type="periodic")
    src = np.mod(t, period)
    hs = np.arange(0.0, t[-1] + 1e-9, period)
    loop = {"loop_start_s": a + t0, "loop_end_s": b + t0, "period_s": period, "blend_s": period,
            "strides_per_loop": 1, "strides_in_capture": int(len(hs_src) - 1),
            "seam_mismatch_m": best_gap, "overground": 1}
    return Replay(t, p_rel(src), p_ang(src), offset.mean(axis=0), ori.mean(axis=0), hs, stance_h, loop)


def joint_reference(traj: PelvicTrajectory, robot: PTSR, base_pos_m: np.ndarray, q_home: np.ndarray,
                    duration_s: float, *, dt_s: float = 1e-3, smoothing_sigma_s: float = 0.015,
                    lead_in_s: float = 1.0, lift_m: float = 0.03, blend_s: float = 0.25,
                    replayed: Replay | None = None) -> JointReference:
    """Smooth (Gaussian scale space, σ = smoothing_sigma_s), remove progression, loop over whole
    strides if the capture is shorter than the run (:func:`replay`), map onto the flange's home
    pose (world = lab, belt surface at z = 0), blend in from a lifted rest pose over ``lead_in_s``,
    solve DLS IK on the 6-D pose, and derive joint velocities/accelerations by eq. 3. Unreachable
    poses and joint-limit violations raise SimulationError with time and margin."""
    rp = replayed if replayed is not None else replay(traj, duration_s, dt_s=dt_s,
                                                      smoothing_sigma_s=smoothing_sigma_s, blend_s=blend_s)
    t = rp.time_s
    n = len(t)
    rel_s, ang_s, mean_ang = rp.rel_m, rp.angles_rad, rp.mean_angles_rad
    s = _smoothstep(t / lead_in_s) if lead_in_s > 0 else np.ones(n)
    T_home = robot.flange_pose(q_home)
    p_home = T_home[:3, 3] + base_pos_m
    R_home = T_home[:3, :3]
    p = p_home[None] + s[:, None] * rel_s + (1 - s)[:, None] * np.array([0.0, 0.0, lift_m])
    dR = rot_zyx(ang_s) @ rot_zyx(mean_ang).T[None]
    R = _exp_batch(s[:, None] * _log_batch(dR)) @ R_home[None]
    vel = np.gradient(p, dt_s, axis=0)
    acc = np.gradient(vel, dt_s, axis=0)
    om = np.zeros((n, 3))
    om[1:-1] = _log_batch(R[2:] @ np.transpose(R[:-2], (0, 2, 1))) / (2 * dt_s)
    om[0], om[-1] = om[1], om[-2]
    omd = np.gradient(om, dt_s, axis=0)
    targets = np.zeros((n, 4, 4))
    targets[:, :3, :3] = R
    targets[:, :3, 3] = p - base_pos_m
    targets[:, 3, 3] = 1.0
    q, res = robot.inverse_kinematics(targets, q_home, tol=1e-11, max_iter=30)
    bad = np.nonzero(res > 1e-6)[0]
    if len(bad):
        k = bad[0]
        raise SimulationError(f"pelvic pose unreachable at t = {t[k]:.3f} s: IK residual {res[k] * 1000:.2f} mm/mrad "
                              f"(target flange {np.round(targets[k, :3, 3], 3).tolist()} m in the robot base frame)")
    margins = robot.limit_margins(q)
    if np.any(margins < 0):
        k, j = np.unravel_index(np.argmin(margins), margins.shape)
        raise SimulationError(f"joint {j + 1} limit violated at t = {t[k]:.3f} s by {np.rad2deg(-margins[k, j]):.2f}° "
                              f"(q = {np.rad2deg(q[k, j]):.2f}°, limits {np.rad2deg(robot.joint_lower_rad[j]):.0f}…"
                              f"{np.rad2deg(robot.joint_upper_rad[j]):.0f}°)")
    J = np.empty((n, 6, 6))
    kin.batch_jacobians(robot.dh, np.ascontiguousarray(q), J)
    xi_d = np.hstack([vel, om])
    xi_dd = np.hstack([acc, omd])
    qd = np.linalg.solve(J, xi_d[..., None])[..., 0]
    Jd = np.gradient(J, dt_s, axis=0)
    qdd = np.linalg.solve(J, (xi_dd - np.einsum("nij,nj->ni", Jd, qd))[..., None])[..., 0]
    return JointReference(t, p, vel, R, om, q, qd, qdd, margins.min(axis=0), rp.offset_mean_m - p_home,
                          mean_ang, rp.heel_strikes_s, lead_in_s, rp.loop, rp.stance_height_m)
