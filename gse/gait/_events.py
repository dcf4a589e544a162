"""Gait events (heel strike, toe off) from vertical ground reaction force, or from the file itself.

Contact is ``fz > threshold_n``. Two duration rules then clean the contact mask:

1. a contact shorter than ``min_stance_s`` is dropped (force-plate noise and small swing-phase
   crossings of the threshold, which real files have);
2. a gap shorter than ``min_swing_s`` between two contacts is filled (a stance that dips below
   the threshold for a moment).

A contact touching the first or last sample is a stance cut off by the file: its missing edge is
``None``. Such a piece is kept only if its peak looks like a stance (see ``_keep_edge_runs``).
Edge times are interpolated linearly between the two samples that bracket the threshold.
"""

from __future__ import annotations

import warnings

import re
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from gse.errors import GaitDataError, NoGaitError
from gse.recording import SIDES, GaitEvent, Recording, Stream

DEFAULT_THRESHOLD_N = 20.0
DEFAULT_MIN_STANCE_S = 0.2
DEFAULT_MIN_SWING_S = 0.1


@dataclass
class _Plate:
    """One vertical-force signal: an assigned foot (grf_right/grf_left) or an unassigned plate."""

    name: str
    time: np.ndarray
    fz: np.ndarray
    cop: np.ndarray | None  # (n, 3) or None
    side: str | None  # None: decided per contact from the foot markers


@dataclass
class _Contact:
    plate: _Plate
    i_on: int  # first sample in contact
    i_off: int  # last sample in contact
    heel_strike_s: float | None
    toe_off_s: float | None
    side: str | None


def detect_events(recording: Recording, threshold_n: float = DEFAULT_THRESHOLD_N,
                  min_stance_s: float = DEFAULT_MIN_STANCE_S, min_swing_s: float = DEFAULT_MIN_SWING_S,
                  source: str = "auto") -> list[GaitEvent]:
    """One :class:`GaitEvent` per stance, sorted by time (seconds from the file's first sample).

    ``source``: ``"file"`` uses ``recording.events`` (e.g. the benchmark's gc files), ``"grf"``
    detects from vertical force, ``"auto"`` prefers the file's events when it has any, except for a
    lab capture (a C3D with plates or an EVENT section), where :func:`lab_events` decides: the plates
    first, then kinematics, then the file's own events.
    """
    if source not in ("auto", "file", "grf"):
        raise GaitDataError(f"event source must be 'auto', 'file' or 'grf', got {source!r}")
    if source == "auto" and is_lab_capture(recording):
        return lab_events(recording, threshold_n, min_stance_s, min_swing_s).events
    if source in ("auto", "file") and recording.events:
        return sorted((GaitEvent(e.side, e.heel_strike_s, e.toe_off_s, e.source or "file")
                       for e in recording.events),
                      key=_event_time)
    if source == "file":
        raise NoGaitError("the recording carries no gait events of its own")
    if not (threshold_n > 0 and min_stance_s >= 0 and min_swing_s >= 0):
        raise GaitDataError("threshold_n must be positive and the minimum durations non-negative")
    return [GaitEvent(c.side, c.heel_strike_s, c.toe_off_s, "plate")
            for c in _contacts(recording, threshold_n, min_stance_s, min_swing_s)]


def side_vertical_force(recording: Recording, side: str, threshold_n: float = DEFAULT_THRESHOLD_N,
                        min_stance_s: float = DEFAULT_MIN_STANCE_S,
                        min_swing_s: float = DEFAULT_MIN_SWING_S) -> tuple[np.ndarray, np.ndarray] | None:
    """(time, fz) of one foot: its own stream, or the unassigned plates' force during its contacts."""
    f = side_plate_force(recording, side, ("fz",), threshold_n, min_stance_s, min_swing_s)
    return None if f is None else (f[0], f[1][:, 0])


