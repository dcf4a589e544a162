"""The full gait analysis of one recording: events, cycles, spatiotemporal parameters, symmetry."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gse.errors import GSEError, NoGaitError
from gse.gait._cycles import QUANTITIES, CycleBand, GaitCycle, _band, gait_cycles, loaded_cycles, quantity_signal
from gse.gait._events import DEFAULT_THRESHOLD_N, detect_events, is_lab_capture, lab_events, marker_label
from gse.gait._kinematics import marker_joint_angles
from gse.gait._symmetry import DEFAULT_SUMMARY, SymmetryResult, cycle_symmetry, segment_summary
from gse.recording import SIDE_SUFFIX, SIDES, GaitEvent, Recording

# GSE paper III-A: a capture can drive the robot when, over its cycles, the mean |SI| of the
# hip-angle range is below 20 % and that of the knee-angle range at most 15 %.
HIP_SI_LIMIT_PERCENT = 20.0
KNEE_SI_LIMIT_PERCENT = 15.0

MEAN_SI_DEFINITION = ("mean over the analysed parameters (whole-cycle entries of 'symmetry') "
                      "of each parameter's mean |SI| across paired cycles")

_OVERGROUND_MIN_TRAVEL_M = 1.0


@dataclass
class GaitAnalysis:
    events: list[GaitEvent]
    gait_cycles: dict[str, list[GaitCycle]]
    cycles: dict[str, dict[str, CycleBand]]  # cycles[quantity][side]
    spatiotemporal: dict
    grf: dict
    symmetry: list[SymmetryResult]
    phase_symmetry: list[SymmetryResult]
    suitable: bool | None
    suitability: dict
    mean_si_percent: float | None
    notes: list[str] = field(default_factory=list)
    no_cycle_reason: str | None = None  # set when the recording holds no complete gait cycle
    plate_contacts: list[dict] = field(default_factory=list)
    file_event_offsets: list[dict] = field(default_factory=list)
    # the sagittal joint angles the capture gives per side (its joint_angles stream, or from markers):
    # what a knee or foot prosthesis on the rig needs to replay the residual thigh or shank
    joint_angles: dict[str, list[str]] = field(default_factory=dict)

    def band(self, quantity: str, side: str) -> CycleBand | None:
        return self.cycles.get(quantity, {}).get(side)

    def si(self, parameter: str, phase: str | None = None) -> SymmetryResult | None:
        pool = self.symmetry if phase is None else self.phase_symmetry
        return next((s for s in pool if s.parameter == parameter and s.phase == phase), None)

    def to_dict(self) -> dict:
        """The INTERFACE.md ``/trials/{id}/analysis`` document (plain JSON types, null for NaN)."""
        return {
            "events": [{"side": e.side, "heel_strike_s": _round(e.heel_strike_s), "toe_off_s": _round(e.toe_off_s),
                        "source": e.source} for e in self.events],
            "cycles": {side: len(self.gait_cycles.get(side, [])) for side in ("left", "right")},
            "spatiotemporal": self.spatiotemporal,
            "grf": self.grf,
            "symmetry": [s.to_dict() for s in self.symmetry],
            "phase_symmetry": [s.to_dict() for s in self.phase_symmetry],
            "mean_si_percent": self.mean_si_percent,
            "mean_si_definition": MEAN_SI_DEFINITION,
            "suitable": self.suitable,
            "suitability": self.suitability,
            "notes": list(self.notes),
            "no_cycle_reason": self.no_cycle_reason,
            "plate_contacts": list(self.plate_contacts),
            "file_event_offsets": list(self.file_event_offsets),
            "joint_angles": {side: list(v) for side, v in self.joint_angles.items()},
        }


def analyze(recording: Recording, subject_mass_kg: float | None = None, *,
            threshold_n: float = DEFAULT_THRESHOLD_N) -> GaitAnalysis:
    """Analyse one recording. A recording without a complete gait cycle (a static trial, jumps, one
    stance per foot, no force and no events) gives an analysis with zero cycles and
    ``no_cycle_reason`` saying why, not an error."""
    out = _analyze(recording, subject_mass_kg, threshold_n)
    out.joint_angles = joint_angle_sides(recording)
    return out


def joint_angle_sides(recording: Recording) -> dict[str, list[str]]:
    """Per side, the sagittal angles (hip_flexion, knee_flexion, ankle_dorsiflexion) the recording gives."""
    ja = recording.streams.get("joint_angles")
    if ja is None or not any(ja.has(f"hip_flexion_{SIDE_SUFFIX[s]}") for s in SIDES):
        try:
            ja = marker_joint_angles(recording) or ja
        except (GSEError, ValueError, KeyError, IndexError):
            pass
    out = {}
    for side in SIDES:
        names = [n for n in ("hip_flexion", "knee_flexion", "ankle_dorsiflexion")
                 if ja is not None and ja.has(f"{n}_{SIDE_SUFFIX[side]}")]
        out[side] = names
    return out


def _analyze(recording: Recording, subject_mass_kg: float | None, threshold_n: float) -> GaitAnalysis:
    mass = subject_mass_kg if subject_mass_kg is not None else recording.meta.get("subject_mass_kg")
    mass = float(mass) if mass else None
    notes: list[str] = []
    contacts, offsets = [], []
    try:
        if is_lab_capture(recording):
            found = lab_events(recording, threshold_n=threshold_n)
            events, contacts, offsets = found.events, found.plate_contacts, found.file_event_offsets
            notes += found.notes
        else:
            events = detect_events(recording, threshold_n=threshold_n)
    except NoGaitError as exc:
        return _no_cycles([], f"no gait cycle: {exc}", notes, contacts, offsets)
    cycles = gait_cycles(events)
    if not any(cycles.values()):
        counts = {s: sum(1 for e in events if e.side == s) for s in SIDES}
        return _no_cycles(events, (
            f"no complete gait cycle: found {len(events)} stances (right {counts['right']}, "
            f"left {counts['left']}, unassigned {len(events) - counts['right'] - counts['left']}); "
            "a cycle needs two consecutive heel strikes of the same foot"), notes, contacts, offsets)
    together = _feet_together([e for e in events if e.source == "plate"])
    if together:
        return _no_cycles(events, f"no gait cycle: {together}", notes, contacts, offsets)
    notes: list[str] = []
    if not recording.has("joint_angles"):
        derived = marker_joint_angles(recording)
        if derived is not None:
            recording = Recording(dict(recording.streams, joint_angles=derived), recording.events,
                                  recording.meta, recording.notes)
            notes.append("joint angles computed from markers (sagittal plane of the pelvis; "
                         "ranges are exact, absolute values carry a marker-placement offset)")
    if any(e.side is None for e in events):
        notes.append("some stances could not be given a side (unassigned plate and no foot markers)")

    signals: dict[str, dict[str, tuple]] = {}
    bands: dict[str, dict[str, CycleBand]] = {}
    for q in QUANTITIES:
        for side in SIDES:
            sig = quantity_signal(recording, q, side, threshold_n=threshold_n)
            if sig is None:
                continue
            signals.setdefault(q, {})[side] = sig
            if cycles[side]:
                # force bands over the strides the plates measured (overground, the others read zero)
                cs = loaded_cycles(sig[0], sig[1], cycles[side], threshold_n) if q == "grf_vertical" else cycles[side]
                bands.setdefault(q, {})[side] = _band(q, side, sig, cs)

    symmetry = []
    for q, by_side in signals.items():
        if len(by_side) == 2:
            summary = DEFAULT_SUMMARY[q.rsplit("_", 1)[1]]
            symmetry.append(cycle_symmetry(q, summary, {s: v[:2] for s, v in by_side.items()}, cycles))
    phase_symmetry = []
    if len(signals.get("hip_angle", {})) == 2:
        hip = {s: v[:2] for s, v in signals["hip_angle"].items()}
        phase_symmetry = [cycle_symmetry("hip_angle", "range", hip, cycles, phase)
                          for phase in ("stance", "swing")]

    suitable, suitability = _suitability(symmetry)
    finite = [s.abs_mean for s in symmetry if np.isfinite(s.abs_mean)]
    mean_si = float(np.mean(finite)) if finite else None
    return GaitAnalysis(events, cycles, bands, _spatiotemporal(recording, events, cycles),
                        _grf_summary(bands.get("grf_vertical", {}), cycles, mass), symmetry,
                        phase_symmetry, suitable, suitability, mean_si, notes,
                        plate_contacts=contacts, file_event_offsets=offsets)


def _no_cycles(events, reason: str, notes, contacts, offsets) -> GaitAnalysis:
    unused = {}
    for c in contacts:
        if not c.get("used"):
            unused[c.get("reason")] = unused.get(c.get("reason"), 0) + 1
    if unused:
        reason += "; plate contacts not used: " + ", ".join(f"{n} {why}" for why, n in unused.items())
    kin = next((n for n in notes if n.startswith("no kinematic events: ")), None)
    if kin:
        reason += "; " + kin
    return GaitAnalysis(events, {"right": [], "left": []}, {}, {}, {}, [], [], None,
                        {"reason": reason}, None, notes + [reason], no_cycle_reason=reason,
                        plate_contacts=contacts, file_event_offsets=offsets)


def _feet_together(events: list[GaitEvent]) -> str | None:
    """Walking never lands both feet at once; jumping does. Returns the reason when most do."""
    right = [e.heel_strike_s for e in events if e.side == "right" and e.heel_strike_s is not None]
    left = [e.heel_strike_s for e in events if e.side == "left" and e.heel_strike_s is not None]
    if len(right) < 2 or len(left) < 2:
        return None
    close = sum(1 for t in right if min(abs(t - u) for u in left) < 0.08)
    if close >= 0.5 * len(right):
        return (f"{close} of {len(right)} right heel strikes land within 80 ms of a left one: both feet strike "
                "together (jumping or hopping), not walking")
    return None


def _suitability(symmetry: list[SymmetryResult]) -> tuple[bool | None, dict]:
    by = {s.parameter: s for s in symmetry}
    hip = by["hip_angle"].abs_mean if "hip_angle" in by else float("nan")
    knee = by["knee_angle"].abs_mean if "knee_angle" in by else float("nan")
    doc = {"hip_angle_si_percent": _num(hip), "knee_angle_si_percent": _num(knee),
           "hip_limit_percent": HIP_SI_LIMIT_PERCENT, "knee_limit_percent": KNEE_SI_LIMIT_PERCENT,
           "rule": "mean |SI| of the hip-angle range < 20 % and of the knee-angle range <= 15 %"}
    verdict = suitable_for_robot(hip, knee)
    if verdict is None:
        doc["reason"] = "needs hip and knee angles on both sides over paired cycles"
    return verdict, doc


def suitable_for_robot(hip_si_abs_percent: float | None, knee_si_abs_percent: float | None) -> bool | None:
    """The paper's suitability rule for replaying a capture on the robot: mean |SI| of the hip-angle
    range < 20 % and of the knee-angle range <= 15 %; None when either is unknown."""
    if hip_si_abs_percent is None or knee_si_abs_percent is None:
        return None
    if not (np.isfinite(hip_si_abs_percent) and np.isfinite(knee_si_abs_percent)):
        return None
    return bool(hip_si_abs_percent < HIP_SI_LIMIT_PERCENT and knee_si_abs_percent <= KNEE_SI_LIMIT_PERCENT)


def _spatiotemporal(recording: Recording, events: list[GaitEvent], cycles: dict[str, list[GaitCycle]]) -> dict:
    all_cycles = [c for cs in cycles.values() for c in cs]
    stride = np.array([c.duration_s for c in all_cycles])
    stride_time = float(stride.mean())
    st = {
        "cadence_steps_per_min": _num(120.0 / stride_time),
        "stride_time_s": _num(stride_time),
        "stride_time_sd_s": _num(stride.std(ddof=1)) if stride.size > 1 else None,
        "stance_percent": {},
        "swing_percent": {},
    }
    for side in ("left", "right"):
        p = [c.stance_percent for c in cycles[side] if c.stance_percent is not None]
        st["stance_percent"][side] = _num(np.mean(p)) if p else None
        st["swing_percent"][side] = _num(100.0 - np.mean(p)) if p else None
    steps = _step_lengths(recording, events)
    if steps:
        st["step_length_m"] = {side: _num(np.mean(v)) if len(v) else None for side, v in steps.items()}
        if all(len(v) for v in steps.values()):
            st["stride_length_m"] = _num(np.mean(steps["left"]) + np.mean(steps["right"]))
    widths = _step_widths(recording, events)
    if widths is not None and widths.size:
        st["step_width_m"] = _num(np.mean(widths))
    ds = _double_support(events, cycles)
    if any(v is not None for v in ds.values()):
        st["double_support_percent"] = ds
    excursion = _pelvis_excursion(recording, cycles)
    if excursion is not None:
        st["pelvis_excursion_m"] = excursion
    speed = recording.meta.get("speed_mps")
    if speed is not None:
        st["speed_mps"] = float(speed)
    elif st.get("stride_length_m") is not None:
        st["speed_mps"] = _num(st["stride_length_m"] / stride_time)
    return st


def _pelvis_excursion(recording: Recording, cycles: dict[str, list[GaitCycle]]) -> dict | None:
    """Peak-to-peak travel of the pelvis centre within a stride, averaged over strides."""
    if not recording.has("pelvis_position"):
        return None
    pelvis = recording.stream("pelvis_position")
    strides = cycles["right"] or cycles["left"]
    starts = np.array([c.start_s for c in strides])
    ends = np.array([c.end_s for c in strides])
    out = {}
    for axis, name in (("x", "anteroposterior"), ("y", "mediolateral"), ("z", "vertical")):
        if not pelvis.has(axis):
            continue
        pp = segment_summary(pelvis.time, pelvis.channel(axis), starts, ends, "range")
        out[name] = _num(np.nanmean(pp)) if np.isfinite(pp).any() else None
    return out


def _step_lengths(recording: Recording, events: list[GaitEvent]) -> dict[str, np.ndarray] | None:
    """Distance along the walking direction from the trailing to the leading heel at each heel strike."""
    labels = {side: marker_label(recording, side, "heel") for side in SIDES}
    if None in labels.values():
        return None
    t = recording.stream("markers").time
    heel = {side: recording.marker(labels[side])[:, :2] for side in SIDES}
    direction = _walking_direction(heel)
    along = {side: heel[side] @ direction for side in SIDES}
    out = {}
    for side, other in (("right", "left"), ("left", "right")):
        hs = np.array([e.heel_strike_s for e in events if e.side == side and e.heel_strike_s is not None])
        d = np.interp(hs, t, along[side], left=np.nan, right=np.nan) - \
            np.interp(hs, t, along[other], left=np.nan, right=np.nan)
        out[side] = d[np.isfinite(d)]
    return out


def _foot_points(recording: Recording) -> tuple[dict[str, np.ndarray], str] | None:
    """Per side the heel marker's path (the ankle marker's where a heel is missing) in the ground plane."""
    for part in ("heel", "ankle"):
        labels = {side: marker_label(recording, side, part) for side in SIDES}
        if None not in labels.values():
            return {side: recording.marker(labels[side])[:, :2] for side in SIDES}, part
    return None


def _step_widths(recording: Recording, events: list[GaitEvent]) -> np.ndarray | None:
    """Step width at each heel strike: the distance across the walking direction between the striking
    foot's heel (ankle) marker and the other foot's, in the ground plane (m); None without those markers."""
    found = _foot_points(recording)
    if found is None or not recording.has("markers"):
        return None
    feet, _part = found
    t = recording.stream("markers").time
    fwd = _walking_direction(feet)
    across = np.array([-fwd[1], fwd[0]])
    side_of = {side: feet[side] @ across for side in SIDES}
    out = []
    for side, other in (("right", "left"), ("left", "right")):
        hs = np.array([e.heel_strike_s for e in events if e.side == side and e.heel_strike_s is not None])
        if hs.size == 0:
            continue
        d = np.interp(hs, t, side_of[side], left=np.nan, right=np.nan) - \
            np.interp(hs, t, side_of[other], left=np.nan, right=np.nan)
        out.append(np.abs(d[np.isfinite(d)]))
    return np.concatenate(out) if out else np.empty(0)


def _double_support(events: list[GaitEvent], cycles: dict[str, list[GaitCycle]]) -> dict[str, float | None]:
    """Per side, the mean share of its gait cycle with both feet on the ground (%): from its heel strike
    to the other foot's toe off, plus from the other foot's heel strike to its own toe off. Only cycles
    whose four events are all known count."""
    out = {}
    for side, other in (("right", "left"), ("left", "right")):
        off = np.array(sorted(e.toe_off_s for e in events if e.side == other and e.toe_off_s is not None))
        on = np.array(sorted(e.heel_strike_s for e in events if e.side == other and e.heel_strike_s is not None))
        shares = []
        for c in cycles.get(side, []):
            if c.toe_off_s is None:
                continue
            first_off = off[(off > c.start_s) & (off < c.toe_off_s)]
            other_on = on[(on > c.start_s) & (on < c.toe_off_s)]
            if first_off.size != 1 or other_on.size != 1 or not first_off[0] < other_on[0]:
                continue
            both = (first_off[0] - c.start_s) + (c.toe_off_s - other_on[0])
            shares.append(100.0 * both / c.duration_s)
        out[side] = _num(np.mean(shares)) if shares else None
    return out


def _walking_direction(heel: dict[str, np.ndarray]) -> np.ndarray:
    """Unit vector of travel overground; +x (the lab's forward axis) on a treadmill."""
    mid = 0.5 * (heel["right"] + heel["left"])
    ok = np.flatnonzero(np.isfinite(mid).all(axis=1))
    if ok.size >= 2:
        travel = mid[ok[-1]] - mid[ok[0]]
        if np.hypot(*travel) >= _OVERGROUND_MIN_TRAVEL_M:
            return travel / np.hypot(*travel)
    return np.array([1.0, 0.0])


def _grf_summary(bands: dict[str, CycleBand], cycles: dict[str, list[GaitCycle]], mass: float | None) -> dict:
    """Per side: the two humps and the valley of vertical GRF in stance, in N and N/kg.

    First peak: the maximum over the first half of stance; second: over the second half; valley:
    the minimum between them (on the 0–100 % curves).
    """
    out = {}
    pct = np.arange(101)
    for side, band in bands.items():
        if band.n == 0:
            continue
        curves = band.curves
        stance = np.array([np.nan if c.stance_percent is None else c.stance_percent for c in band.cycles])
        d = {"peak_n": _num(curves.max(axis=1).mean()), "n_cycles": int(band.n)}
        ok = np.isfinite(stance)
        if ok.any():
            c, end = curves[ok], np.floor(stance[ok])[:, None]
            half = np.maximum(end // 2, 1)
            first = np.where(pct <= half, c, -np.inf)
            second = np.where((pct >= half) & (pct <= end), c, -np.inf)
            i1, i2 = first.argmax(axis=1)[:, None], second.argmax(axis=1)[:, None]
            between = np.where((pct >= i1) & (pct <= i2), c, np.inf)
            d.update(first_peak_n=_num(first.max(axis=1).mean()), second_peak_n=_num(second.max(axis=1).mean()),
                     valley_n=_num(between.min(axis=1).mean()))
        else:
            d.update(first_peak_n=None, second_peak_n=None, valley_n=None)
        if mass:
            for k in ("peak", "first_peak", "second_peak", "valley"):
                d[f"{k}_n_per_kg"] = None if d[f"{k}_n"] is None else d[f"{k}_n"] / mass
        out[side] = d
    return out


def _mean(v: list[float]) -> float | None:
    return _num(np.mean(v)) if v else None


def _num(v) -> float | None:
    v = float(v)
    return v if np.isfinite(v) else None


def _round(v: float | None) -> float | None:
    return None if v is None else round(float(v), 4)
