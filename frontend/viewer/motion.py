"""What the 3D view animates, as plain arrays on one clock: pelvic paths, robot links, the
prosthetic leg, markers and ground reaction forces, plus the readouts shown beside the scene.

Everything is in the simulation's world frame (the lab frame of the treadmill: x forward,
y left, z up, belt surface at z = 0) and in SI units; the scene converts for display.

A simulated trial is drawn from its streams: the robot from ``robot_joint_positions`` through
``PTSR().frames(q)`` placed on its column (base at ``(-home_reach, 0, column height)``), the
tracked pelvic path from the same forward kinematics, the reference path from
``pelvis_position_reference`` moved by the constant offset between ``pelvis_position`` and the
flange, the leg from the flange pose and the hip (and knee) angles, the GRF at ``cop_left``.
A capture has no robot: its pelvis path, markers, a stick figure joined from the markers it
recognises (``stick_figure``) and a GRF arrow per foot at the COP.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from gse.recording import Recording, Stream

GRF_M_PER_N = 0.001  # a 700 N force is drawn 0.7 m long
GRF_MIN_N = 15.0  # below this the foot is taken as unloaded and no arrow is drawn


@dataclass
class Readout:
    label: str
    unit: str
    values: np.ndarray  # (n,), display units
    digits: int = 1


@dataclass
class Motion:
    time_s: np.ndarray  # (n,) seconds from the start of the trial
    paths: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (n, 3) world positions
    robot: np.ndarray | None = None  # (n, 8, 3): column foot, D-H frames 0..6
    leg: np.ndarray | None = None  # (n, k, 3) polyline flange → sensor → hip → knee → ankle → heel → toe
    markers: np.ndarray | None = None  # (n, m, 3)
    forces: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)  # side -> (cop, force) (n, 3)
    readouts: list[Readout] = field(default_factory=list)
    kind: str = "capture"  # capture | simulated | benchmark
    marker_labels: list[str] = field(default_factory=list)  # one per column of ``markers``
    figure: StickFigure | None = None  # the stick figure joined from the markers (captures)
    treadmill: bool = False  # walked in place (a simulated run always is): a belt is drawn

    @property
    def n(self) -> int:
        return len(self.time_s)

    def index_at(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.time_s, t), 0, self.n - 1))

    def feet_xy(self) -> np.ndarray | None:
        """(k, 2) ground-plane positions of the feet over the trial (figure, leg or COP), for the belt."""
        pts = []
        if self.figure is not None:
            for side in ("left", "right"):
                for name in ("heel", "toe", "ankle"):
                    if (side, name) in self.figure.joints:
                        pts.append(self.figure.joints[(side, name)][:, :2])
        if self.leg is not None:
            pts.append(self.leg[:, 5:7].reshape(-1, 3)[:, :2])
        if not pts:
            for cop, force in self.forces.values():
                loaded = np.isfinite(force[:, 2]) & (force[:, 2] > GRF_MIN_N)
                pts.append(cop[loaded, :2])
        pts = [p[np.all(np.isfinite(p), axis=1)] for p in pts]
        pts = [p for p in pts if len(p)]
        return np.concatenate(pts) if pts else None

    def extent(self) -> tuple[np.ndarray, np.ndarray]:
        """Robust bounds (1st and 99th percentiles, m) of what is drawn: figure, markers, robot, paths."""
        pts = []
        if self.figure is not None:
            pts += [p for p in self.figure.joints.values()]
        elif self.markers is not None:
            pts.append(self.markers.reshape(-1, 3))
        if self.robot is not None:
            pts.append(self.robot.reshape(-1, 3))
        if self.leg is not None:
            pts.append(self.leg.reshape(-1, 3))
        pts += list(self.paths.values())
        pts = [p[np.all(np.isfinite(p), axis=1)] for p in pts]
        pts = [p for p in pts if len(p)]
        if not pts:
            return np.array([-0.5, -0.5, 0.0]), np.array([0.5, 0.5, 1.0])
        allp = np.concatenate(pts)
        return np.percentile(allp, 1, axis=0), np.percentile(allp, 99, axis=0)

    def centre(self) -> np.ndarray:
        pts = [p for p in self.paths.values()]
        if self.robot is not None:
            pts.append(self.robot.reshape(-1, 3))
        if not pts:
            return np.array([0.0, 0.0, 0.5])
        allp = np.concatenate(pts)
        return np.nanmean(allp, axis=0)


def _resample(stream: Stream, t: np.ndarray) -> np.ndarray:
    """Channels of ``stream`` at times ``t`` (linear), NaN gaps filled from their neighbours."""
    data = stream.data
    if np.isnan(data).any():
        data = data.copy()
        for j in range(data.shape[1]):
            col = data[:, j]
            ok = np.isfinite(col)
            if ok.any() and not ok.all():
                idx = np.arange(len(col))
                data[:, j] = np.interp(idx, idx[ok], col[ok])
            elif not ok.any():
                data[:, j] = 0.0
    return np.column_stack([np.interp(t, stream.time, data[:, j]) for j in range(data.shape[1])])


def _clock(recording: Recording, names: tuple[str, ...], rate_hz: float) -> np.ndarray:
    spans = [(s.time[0], s.time[-1]) for n in names if (s := recording.streams.get(n)) is not None and s.n_samples > 1]
    if not spans:
        spans = [(s.time[0], s.time[-1]) for s in recording.streams.values() if s.n_samples > 1]
    if not spans:
        return np.zeros(1)
    start = max(a for a, _ in spans)
    end = min(b for _, b in spans)
    if end <= start:
        start, end = spans[0]
    if end - start > 120:  # long captures: fewer frames
        rate_hz = min(rate_hz, 25.0)
    n = max(2, int(np.floor((end - start) * rate_hz)) + 1)
    return start + np.arange(n) / rate_hz


def _markers(recording: Recording, t: np.ndarray) -> tuple[np.ndarray | None, list[str]]:
    """(n, m, 3) positions of the markers that were seen at least once, and their labels."""
    s = recording.streams.get("markers")
    if s is None or s.n_samples < 2:
        return None, []
    cols, kept = [], []
    for lab in [c[:-2] for c in s.channels if c.endswith("_x")]:
        try:
            c = [s.channels.index(f"{lab}_{a}") for a in "xyz"]
        except ValueError:
            continue
        if np.isfinite(s.data[:, c]).all(axis=1).any():  # a marker never seen would sit at the origin
            cols.append(c)
            kept.append(lab)
    if not cols:
        return None, []
    xyz = _resample(s, t)
    return np.stack([xyz[:, c] for c in cols], axis=1), kept


# --- the stick figure --------------------------------------------------------------------------
#
# Landmarks by the names the common marker sets give them (Plug-in Gait: LASI, RKNE, …; OpenSim's
# examples: L.ASIS, R.Knee, R.Toe.Tip, …; others: ASISl, R_HJC, LeftHipCenter), matched on the
# label lower-cased without separators. ``{s}`` is the side letter, ``{w}`` the side's word.

LANDMARKS: dict[str, tuple[str, ...]] = {
    "asis": ("{s}asi", "{s}asis", "asis{s}"),
    "psis": ("{s}psi", "{s}psis", "psis{s}"),
    "hip": ("{s}hjc", "{w}hipcenter", "{w}hipcentre", "{s}hipjointcentre", "{s}hipjointcenter"),
    "knee": ("{s}kne", "{s}knee", "{s}kneelat", "{s}latknee", "{s}lfe", "{s}kneejoint"),
    "ankle": ("{s}ank", "{s}ankle", "{s}anklelat", "{s}latankle", "{s}lmal", "{s}anklejoint"),
    "heel": ("{s}hee", "{s}heel", "{s}cal"),
    "toe": ("{s}toe", "{s}toetip", "{s}ttoe", "{s}mt2", "{s}toem"),
}
SACRUM = ("sacr", "sacrum", "vsacral", "s2", "midpsis")
# drawn as (from, to) per side; the pelvis ring is its own group
LIMB_SEGMENTS = (("hip", "knee"), ("knee", "ankle"), ("ankle", "heel"), ("heel", "toe"), ("toe", "ankle"))
# Hip joint centre from the pelvis markers where the capture has none (Bell, Pedersen & Brand 1990,
# J. Biomech. 23:617): from the mid-ASIS point, 19 % of the inter-ASIS width posterior, 30 % inferior
# and 36 % lateral (that is 14 % of the width medial to each ASIS).
BELL_HJC = {"posterior": 0.19, "inferior": 0.30, "lateral": 0.36}


def _norm(label: str) -> str:
    return re.sub(r"[^a-z0-9]", "", label.lower())


def find_landmarks(labels: list[str]) -> dict[tuple[str, str], int]:
    """(side, landmark) → column of ``labels`` for the landmarks a marker set carries; ("mid", "sacrum") too."""
    by_norm = {}
    for j, lab in enumerate(labels):
        by_norm.setdefault(_norm(lab), j)
    out = {}
    for side, s, w in (("left", "l", "left"), ("right", "r", "right")):
        for name, patterns in LANDMARKS.items():
            for pat in patterns:
                j = by_norm.get(pat.format(s=s, w=w))
                if j is not None:
                    out[(side, name)] = j
                    break
    for pat in SACRUM:
        if pat in by_norm:
            out[("mid", "sacrum")] = by_norm[pat]
            break
    return out


@dataclass
class StickFigure:
    """Joints (n, 3) by (side, landmark) and the segments joining them: side → list of (from, to)."""

    joints: dict[tuple[str, str], np.ndarray]
    segments: dict[str, list[tuple[tuple[str, str], tuple[str, str]]]]  # "left" | "right" | "pelvis"
    estimated_hips: bool = False

    def lines(self, group: str, k: int) -> np.ndarray:
        """(s, 2, 3) segments of ``group`` at frame k."""
        segs = self.segments.get(group, [])
        if not segs:
            return np.zeros((0, 2, 3), dtype=np.float32)
        return np.array([[self.joints[a][k], self.joints[b][k]] for a, b in segs], dtype=np.float32)

    def points(self, group: str, k: int) -> np.ndarray:
        names = sorted({p for seg in self.segments.get(group, []) for p in seg})
        if not names:
            return np.zeros((0, 3), dtype=np.float32)
        return np.array([self.joints[p][k] for p in names], dtype=np.float32)

    def n_segments(self) -> int:
        return sum(len(v) for v in self.segments.values())


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-9, n, np.nan)


def stick_figure(markers: np.ndarray | None, labels: list[str]) -> StickFigure | None:
    """Pelvis, thighs, shanks and feet joined from the markers (None when fewer than two limb
    segments can be joined: the view then shows the markers as points)."""
    if markers is None:
        return None
    found = find_landmarks(labels)
    joints = {key: markers[:, j].astype(float) for key, j in found.items()}
    estimated = False
    la, ra = joints.get(("left", "asis")), joints.get(("right", "asis"))
    back = None
    if ("left", "psis") in joints and ("right", "psis") in joints:
        back = (joints[("left", "psis")] + joints[("right", "psis")]) / 2
    elif ("mid", "sacrum") in joints:
        back = joints[("mid", "sacrum")]
    if la is not None and ra is not None and back is not None and             not (("left", "hip") in joints and ("right", "hip") in joints):
        mid = (la + ra) / 2
        width = np.linalg.norm(la - ra, axis=1, keepdims=True)
        lateral_l = _unit(la - ra)  # towards the left
        anterior = mid - back
        anterior = _unit(anterior - np.sum(anterior * lateral_l, axis=1, keepdims=True) * lateral_l)
        superior = np.cross(anterior, lateral_l)  # x forward, y left → z up
        for side, sign in (("left", 1.0), ("right", -1.0)):
            if (side, "hip") not in joints:
                joints[(side, "hip")] = mid + width * (-BELL_HJC["posterior"] * anterior
                                                       - BELL_HJC["inferior"] * superior
                                                       + sign * BELL_HJC["lateral"] * lateral_l)
                estimated = True
    segments: dict[str, list] = {"left": [], "right": [], "pelvis": []}
    for side in ("left", "right"):
        top = (side, "hip") if (side, "hip") in joints else (side, "asis")
        for a, b in LIMB_SEGMENTS:
            ka = top if a == "hip" else (side, a)
            kb = (side, b)
            if ka in joints and kb in joints:
                segments[side].append((ka, kb))
        if (side, "hip") in joints and (side, "asis") in joints:
            segments["pelvis"].append(((side, "asis"), (side, "hip")))
    ring = [k for k in (("left", "asis"), ("right", "asis"), ("right", "psis"), ("left", "psis")) if k in joints]
    if len(ring) == 4:
        segments["pelvis"] += [(ring[i], ring[(i + 1) % 4]) for i in range(4)]
    elif ("left", "asis") in joints and ("right", "asis") in joints:
        segments["pelvis"].append((("left", "asis"), ("right", "asis")))
        if ("mid", "sacrum") in joints:
            segments["pelvis"] += [(("left", "asis"), ("mid", "sacrum")), (("right", "asis"), ("mid", "sacrum"))]
    used = {p for segs in segments.values() for seg in segs for p in seg}
    for key in used:  # a joint with NaN samples (an estimated hip over a gap) is filled like a marker
        v = joints[key]
        if not np.isfinite(v).all():
            idx = np.arange(len(v))
            for c in range(3):
                ok = np.isfinite(v[:, c])
                v[:, c] = np.interp(idx, idx[ok], v[ok, c]) if ok.any() else 0.0
    figure = StickFigure({k: v for k, v in joints.items() if k in used}, segments, estimated)
    if len(segments["left"]) + len(segments["right"]) < 2:
        return None
    return figure


def _walked_in_place(pelvis: np.ndarray | None, figure: StickFigure | None) -> bool:
    """A treadmill walk: the pelvis stays within half a metre fore-aft while the feet swing more
    than 30 cm relative to it (standing still would not be a walk)."""
    if pelvis is None or figure is None or len(pelvis) < 2:
        return False
    if np.ptp(pelvis[:, 0]) >= 0.5:
        return False
    for side in ("left", "right"):
        for name in ("heel", "ankle", "toe"):
            foot = figure.joints.get((side, name))
            if foot is not None and np.ptp(foot[:, 0] - pelvis[:, 0]) > 0.3:
                return True
    return False


def _forces(recording: Recording, t: np.ndarray, shift: np.ndarray | None = None) -> dict:
    out = {}
    for side in ("left", "right"):
        g, c = recording.streams.get(f"grf_{side}"), recording.streams.get(f"cop_{side}")
        if g is None or c is None:
            continue
        force = _resample(g, t)[:, :3]
        cop = _resample(c, t)[:, :3]
        if shift is not None:
            cop = cop - shift
        out[side] = (cop, force)
    return out


def _channel(recording: Recording, stream: str, channel: str, t: np.ndarray) -> np.ndarray | None:
    s = recording.streams.get(stream)
    if s is None or channel not in s.channels:
        return None
    j = s.channels.index(channel)
    sub = Stream(s.name, s.data[:, [j]], [channel], s.rate_hz, s.units, s.frame, s.t0_s)
    return _resample(sub, t)[:, 0]


def capture_motion(recording: Recording, rate_hz: float = 50.0, kind: str = "capture") -> Motion:
    t = _clock(recording, ("pelvis_position", "markers"), rate_hz)
    m = Motion(time_s=t - t[0], kind=kind)
    ps = recording.streams.get("pelvis_position")
    if ps is not None:
        m.paths["pelvis"] = _resample(ps, t)[:, :3]
        m.readouts += [Readout(f"pelvis {a}", "mm", m.paths["pelvis"][:, i] * 1000.0, 0)
                       for i, a in enumerate(("anteroposterior x", "mediolateral y", "vertical z"))]
    m.markers, m.marker_labels = _markers(recording, t)
    m.figure = stick_figure(m.markers, m.marker_labels)
    m.treadmill = kind == "simulated" or _walked_in_place(m.paths.get("pelvis"), m.figure)
    m.forces = _forces(recording, t)
    for side, (_cop, force) in m.forces.items():
        m.readouts.append(Readout(f"vertical GRF, {side}", "N", force[:, 2], 0))
    for side, s in (("left", "l"), ("right", "r")):
        hip = _channel(recording, "joint_angles", f"hip_flexion_{s}", t)
        if hip is not None:
            m.readouts.append(Readout(f"hip flexion, {side}", "deg", np.rad2deg(hip), 1))
    return m


@dataclass(frozen=True)
class LegGeometry:
    """Lengths of the hanging leg (m), from ``gse.prosthesis.build_leg`` for the trial's prosthesis."""

    sensor_thickness_m: float
    build_height_m: float
    thigh_length_m: float
    shank_length_m: float
    ankle_height_m: float
    heel_x_m: float
    toe_x_m: float
    knee_free: bool
    knee_rotation: np.ndarray  # frame K in frame H


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _rz_batch(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((len(a), 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, -s, s, c, 1.0
    return R


def leg_polyline(flange: np.ndarray, geo: LegGeometry, hip: np.ndarray, knee: np.ndarray | None) -> np.ndarray:
    """(n, 7, 3) flange, sensor face, hip axis, knee, ankle, heel, toe from flange poses (n, 4, 4)."""
    p6, R6 = flange[:, :3, 3], flange[:, :3, :3]
    z6 = R6[:, :, 2]
    sensor = p6 + z6 * geo.sensor_thickness_m
    hip_p = p6 + z6 * (geo.sensor_thickness_m + geo.build_height_m)
    RH = R6 @ _rx(-np.pi / 2) @ _rz_batch(hip)  # frame H: x forward, y up the leg, z the hip axis

    def world(R, origin, p):
        return origin + np.einsum("nij,j->ni", R, p)

    knee_p = world(RH, hip_p, np.array([0.0, -geo.thigh_length_m, 0.0]))
    if geo.knee_free and knee is not None:
        RK = RH @ geo.knee_rotation @ _rz_batch(knee)  # frame K: +y down the shank
        sole = geo.shank_length_m + geo.ankle_height_m
        ankle = world(RK, knee_p, np.array([0.0, geo.shank_length_m, 0.0]))
        heel = world(RK, knee_p, np.array([geo.heel_x_m, sole, 0.0]))
        toe = world(RK, knee_p, np.array([geo.toe_x_m, sole, 0.0]))
    else:
        ya = -geo.thigh_length_m - geo.shank_length_m
        ankle = world(RH, hip_p, np.array([0.0, ya, 0.0]))
        heel = world(RH, hip_p, np.array([geo.heel_x_m, ya - geo.ankle_height_m, 0.0]))
        toe = world(RH, hip_p, np.array([geo.toe_x_m, ya - geo.ankle_height_m, 0.0]))
    return np.stack([p6, sensor, hip_p, knee_p, ankle, heel, toe], axis=1)


def simulated_motion(recording: Recording, *, column_height_m: float, geometry: LegGeometry | None,
                     rate_hz: float = 50.0) -> Motion:
    """The PTSR, its leg and the reference/tracked pelvic paths of a simulated trial."""
    from gse.robot import PTSR

    robot = PTSR()
    t = _clock(recording, ("robot_joint_positions", "pelvis_position"), rate_hz)
    m = Motion(time_s=t - t[0], kind="simulated", treadmill=True)
    qs = recording.streams.get("robot_joint_positions")
    if qs is None:
        return capture_motion(recording, rate_hz, kind="simulated")
    base = np.array([-robot.home_reach_m, 0.0, column_height_m])
    q = _resample(qs, t)[:, :6]
    frames = np.stack([robot.frames(qk) for qk in q])  # (n, 7, 4, 4) in the D-H base frame
    frames[:, :, :3, 3] += base
    foot = np.tile(np.array([base[0], base[1], 0.0]), (len(t), 1))[:, None, :]
    m.robot = np.concatenate([foot, frames[:, :, :3, 3]], axis=1)
    flange_p = frames[:, 6, :3, 3]
    m.paths["tracked"] = flange_p
    tracked = recording.streams.get("pelvis_position")
    offset = np.zeros(3)
    if tracked is not None:
        offset = np.mean(_resample(tracked, t)[:, :3] - flange_p, axis=0)
    ref = recording.streams.get("pelvis_position_reference")
    if ref is not None:
        m.paths["reference"] = _resample(ref, t)[:, :3] - offset
    else:
        qr = recording.streams.get("robot_joint_reference")
        if qr is not None:
            m.paths["reference"] = np.stack([robot.frames(qk)[6, :3, 3] for qk in _resample(qr, t)[:, :6]]) + base
    hip = _channel(recording, "joint_angles", "hip_flexion_l", t)
    knee = _channel(recording, "joint_angles", "knee_flexion_l", t)
    if geometry is not None:
        m.leg = leg_polyline(frames[:, 6], geometry, hip if hip is not None else np.zeros(len(t)), knee)
    m.forces = {side: f for side, f in _forces(recording, t).items()}
    err = None
    if "reference" in m.paths:
        err = (m.paths["reference"] - m.paths["tracked"]) * 1000.0
    for i, a in enumerate(("x", "y", "z")):
        m.readouts.append(Readout(f"pelvis {a}, tracked", "mm", (flange_p[:, i] + offset[i]) * 1000.0, 1))
        if err is not None:
            m.readouts.append(Readout(f"tracking error {a}", "mm", err[:, i], 2))
    if hip is not None:
        m.readouts.append(Readout("prosthetic hip angle", "deg", np.rad2deg(hip), 1))
    mom = _channel(recording, "joint_moments", "hip_flexion_moment_l", t)
    if mom is not None:
        m.readouts.append(Readout("prosthetic hip moment", "N·m", mom, 1))
    for side, (_cop, force) in m.forces.items():
        m.readouts.append(Readout(f"vertical GRF, {side} (prosthetic)" if side == "left" else f"vertical GRF, {side}",
                                  "N", force[:, 2], 0))
    for stream, chans, unit in (("interface_force", ("fx", "fy", "fz"), "N"), ("interface_torque", ("tx", "ty", "tz"), "N·m")):
        for c in chans:
            v = _channel(recording, stream, c, t)
            if v is not None:
                m.readouts.append(Readout(f"interface {c}", unit, v, 1))
    return m


def leg_geometry(hip_entry: dict, *, leg_length_m: float | None, knee_free: bool | None = None) -> LegGeometry | None:
    """Leg lengths for a hip prosthesis catalogue entry (the trial's), with the tests' 3R60 knee and 1C10 foot."""
    from gse.catalogue import prosthesis
    from gse.errors import GSEError
    from gse.prosthesis import build_leg, knee_placement, sim_value
    from gse.robot import PTSR

    try:
        knee, foot = prosthesis("ottobock-3r60"), prosthesis("ottobock-1c10")
        leg = build_leg(hip_entry, knee, foot, leg_length_m=leg_length_m, knee_free=knee_free)
    except (GSEError, KeyError, TypeError, ValueError):
        return None
    return LegGeometry(sensor_thickness_m=PTSR().sensor_thickness_m, build_height_m=leg.build_height_m,
                       thigh_length_m=leg.thigh_length_m, shank_length_m=leg.shank_length_m,
                       ankle_height_m=leg.ankle_height_m, heel_x_m=float(sim_value(foot, "heel_x_m")),
                       toe_x_m=float(sim_value(foot, "toe_x_m")), knee_free=leg.knee_free,
                       knee_rotation=knee_placement(leg).rotation.copy())