def side_plate_force(recording: Recording, side: str, channels: tuple[str, ...] = ("fz",),
                     threshold_n: float = DEFAULT_THRESHOLD_N, min_stance_s: float = DEFAULT_MIN_STANCE_S,
                     min_swing_s: float = DEFAULT_MIN_SWING_S) -> tuple[np.ndarray, np.ndarray] | None:
    """(time, (n, len(channels))) of one foot: its own ``grf_<side>`` stream's channels, or the
    unassigned plates' during that foot's contacts (the contacts the vertical force is cut at),
    resampled onto the finest plate's clock (plates can differ in rate). None when there is no such
    force, or a plate the foot stood on lacks a channel."""
    own = recording.streams.get(f"grf_{side}")
    if own is not None and all(own.has(c) for c in channels):
        return own.time, own.columns(list(channels))
    plates = [p for p in _plates(recording) if p.side is None]
    if not plates:
        return None
    contacts = [c for c in _contacts(recording, threshold_n, min_stance_s, min_swing_s)
                if c.side == side and c.plate.side is None]
    if not contacts:
        return None
    base = max(plates, key=lambda p: p.time.size)
    out = np.zeros((base.time.size, len(channels)))
    per_plate: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # a plate's (time, channels), read once
    for c in contacts:
        if c.plate.name not in per_plate:
            stream = recording.stream(c.plate.name)
            if not all(stream.has(k) for k in channels):
                return None
            per_plate[c.plate.name] = (stream.time, np.nan_to_num(stream.columns(list(channels))))
        t_plate, values = per_plate[c.plate.name]
        lo, hi = c.plate.time[c.i_on], c.plate.time[c.i_off]
        sel = (base.time >= lo) & (base.time <= hi)
        for k in range(len(channels)):
            out[sel, k] += np.interp(base.time[sel], t_plate, values[:, k])
    return base.time, out


def _event_time(e: GaitEvent) -> float:
    t = e.heel_strike_s if e.heel_strike_s is not None else e.toe_off_s
    return -np.inf if t is None else t


def _plates(recording: Recording) -> list[_Plate]:
    explicit = recording.meta.get("plate_sides") or {}
    plates = []
    for name, stream in recording.streams.items():
        if not name.startswith("grf_") or name.startswith("grf_moment") or not stream.has("fz"):
            continue
        suffix = name[len("grf_"):]
        side = suffix if suffix in SIDES else explicit.get(name) or _side_from_name(suffix)
        cop_stream = recording.streams.get(f"cop_{suffix}")
        cop = _aligned_cop(cop_stream, stream) if cop_stream is not None else None
        plates.append(_Plate(name, stream.time, stream.channel("fz"), cop, side))
    return plates


def _side_from_name(suffix: str) -> str | None:
    s = suffix.lower()
    if re.search(r"(^|_)(r|right)$", s):
        return "right"
    if re.search(r"(^|_)(l|left)$", s):
        return "left"
    return None


def _aligned_cop(cop: Stream, force: Stream) -> np.ndarray | None:
    if not all(cop.has(c) for c in ("x", "y")):
        return None
    xy = cop.columns(["x", "y"])
    if cop.n_samples == force.n_samples and cop.rate_hz == force.rate_hz and cop.t0_s == force.t0_s:
        return xy
    return np.column_stack([np.interp(force.time, cop.time, xy[:, k]) for k in range(2)])


def _contacts(recording: Recording, threshold_n: float, min_stance_s: float,
              min_swing_s: float) -> list[_Contact]:
    plates = _plates(recording)
    if not plates:
        raise NoGaitError("the recording has neither vertical ground reaction force "
                          "(grf_right/grf_left or force plates with an fz channel) nor gait events")
    contacts: list[_Contact] = []
    for plate in plates:
        contacts.extend(_plate_contacts(plate, threshold_n, min_stance_s, min_swing_s))
    undecided = [c for c in contacts if c.side is None]
    if undecided:
        _sides_from_markers(recording, undecided)
    contacts.sort(key=lambda c: c.plate.time[c.i_on])
    return contacts


def _plate_contacts(plate: _Plate, threshold_n: float, min_stance_s: float,
                    min_swing_s: float) -> list[_Contact]:
    f = plate.fz
    n = f.size
    if n < 2:
        return []
    rate = (n - 1) / (plate.time[-1] - plate.time[0]) if plate.time[-1] > plate.time[0] else np.inf
    on = np.nan_to_num(f, nan=-np.inf) > threshold_n
    starts, ends = _runs(on)  # ends exclusive
    if starts.size == 0:
        return []
    keep = (ends - starts) >= min_stance_s * rate
    keep |= ((starts == 0) | (ends == n))  # judged below by their peak, not their length
    starts, ends = starts[keep], ends[keep]
    if starts.size > 1:  # fill short gaps between contacts
        gap_short = (starts[1:] - ends[:-1]) < min_swing_s * rate
        if gap_short.any():
            first = np.concatenate([[True], ~gap_short])
            last = np.concatenate([~gap_short, [True]])
            starts, ends = starts[first], ends[last]
    starts, ends = _keep_edge_runs(f, starts, ends, n, threshold_n, min_stance_s * rate)

    out = []
    t = plate.time
    for s, e in zip(starts.tolist(), ends.tolist()):
        hs = None if s == 0 else _crossing(t, f, s - 1, s, threshold_n)
        to = None if e == n else _crossing(t, f, e - 1, e, threshold_n)
        out.append(_Contact(plate, s, e - 1, hs, to, plate.side))
    return out


def _runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d = np.diff(np.concatenate([[0], mask.view(np.int8), [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def _keep_edge_runs(f, starts, ends, n, threshold_n, min_len):
    """Drop a piece cut off by the file's edge unless it looks like part of a stance.

    A piece as long as a stance is kept; a shorter one needs a peak of at least a third of the
    median peak of the complete stances (ten times the threshold when there are none).
    """
    if starts.size == 0:
        return starts, ends
    peaks = run_maxima(f, starts, ends)
    edge = (starts == 0) | (ends == n)
    full = ~edge
    ref = 0.33 * np.median(peaks[full]) if full.any() else 10.0 * threshold_n
    keep = full | ((ends - starts) >= min_len) | (peaks >= ref)
    return starts[keep], ends[keep]


def run_maxima(x: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """max of x[starts[k]:ends[k]] for each k (NaN ignored; runs non-empty)."""
    idx = np.column_stack([starts, ends]).ravel()
    padded = np.concatenate([x, [np.nan]])
    return np.fmax.reduceat(padded, idx)[::2]


def run_minima(x: np.ndarray, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    idx = np.column_stack([starts, ends]).ravel()
    padded = np.concatenate([x, [np.nan]])
    return np.fmin.reduceat(padded, idx)[::2]


def _crossing(t: np.ndarray, f: np.ndarray, i0: int, i1: int, level: float) -> float:
    f0, f1 = f[i0], f[i1]
    if not (np.isfinite(f0) and np.isfinite(f1)) or f1 == f0:
        return float(t[i1] if f1 > level else t[i0])
    w = (level - f0) / (f1 - f0)
    return float(t[i0] + min(max(w, 0.0), 1.0) * (t[i1] - t[i0]))


def _sides_from_markers(recording: Recording, contacts: list[_Contact]) -> None:
    """Give each unassigned contact the side of the foot nearest its centre of pressure."""
    feet = {side: _foot_marker(recording, side) for side in SIDES}
    if any(v is None for v in feet.values()):
        return
    markers = recording.stream("markers")
    for c in contacts:
        cop = c.plate.cop
        if cop is None:
            continue
        i0 = c.i_on + (c.i_off - c.i_on) // 4
        i1 = c.i_off - (c.i_off - c.i_on) // 4 + 1
        t = c.plate.time[i0:i1]
        p = cop[i0:i1]
        dist = {}
        for side, foot in feet.items():
            fx = np.interp(t, markers.time, foot[:, 0], left=np.nan, right=np.nan)
            fy = np.interp(t, markers.time, foot[:, 1], left=np.nan, right=np.nan)
            dist[side] = np.nanmean(np.hypot(p[:, 0] - fx, p[:, 1] - fy)) if np.isfinite(fx).any() else np.inf
        if np.isfinite(dist["right"]) or np.isfinite(dist["left"]):
            c.side = min(dist, key=dist.get)


_PARTS = {"heel": re.compile(r"(hee|cal)"), "toe": re.compile(r"(toe|mt[p15]|meta)"),
          "knee": re.compile(r"(kne|lfe|lep)"), "ankle": re.compile(r"(ank|mal|lma)"),
          "asis": re.compile(r"asi"), "psis": re.compile(r"psi")}


def marker_label(recording: Recording, side: str, part: str) -> str | None:
    """The label of a side's marker for ``part`` (heel, toe, knee, ankle, asis, psis), if any.

    Accepts the usual spellings: RHEE, R.Heel, R_Heel, RightHeel, HeelR, RCAL; RTOE, R.Toe.Tip, R.MT5;
    RKNE, R.Knee; RANK, R.Ankle; RASI, R.ASIS; RPSI, R.PSIS. A toe label naming the toe is preferred
    to a metatarsal one.
    """
    return _marker_label(tuple(recording.marker_labels()), side, part)


@lru_cache(maxsize=512)
def _marker_label(labels: tuple[str, ...], side: str, part: str) -> str | None:
    pattern = _PARTS[part]
    found = []
    for label in labels:
        norm = re.sub(r"[^a-z0-9]", "", label.lower())
        for token in (side, side[0]):
            if norm.startswith(token) and pattern.match(norm[len(token):]):
                found.append((label, norm[len(token):]))
                break
            if norm.endswith(token) and pattern.match(norm[: -len(token)]):
                found.append((label, norm[: -len(token)]))
                break
    if not found:
        return None
    if part == "toe":
        found.sort(key=lambda lr: "toe" not in lr[1])
    return found[0][0]


def _foot_marker(recording: Recording, side: str) -> np.ndarray | None:
    """A foot's reference point in the ground plane: mid heel–toe, or the heel alone; without either,
    the mean of the side's lowest markers (labels such as ``RFT1``, ``r met``, ``RD``)."""
    heel = marker_label(recording, side, "heel")
    if heel is None:
        return _lowest_markers(recording, side)
    p = recording.marker(heel)
    toe = marker_label(recording, side, "toe")
    if toe is not None:
        q = recording.marker(toe)
        p = np.where(np.isfinite(q), 0.5 * (p + q), p)
    return p


# --- real lab files: plates as the truth, kinematics off the plates, the file's own events last ---

KINEMATIC_MATCH_S = 0.25  # a kinematic event this close to a plate event of the same foot is the same one


@dataclass
class LabEvents:
    """Events of a lab capture with their provenance, and what was reported rather than used."""

    events: list[GaitEvent]
    plate_contacts: list[dict]  # one per contact found on a plate: plate, side, times, used / why not
    notes: list[str]
    file_event_offsets: list[dict]  # each file event against the nearest detected event of its kind/side


def is_lab_capture(recording: Recording) -> bool:
    """A recording read from a lab's C3D file (its reader says how it mapped the lab frame)."""
    return "lab_frame" in recording.meta


def lab_events(recording: Recording, threshold_n: float = DEFAULT_THRESHOLD_N,
               min_stance_s: float = DEFAULT_MIN_STANCE_S, min_swing_s: float = DEFAULT_MIN_SWING_S) -> LabEvents:
    """Plate contacts (strike and toe-off at the ``threshold_n`` crossings) where a foot is on a plate;
    Zeni et al. (2008) marker events for the strides off the plates; the file's events where neither
    can be had. Plates touched by two feet or cut off by the trial's edge are reported, not used."""
    notes: list[str] = []
    reported: list[dict] = []
    marks: list[tuple[str, str, float, str]] = []  # side, strike|off, time, source
    plates = _plates(recording)
    corners = {p.get("stream"): p.get("corners_m") for p in recording.meta.get("force_plates", [])}
    feet = {side: _foot_marker(recording, side) for side in SIDES}
    have_feet = all(v is not None for v in feet.values())
    for plate in plates:
        for c in _plate_contacts(plate, threshold_n, min_stance_s, min_swing_s):
            row = {"plate": plate.name, "side": plate.side, "heel_strike_s": _r(c.heel_strike_s),
                   "toe_off_s": _r(c.toe_off_s), "peak_n": _r(float(np.nanmax(plate.fz[c.i_on:c.i_off + 1]))),
                   "used": False, "reason": None}
            reported.append(row)
            if c.heel_strike_s is None or c.toe_off_s is None:
                if plate.side is None:
                    row["reason"] = "cut off by the start or end of the trial"
                    continue
                # a force stream that is one foot's (instrumented treadmill, GSE:PLATE_SIDES): the
                # stance's visible edge is a real event; the other is null (INTERFACE.md)
                row.update(used=True)
                marks += [(plate.side, kind, t, "plate") for kind, t in
                          (("strike", c.heel_strike_s), ("off", c.toe_off_s)) if t is not None]
                continue
            side = plate.side
            if side is None and have_feet:
                side, why = _contact_side(recording, feet, c, corners.get(plate.name))
                if side is None:
                    row["reason"] = why
                    continue
            if side is None:
                row["reason"] = "no foot markers to tell which foot is on the plate"
                continue
            row.update(side=side, used=True)
            marks += [(side, "strike", c.heel_strike_s, "plate"), (side, "off", c.toe_off_s, "plate")]
    for row in reported:
        if not row["used"]:
            notes.append(f"{row['plate']} contact {row['heel_strike_s']}–{row['toe_off_s']} s not used: "
                         f"{row['reason']}")

    plate_marks = list(marks)
    kin, why_not = zeni_events(recording)
    if kin:
        added = 0
        for side, kind, t in kin:
            if any(m[0] == side and m[1] == kind and abs(m[2] - t) < KINEMATIC_MATCH_S for m in plate_marks):
                continue
            if any(_inside_stance(plate_marks, side, t)):
                continue
            marks.append((side, kind, t, "kinematics"))
            added += 1
        if added:
            notes.append(f"{added} events off the plates from foot markers (Zeni et al. 2008: heel strike at the "
                         "heel's most forward position relative to the pelvis, toe off at the toe's most backward)")
    elif why_not:
        notes.append(f"no kinematic events: {why_not}")
    fe = [e for e in recording.meta.get("file_events", []) if e.get("side") in SIDES and e.get("kind")]
    found = list(marks)
    added = 0
    for e in fe:  # the lab's own events where neither the plates nor the markers gave one
        side, kind, t = e["side"], e["kind"], float(e["time_s"])
        if any(m[0] == side and m[1] == kind and abs(m[2] - t) < KINEMATIC_MATCH_S for m in found):
            continue
        if any(_inside_stance(plate_marks, side, t)):
            continue
        marks.append((side, kind, t, "file"))
        added += 1
    if added:
        notes.append(f"{added} events from the file's EVENT section where neither a plate nor the markers gave one")
    if not marks and recording.events:
        return LabEvents(sorted(recording.events, key=_event_time), reported, notes, [])
    events = _pair(marks)
    return LabEvents(events, reported, notes, _file_offsets(recording, marks))


def _r(v):
    return None if v is None else round(float(v), 4)


def _inside_stance(marks, side, t):
    strikes = sorted(m[2] for m in marks if m[0] == side and m[1] == "strike")
    offs = sorted(m[2] for m in marks if m[0] == side and m[1] == "off")
    for s in strikes:
        later = [o for o in offs if o > s]
        if later and s - 0.05 < t < later[0] + 0.05:
            yield True


def _pair(marks: list[tuple[str, str, float, str]]) -> list[GaitEvent]:
    out = []
    for side in SIDES:
        open_strike = None
        for _, kind, t, src in sorted((m for m in marks if m[0] == side), key=lambda m: m[2]):
            if kind == "strike":
                if open_strike is not None:
                    out.append(GaitEvent(side, open_strike[0], None, open_strike[1]))
                open_strike = (t, src)
            else:
                if open_strike is None:
                    out.append(GaitEvent(side, None, t, src))
                else:
                    out.append(GaitEvent(side, open_strike[0], t, open_strike[1]))
                open_strike = None
        if open_strike is not None:
            out.append(GaitEvent(side, open_strike[0], None, open_strike[1]))
    return sorted(out, key=_event_time)


def _file_offsets(recording: Recording, marks) -> list[dict]:
    out = []
    for e in recording.meta.get("file_events", []):
        same = [m for m in marks if m[0] == e.get("side") and m[1] == e.get("kind") and m[3] != "file"]
        if not same:
            continue
        m = min(same, key=lambda m: abs(m[2] - e["time_s"]))
        if abs(m[2] - e["time_s"]) > 0.3:  # nothing detected there (e.g. a stance off the plates)
            continue
        out.append({"label": e["label"], "side": e["side"], "time_s": e["time_s"], "detected_s": _r(m[2]),
                    "detected_source": m[3], "offset_ms": round((e["time_s"] - m[2]) * 1e3, 1)})
    return out


def _contact_side(recording: Recording, feet: dict, c: _Contact, corners) -> tuple[str | None, str | None]:
    """The foot on a plate during a contact: the one whose markers lie over it (or nearest the COP)."""
    markers = recording.stream("markers")
    i0 = c.i_on + (c.i_off - c.i_on) // 4
    i1 = c.i_off - (c.i_off - c.i_on) // 4 + 1
    t = c.plate.time[i0:i1]
    inside, dist = {}, {}
    poly = np.asarray(corners, dtype=float)[:, :2] if corners is not None else None
    for side, foot in feet.items():
        fx = np.interp(t, markers.time, foot[:, 0], left=np.nan, right=np.nan)
        fy = np.interp(t, markers.time, foot[:, 1], left=np.nan, right=np.nan)
        speed = np.interp(t, markers.time, np.hypot(*np.gradient(foot[:, :2], axis=0).T) * markers.rate_hz,
                          left=np.nan, right=np.nan)
        ok = np.isfinite(fx) & np.isfinite(fy)
        if poly is not None and ok.any():
            # on the plate: over it and standing still (a swinging foot passes over at metres per second)
            on = _in_polygon(np.column_stack([fx[ok], fy[ok]]), poly, 0.03) & (np.nan_to_num(speed[ok], nan=9.0) < 0.6)
            inside[side] = float(np.mean(on))
        if c.plate.cop is not None and ok.any():
            p = c.plate.cop[i0:i1]
            dist[side] = float(np.nanmean(np.hypot(p[ok, 0] - fx[ok], p[ok, 1] - fy[ok])))
    if inside and min(inside.get("right", 0), inside.get("left", 0)) > 0.3:
        return None, "both feet on the plate"
    if inside and max(inside.values()) > 0.5:
        return max(inside, key=inside.get), None
    if dist:
        side = min(dist, key=dist.get)
        if dist[side] < 0.3:
            return side, None
        return None, f"no foot within 0.3 m of the centre of pressure (nearest {dist[side]:.2f} m)"
    return None, "no foot marker over the plate during the contact"


def _in_polygon(xy: np.ndarray, poly: np.ndarray, margin: float) -> np.ndarray:
    """Points (n, 2) inside a convex quadrilateral grown by ``margin`` metres."""
    centre = poly.mean(axis=0)
    grown = centre + (poly - centre) * (1.0 + margin / max(1e-6, float(np.min(np.linalg.norm(poly - centre, axis=1)))))
    inside = np.ones(len(xy), dtype=bool)
    sign = None
    for k in range(len(grown)):
        a, b = grown[k], grown[(k + 1) % len(grown)]
        cross = (b[0] - a[0]) * (xy[:, 1] - a[1]) - (b[1] - a[1]) * (xy[:, 0] - a[0])
        s = np.sign((b[0] - a[0]) * (centre[1] - a[1]) - (b[1] - a[1]) * (centre[0] - a[0]))
        sign = s if sign is None else sign
        inside &= cross * s >= 0
    return inside


def zeni_events(recording: Recording, min_travel_m: float = 1.0) -> tuple[list[tuple[str, str, float]], str | None]:
    """Heel strikes and toe offs from markers (Zeni, Richards & Higginson 2008, Gait Posture 27:710).

    Heel strike: a local maximum of the heel's forward position relative to the pelvis; toe off: a
    local minimum of the toe's. Only for a trial that walks (the pelvis travels ``min_travel_m``)."""
    from scipy.signal import find_peaks

    if not recording.has("markers"):
        return [], "no markers"
    m = recording.stream("markers")
    if recording.has("pelvis_position"):
        pelvis = recording.stream("pelvis_position").columns(["x", "y", "z"])
    else:  # no pelvis markers: the centroid of all markers moves with the trunk
        with np.errstate(all="ignore"):
            with warnings.catch_warnings():  # frames where no marker is seen give NaN, quietly
                warnings.simplefilter("ignore", RuntimeWarning)
                pelvis = np.nanmean(m.data.reshape(m.n_samples, -1, 3), axis=1)
    ok = np.flatnonzero(np.isfinite(pelvis[:, 0]))
    if ok.size < 2:
        return [], "pelvis not seen"
    travel = pelvis[ok[-1], 0] - pelvis[ok[0], 0]
    if travel < min_travel_m:
        return [], f"the pelvis moves {travel:.2f} m forward (under {min_travel_m:g} m: not an overground walk)"
    out = []
    rate = m.rate_hz
    for side in SIDES:
        heel = marker_label(recording, side, "heel")
        toe = marker_label(recording, side, "toe") or heel
        if heel is None:
            return [], f"no {side} heel marker"
        for label, kind, sign in ((heel, "strike", 1.0), (toe, "off", -1.0)):
            x = sign * (recording.marker(label)[:, 0] - pelvis[:, 0])
            finite = np.isfinite(x)
            if finite.sum() < 10:
                continue
            xi = np.interp(np.arange(x.size), np.flatnonzero(finite), x[finite])
            peaks, _ = find_peaks(xi, distance=max(1, int(0.5 * rate)), prominence=0.1)
            for i in peaks:
                if 0 < i < x.size - 1 and finite[i]:
                    # parabolic refinement of the extremum between samples
                    a, b, cc = xi[i - 1], xi[i], xi[i + 1]
                    den = a - 2 * b + cc
                    d = 0.5 * (a - cc) / den if den != 0 else 0.0
                    out.append((side, kind, float(m.t0_s + (i + max(-0.5, min(0.5, d))) / rate)))
    return out, None


def _lowest_markers(recording: Recording, side: str) -> np.ndarray | None:
    """Mean of the (up to three) markers of one side that stay lowest, when they stay below 0.15 m."""
    if not recording.has("markers"):
        return None
    picked = []
    for label in recording.marker_labels():
        norm = label.lower().strip()
        tokens = (side, side[0])
        if not any(norm.startswith(t) and (len(norm) > len(t)) for t in tokens):
            continue
        if norm.startswith(side[0]) and not norm.startswith(side) and norm[1:2].isalpha() and \
                norm[:1] + norm[1:] in ("rasi", "lasi"):
            continue
        xyz = recording.marker(label)
        with np.errstate(all="ignore"):
            h = float(np.nanmedian(xyz[:, 2]))
        if np.isfinite(h) and h < 0.15:
            picked.append((h, xyz))
    if not picked:
        return None
    picked.sort(key=lambda p: p[0])
    with np.errstate(all="ignore"):
        with warnings.catch_warnings():  # frames where no marker is seen give NaN, quietly
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.nanmean(np.stack([p[1] for p in picked[:3]]), axis=0)
