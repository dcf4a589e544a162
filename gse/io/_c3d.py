"""C3D files through ezc3d: markers, force platforms, EMG and other analogs, events.

Force platforms are computed here from the file's own FORCE_PLATFORM parameters (TYPE,
CORNERS, ORIGIN, CHANNEL, CAL_MATRIX) with the same equations as ezc3d's force-platform module,
vectorised (ezc3d's Python wrapper loops over every analog frame, which is slow for long
trials). Types 1–4 are supported. Which plate carries which foot is rarely in a C3D: files
written by GSE Lab say so in ``GSE:PLATE_SIDES``; otherwise the streams are ``grf_plate<k>``
and ``meta["force_plates"]`` describes each plate, leaving the sides to the analysis.

Times are seconds from the file's first sample (every stream starts at 0); the first frame's time
on the capture clock is ``meta["capture_start_s"]``, and the EVENT section's times are shifted by it.
Every stream is turned into the lab frame (x forward, y left, z up) here: ``meta["lab_frame"]``
says how (see :mod:`gse.io._lab_frame`). The EVENT section is kept as ``meta["file_events"]``.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

import numpy as np

from gse.errors import GaitDataError
from gse.recording import EMG_CHANNELS, SIDES, GaitEvent, Recording, Stream

from ._c3d_layout import check_c3d_layout
from ._forces import as_reaction, plate_key, reaction_streams
from ._lab_frame import lab_frame_of
from ._units import parse_unit
from ._validate import UNLOADED_N, check_forces, check_positions, fill_gaps

# Alternative spellings of the five benchmark muscles in lab analog labels (lower case, no punctuation).
EMG_ALIASES = {
    "gluteusmedius": ("gluteusmedius", "glutmed", "gluteusmed", "gmed", "glmed"),
    "vastusmedialis": ("vastusmedialis", "vastmed", "vasmed", "vm", "vmo"),
    "bicepsfemoris": ("bicepsfemoris", "bicfem", "bf", "bflh", "bicepsfemorislonghead"),
    "gastrocmed": ("gastrocmed", "gastrocnemiusmedialis", "medialgastrocnemius", "gastrocnemiusmedial",
                   "gasmed", "mg"),
    "tibialisanterior": ("tibialisanterior", "tibant", "ta"),
}
_MODEL_OUTPUTS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")


def _param(c, group: str, name: str, default=None):
    try:
        return c["parameters"][group][name]["value"]
    except KeyError:
        return default


def _first(c, group: str, name: str, default=None):
    v = _param(c, group, name)
    if v is None:
        return default
    v = np.ravel(np.asarray(v, dtype=object))
    return v[0] if v.size else default


def _labels(c, group: str, count: int) -> list[str]:
    labels, k = [], 1
    while len(labels) < count:
        chunk = _param(c, group, "LABELS" if k == 1 else f"LABELS{k}")
        if chunk is None:
            break
        labels += [str(x).strip() for x in chunk]
        k += 1
    labels = labels[:count]
    return labels + [f"{group.lower()}{i + 1}" for i in range(len(labels), count)]


def emg_muscle(label: str) -> str | None:
    """The benchmark muscle a right-leg EMG label names, or None (left leg, or not EMG)."""
    key = re.sub(r"[^a-z0-9]", "", label.lower())
    key = re.sub(r"^emg|emg$", "", key)
    for muscle, spellings in EMG_ALIASES.items():
        for s in spellings:
            if key in (s, f"r{s}", f"right{s}", f"{s}r", f"{s}right"):
                return muscle
    return None


def _load(path, raw: bytes, layout: dict, source: str, notes: list[str]):
    """The parsed file: ezc3d, or GSE's own parser where ezc3d does not read the file."""
    import ezc3d

    from ._c3d_raw import PROCESSORS, parse

    processor = layout["processor"]
    if processor == 86:
        notes.append("SGI/MIPS (big-endian) processor: ezc3d does not read this format; read by GSE Lab's own "
                     "C3D parser (gse/io/_c3d_raw.py)")
        return parse(raw, source)
    try:
        c = ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises RuntimeError/IOError/ValueError on malformed content
        if "OFFSET parameter is not an INT" in str(exc):
            notes.append("ANALOG:OFFSET is stored as floats, which ezc3d refuses; read by GSE Lab's own C3D "
                         "parser (gse/io/_c3d_raw.py)")
            return parse(raw, source)
        if "format is not standard" in str(exc):
            raise GaitDataError("the parameter section is corrupt: its records do not follow the C3D layout "
                                "(ezc3d: \"the format is not standard\")", source) from None
        raise GaitDataError(f"ezc3d cannot parse the file ({exc})", source) from None
    if processor == 85:
        notes.append(f"{PROCESSORS[85]} processor: VAX floating point converted")
    fmt = str(_first(c, "ANALOG", "FORMAT", "SIGNED") or "SIGNED").strip().upper()
    scale = _first(c, "POINT", "SCALE", -1.0)
    if fmt == "UNSIGNED" and c["data"]["analogs"].size and scale is not None and float(scale) > 0:
        # ezc3d reads unsigned 16-bit analog words as signed ones (values jump by 65536 at mid scale)
        c["data"]["analogs"] = parse(raw, source)["data"]["analogs"]
        notes.append("analogs: ANALOG:FORMAT is UNSIGNED; words read as unsigned 16-bit integers")
    return c


def read_c3d(path: str | Path) -> Recording:
    source = str(path)
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise GaitDataError("file not found", source) from None
    except OSError as exc:
        raise GaitDataError(f"cannot read the file ({exc.strerror})", source) from None
    layout = check_c3d_layout(raw, source)
    notes: list[str] = list(layout["notes"])
    c = _load(path, raw, layout, source, notes)
    rec = Recording(meta={"format": "c3d"}, notes=notes)

    point_rate = _rate(c, "POINT", float(c["header"]["points"]["frame_rate"]), notes)
    analog_rate = _rate(c, "ANALOG", float(c["header"]["analogs"]["frame_rate"]), notes)
    first_frame = int(c["header"]["points"]["first_frame"])
    rec.meta["capture_start_s"] = first_frame / point_rate if point_rate > 0 else 0.0
    points = c["data"]["points"]
    n_frames = points.shape[2]
    analogs = c["data"]["analogs"][0] if c["data"]["analogs"].size else np.zeros((0, 0))
    if n_frames < 2 and analogs.shape[1] < 2:
        raise GaitDataError("the file holds fewer than two frames", source)
    if analog_rate <= 0 and analogs.shape[0] > 0 and point_rate > 0 and n_frames:
        analog_rate = point_rate * analogs.shape[1] / n_frames
        notes.append(f"ANALOG:RATE is missing; {analog_rate:g} Hz from the samples per frame")
    if point_rate <= 0 and analogs.shape[0] > 0 and analog_rate > 0 and n_frames:
        point_rate = analog_rate * n_frames / analogs.shape[1]

    xyz, names = (None, [])
    if points.shape[1] > 0:
        if not point_rate > 0:
            raise GaitDataError(f"POINT:RATE is {point_rate}; it must be positive", source)
        xyz, names = _markers(c, points, source, notes)

    plates: list[dict] = []
    used: set[int] = set()
    labels, units = [], []
    if analogs.shape[0] > 0:
        if not analog_rate > 0:
            raise GaitDataError(f"ANALOG:RATE is {analog_rate}; it must be positive", source)
        labels = _labels(c, "ANALOG", analogs.shape[0])
        units = [str(u).strip() for u in (_param(c, "ANALOG", "UNITS") or [])]
        units += [""] * (len(labels) - len(units))
        plates = _force_platforms(c, analogs, units, analog_rate, source, notes, used)

    file_events = _file_events(c, source, notes, rec.meta["capture_start_s"])
    R, lab_frame = lab_frame_of(c, xyz, names, plates, point_rate, file_events)
    rec.meta["lab_frame"] = lab_frame
    rec.meta["file_events"] = file_events
    if lab_frame["notes"]:
        notes.append("lab frame: " + "; ".join(lab_frame["notes"]))

    if xyz is not None:
        xyz = xyz @ R.T
        stream = Stream("markers", xyz.reshape(len(xyz), -1), [f"{m}_{a}" for m in names for a in "xyz"],
                        point_rate, "m", "lab", 0.0)
        rec.add(fill_gaps(stream, source, notes, keep_long=True))
    if points.shape[1] > 0 and point_rate > 0:
        angles = _model_angles(c, points, point_rate, notes)
        if angles is not None:
            rec.add(angles)
    if plates:
        for s in _plate_streams(c, plates, R, analog_rate, source, notes, rec.meta):
            rec.add(s)
    if analogs.shape[0] > 0:
        emg = _emg(analogs, labels, units, analog_rate, 0.0, notes, used)
        if emg is not None:
            rec.add(fill_gaps(emg, source, notes))
        rest = [i for i in range(len(labels)) if i not in used]
        if rest:
            rec.add(_other_analogs(analogs, labels, units, rest, analog_rate, 0.0, rec.meta))
    rec.events = _stances_from_file(file_events)
    mass = _first(c, "PROCESSING", "Bodymass")
    if mass is None:
        mass = _first(c, "PROCESSING", "Weight")
    try:
        if mass is not None and float(mass) > 0:
            rec.meta["subject_mass_kg"] = float(mass)
    except (TypeError, ValueError):
        pass
    speed = _first(c, "GSE", "SPEED_MPS")
    if speed is not None:
        rec.meta["speed_mps"] = float(speed)
    if not rec.streams:
        raise GaitDataError("the file holds neither markers nor analog channels", source)
    return rec


# Plug-in Gait (and CGM) joint-angle outputs -> our channel names per component (X sagittal, Y frontal,
# Z transverse), in the model's own sign conventions (those of the published normative bands)
MODEL_ANGLE_COMPONENTS = {
    "Pelvis": ("pelvis_tilt", "pelvis_obliquity", "pelvis_rotation"),
    "Hip": ("hip_flexion", "hip_adduction", "hip_rotation"),
    "Knee": ("knee_flexion", "knee_adduction", "knee_rotation"),
    "Ankle": ("ankle_dorsiflexion", "ankle_inversion", "ankle_rotation"),
    "FootProgress": (None, None, "foot_progression"),
}
_MODEL_ANGLE = re.compile(r"^(?:.*:)?([LR])(Pelvis|Hip|Knee|Ankle|FootProgress)Angles?$")


def _model_angles(c, points, rate: float, notes: list[str]) -> Stream | None:
    """The file's own model joint angles (Plug-in Gait ``LHipAngles`` …, in POINT:ANGLES) as one
    ``model_angles`` stream in rad, channels ``hip_flexion_l``, ``hip_adduction_l``, … (see
    :data:`MODEL_ANGLE_COMPONENTS`); None when the file has none. Missing frames (NaN or 0, 0, 0) stay NaN."""
    listed = {str(x).strip() for x in (_param(c, "POINT", "ANGLES") or [])}
    if not listed:
        return None
    unit = str(_first(c, "POINT", "ANGLE_UNITS", "deg") or "deg").strip().lower()
    factor = np.pi / 180.0 if unit.startswith("deg") else 1.0
    labels = _labels(c, "POINT", points.shape[1])
    channels, columns = [], []
    for i, lb in enumerate(labels):
        m = _MODEL_ANGLE.match(lb)
        if lb not in listed or m is None:
            continue
        side, joint = m.groups()
        xyz = np.array(points[:3, i, :], dtype=float).T
        xyz[np.all(xyz == 0.0, axis=1)] = np.nan
        for k, name in enumerate(MODEL_ANGLE_COMPONENTS[joint]):
            ch = f"{name}_{side.lower()}" if name else None
            if ch and ch not in channels and np.isfinite(xyz[:, k]).any():
                channels.append(ch)
                columns.append(xyz[:, k] * factor)
    if not channels:
        return None
    notes.append(f"model_angles: {len(channels)} joint-angle components from the file's model outputs "
                 f"(POINT:ANGLES, {unit} → rad, the model's sign conventions)")
    return Stream("model_angles", np.column_stack(columns), channels, rate, "rad", "joint", 0.0)


def _rate(c, group: str, header: float, notes: list[str]) -> float:
    """The group's RATE parameter where it is positive (it wins over the header), else the header's."""
    try:
        param = float(_first(c, group, "RATE", 0.0) or 0.0)
    except (TypeError, ValueError):
        param = 0.0
    if param > 0:
        if header > 0 and abs(param - header) > 1e-3 * param:
            notes.append(f"header and parameters disagree: {group.lower()} rate {header:g} Hz in the header, "
                         f"{group}:RATE {param:g} Hz; the parameter is trusted")
        elif not header > 0:
            notes.append(f"header {group.lower()} rate is {header:g}; {group}:RATE {param:g} Hz used")
        return param
    return header


def _markers(c, points, source, notes) -> tuple[np.ndarray | None, list[str]]:
    """Marker positions (frames, markers, 3) in metres, in the file's axes, and their labels."""
    labels = _labels(c, "POINT", points.shape[1])
    exclude = set()
    for group in _MODEL_OUTPUTS:
        exclude |= {str(x).strip() for x in (_param(c, "POINT", group) or [])}
    keep = [i for i, lb in enumerate(labels) if lb not in exclude and not lb.startswith("*") and lb]
    if len(keep) < len(labels):
        notes.append(f"markers: {len(labels) - len(keep)} model outputs or unlabelled trajectories left out")
    if not keep:
        notes.append("markers: the file's points are all model outputs (angles, forces…); no marker stream")
        return None, []
    unit = str(_first(c, "POINT", "UNITS", "mm") or "mm").strip()
    quantity, factor, _ = parse_unit(unit or "mm", source, "POINT:UNITS")
    if quantity != "length":
        raise GaitDataError(f"POINT:UNITS is {unit!r}, not a length", source)
    xyz = np.transpose(points[:3, keep, :], (2, 1, 0)) * factor  # (frames, markers, 3)
    zero = np.all(xyz == 0.0, axis=2)
    if zero.any():
        xyz[zero] = np.nan
        notes.append(f"markers: {int(zero.sum())} samples at exactly (0, 0, 0) taken as missing")
    if factor != 1.0:
        notes.append(f"markers: {unit} → m")
    check_positions(xyz.reshape(len(xyz), -1), source, "markers", unit)
    return xyz, tidy_labels([labels[i] for i in keep], notes)


def tidy_labels(names: list[str], notes: list[str]) -> list[str]:
    """Vendor prefixes (``Matt:LASI``) dropped, repeated labels kept apart (``RKNE``, ``RKNE_2``)."""
    prefixes = {n.split(":", 1)[0] for n in names if ":" in n}
    if prefixes:
        names = [n.split(":", 1)[1].strip() if ":" in n else n for n in names]
        notes.append(f"markers: subject prefix {', '.join(sorted(p + ':' for p in prefixes))} dropped from labels")
    names = [re.sub(r"\s+", " ", n).strip() or f"point{i + 1}" for i, n in enumerate(names)]
    seen: dict[str, int] = {}
    out, repeated = [], []
    for n in names:
        seen[n] = seen.get(n, 0) + 1
        if seen[n] > 1:
            repeated.append(n)
            n = f"{n}_{seen[n]}"
        out.append(n)
    if repeated:
        notes.append(f"markers: labels appearing more than once kept apart as <label>_2, _3…: "
                     f"{', '.join(sorted(set(repeated)))}")
    return out


def _si(units: list[str], idx: int, default: str, quantity: str, source: str, notes: list[str]) -> float:
    unit = units[idx] or default
    q, factor, _ = parse_unit(unit, source, f"analog channel {idx + 1}")
    if q in ("voltage", "raw"):
        # C3D: ANALOG:SCALE turns the stored words into the plate's calibrated units; many writers
        # leave UNITS at V or ADC for plate channels
        msg = (f"force platform channels stated in {unit!r}: ANALOG:SCALE/OFFSET taken as the calibration to "
               f"{'N' if quantity == 'force' else 'N·(point unit)'}")
        if msg not in notes:
            notes.append(msg)
        return 1.0 if quantity == "force" else float("nan")
    if q != quantity:
        raise GaitDataError(f"analog channel {idx + 1} should hold a {quantity} but its unit is {unit!r}", source)
    return factor


def _baseline(ch: np.ndarray, fz: np.ndarray, rate: float) -> tuple[np.ndarray | None, int]:
    """Per-channel zero from the plate's unloaded samples: quiet 50 ms windows at the lowest load."""
    n = len(fz)
    w = max(2, int(round(0.05 * rate)))
    k = n // w
    if k < 2:
        return None, 0
    win = fz[:k * w].reshape(k, w)
    mean, std = win.mean(axis=1), win.std(axis=1)
    ok = np.isfinite(mean) & np.isfinite(std)
    if not ok.any():
        return None, 0
    quiet = ok & (std <= max(5.0, 2.0 * float(np.nanmin(std[ok]))))
    if not quiet.any():
        return None, 0
    level = mean[quiet][np.argmin(np.abs(mean[quiet]))]
    if abs(level) >= 50.0:  # the quietest low stretch carries weight (standing, jumps): not an unloaded plate
        return None, 0
    sel = quiet & (np.abs(mean - level) < 10.0)
    rows = np.flatnonzero(np.repeat(sel, w))
    return np.nanmean(ch[rows], axis=0), int(rows.size)


def _force_platforms(c, analogs, units, rate, source, notes, used) -> list[dict]:
    """Each usable plate's force, COP and free moment (n, 3) in the file's axes, SI units."""
    n_plates = int(_first(c, "FORCE_PLATFORM", "USED", 0) or 0) if "FORCE_PLATFORM" in c["parameters"] else 0
    if n_plates == 0:
        return []
    types = np.atleast_1d(_param(c, "FORCE_PLATFORM", "TYPE", []))
    corners = np.asarray(_param(c, "FORCE_PLATFORM", "CORNERS", []), dtype=float)
    origins = np.asarray(_param(c, "FORCE_PLATFORM", "ORIGIN", []), dtype=float)
    channels = np.asarray(_param(c, "FORCE_PLATFORM", "CHANNEL", []), dtype=int)
    cal = _param(c, "FORCE_PLATFORM", "CAL_MATRIX")
    for name, arr, shape in (("TYPE", types, (n_plates,)), ("CORNERS", corners, (3, 4, n_plates)),
                             ("ORIGIN", origins, (3, n_plates))):
        if arr.size < int(np.prod(shape)):
            raise GaitDataError(f"FORCE_PLATFORM:{name} does not describe {n_plates} plate(s)", source)
    corners = corners.reshape(3, 4, -1, order="F") if corners.ndim != 3 else corners
    origins = origins.reshape(3, -1, order="F") if origins.ndim != 2 else origins
    if channels.ndim == 1:
        channels = channels.reshape(-1, 1)
    if channels.shape[1] < n_plates:
        raise GaitDataError(f"FORCE_PLATFORM:CHANNEL does not describe {n_plates} plate(s)", source)
    unit = str(_first(c, "POINT", "UNITS", "mm") or "mm").strip() or "mm"
    try:
        length = parse_unit(unit, source, "POINT:UNITS")[1]
    except GaitDataError:
        length = 1e-3
    sides = [str(s).strip().lower() for s in (_param(c, "GSE", "PLATE_SIDES") or [])]

    plates = []
    for k in range(n_plates):
        kind = int(types[k])
        n_ch = {1: 6, 2: 6, 3: 8, 4: 6}.get(kind)
        if n_ch is None:
            raise GaitDataError(f"force platform {k + 1} is of TYPE {kind}; types 1, 2, 3 and 4 are supported",
                                source)
        idx = channels[:n_ch, k] - 1
        if (idx < 0).any() or (idx >= analogs.shape[0]).any():
            raise GaitDataError(f"FORCE_PLATFORM:CHANNEL for plate {k + 1} names analog channels that do not "
                                f"exist ({', '.join(str(i + 1) for i in idx)})", source)
        used.update(int(i) for i in idx)
        corner_m = corners[:, :, k] * length
        frame = _plate_frame(corner_m)
        if frame is None:
            notes.append(f"force platform {k + 1}: FORCE_PLATFORM:CORNERS do not describe a plate (not a "
                         "flat quadrilateral of 5 cm to 5 m a side); its forces cannot be placed in the lab "
                         "and are left out")
            continue
        ch = analogs[idx].T.astype(float)  # (n, n_ch)
        calm = _cal_matrix(cal, k, source) if kind == 4 else None
        if kind == 4:  # calibrated outputs are N and N·(point unit); the channels themselves are volts
            force_si, moment_si = 1.0, length
        else:
            force_si = _si(units, idx[0], "N", "force", source, notes)
            moment_si = _si(units, idx[3], f"N{unit}", "moment", source, notes) if kind == 2 else length
            if not np.isfinite(moment_si):
                moment_si = length
        fz_raw = (ch @ calm.T)[:, 2] if kind == 4 else (ch[:, 4:8].sum(axis=1) if kind == 3 else ch[:, 2])
        zero, n_zero = _baseline(ch, fz_raw * force_si, rate)
        shift = 0.0
        if zero is not None:
            ch = ch - zero
            shift = float(((zero @ calm.T)[2] if kind == 4 else (zero[4:8].sum() if kind == 3 else zero[2])) * force_si)
            if abs(shift) >= 0.5:
                notes.append(f"force platform {k + 1}: zeroed on {n_zero} unloaded samples "
                             f"(vertical offset {shift:+.1f} N removed)")
        else:
            notes.append(f"force platform {k + 1}: no unloaded samples to zero it on; offsets kept")
        if kind in (2, 4):
            raw6 = ch @ calm.T if kind == 4 else ch
            f = raw6[:, :3] * force_si
            mom = raw6[:, 3:6] * moment_si
            origin = origins[:, k] * length
            if origin[2] > 0:
                origin = -origin
            mom = mom + np.cross(f, origin)
        elif kind == 3:
            origin = origins[:, k] * length
            if origin[2] > 0:
                origin = -origin
            ch = ch * force_si
            f = np.column_stack([ch[:, 0] + ch[:, 1], ch[:, 2] + ch[:, 3], ch[:, 4:8].sum(axis=1)])
            a, b, az0 = origin
            mom = np.column_stack([
                b * (ch[:, 4] + ch[:, 5] - ch[:, 6] - ch[:, 7]),
                a * (ch[:, 5] + ch[:, 6] - ch[:, 4] - ch[:, 7]),
                b * (ch[:, 1] - ch[:, 0]) + a * (ch[:, 2] - ch[:, 3]),
            ]) + np.cross(f, np.array([0.0, 0.0, az0]))
        else:  # type 1: Fx Fy Fz COPx COPy Tz
            f = ch[:, :3] * force_si
            cop_raw = np.column_stack([ch[:, 3], ch[:, 4], np.zeros(len(ch))]) * length
            tz_raw = np.column_stack([np.zeros(len(ch)), np.zeros(len(ch)), ch[:, 5] * length])
            mom = None
        if mom is not None:
            with np.errstate(divide="ignore", invalid="ignore"):
                cop_raw = np.column_stack([-mom[:, 1] / f[:, 2], mom[:, 0] / f[:, 2], np.zeros(len(f))])
            cop_raw[~np.isfinite(cop_raw)] = 0.0
            tz_raw = mom + np.cross(f, cop_raw)
        Rp, centre = frame
        side = sides[k] if k < len(sides) and sides[k] in SIDES else None
        plates.append({"index": k + 1, "type": kind, "side": side, "corners": corner_m, "centre": centre,
                       "normal": Rp[:, 2], "force": f @ Rp.T, "cop": cop_raw @ Rp.T + centre,
                       "free": tz_raw @ Rp.T, "channels": [int(i) + 1 for i in idx], "zero_n": shift,
                       "zero_samples": n_zero})
    return plates


def _plate_streams(c, plates, R, rate, source, notes, meta) -> list[Stream]:
    streams, verticals, described = [], [], []
    for p in plates:
        force, free = p["force"] @ R.T, p["free"] @ R.T
        cop = p["cop"] @ R.T
        force, free = as_reaction(force, free, f"force platform {p['index']}", notes)
        key = plate_key(p["side"], p["index"])
        verticals.append(force[:, 2])
        peak = float(np.nanmax(force[:, 2])) if len(force) else 0.0
        described.append({"stream": f"grf_{key}", "plate": p["index"], "type": p["type"], "side": p["side"],
                          "corners_m": (p["corners"].T @ R.T).round(6).tolist(),
                          "analog_channels": p["channels"], "peak_vertical_n": round(peak, 2),
                          "loaded": bool(peak >= UNLOADED_N),
                          # the plate's own vertical output (local z, N) at rest, removed before use
                          "zero_n": round(float(p["zero_n"]), 4), "zero_samples": p["zero_samples"]})
        for s in reaction_streams(key, force, cop, free, rate, 0.0, source, notes):
            streams.append(fill_gaps(s, source, notes))
    # a plate nobody stepped on holds noise only; the kN/scale check is for plates that carry a load
    check_forces([v for v in verticals if _carries_load(v)], source)
    meta["force_plates"] = described
    if not any(p["side"] for p in described):
        notes.append("force platforms: the file does not say which foot is on which plate; streams are "
                     "grf_plate<k> (see meta force_plates)")
    return streams


def _carries_load(fz: np.ndarray) -> bool:
    """The peak stands far (20 noise SDs) above the sample-to-sample noise of the signal."""
    v = fz[np.isfinite(fz)]
    if v.size < 10:
        return False
    noise = 1.4826 * float(np.median(np.abs(np.diff(v)))) / np.sqrt(2.0)
    return float(np.max(np.abs(v - np.median(v)))) > 20.0 * max(noise, 1e-12)


def _cal_matrix(cal, k: int, source: str) -> np.ndarray:
    arr = np.asarray(cal if cal is not None else [], dtype=float)
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] <= k or arr.shape[0] < 6 or arr.shape[1] < 6:
        raise GaitDataError(f"force platform {k + 1} is of TYPE 4 but FORCE_PLATFORM:CAL_MATRIX lacks its "
                            "6×6 matrix", source)
    # C3D stores the matrix column by column; ezc3d's reshape (order F) gives [row, col] directly
    return arr[:6, :6, k]


def _plate_frame(corners_m: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Plate axes (columns of R, in the file's axes) and surface centre from its four corners (3, 4);
    None when the corners are not a plausible plate (a planar quadrilateral 5 cm–5 m a side)."""
    if not np.isfinite(corners_m).all():
        return None
    x = corners_m[:, 0] - corners_m[:, 1]
    y = corners_m[:, 0] - corners_m[:, 3]
    lx, ly = np.linalg.norm(x), np.linalg.norm(y)
    if not (0.05 <= lx <= 5.0 and 0.05 <= ly <= 5.0):
        return None
    z = np.cross(x, y)
    if np.linalg.norm(z) < 0.5 * lx * ly:
        return None
    y = np.cross(z, x)
    R = np.column_stack([x / np.linalg.norm(x), y / np.linalg.norm(y), z / np.linalg.norm(z)])
    centre = corners_m.mean(axis=1)
    if float(np.max(np.abs((corners_m - centre[:, None]).T @ R[:, 2]))) > 0.05:
        return None
    return R, centre


def _emg(analogs, labels, units, rate, t0, notes, used) -> Stream | None:
    found: dict[str, int] = {}
    for i, lb in enumerate(labels):
        if i in used:
            continue
        muscle = emg_muscle(lb)
        if muscle and muscle not in found:
            try:
                q, factor, _ = parse_unit(units[i] or "V")
            except GaitDataError:
                continue
            if q != "voltage":
                continue
            found[muscle] = i
    if not found:
        return None
    order = [m for m in EMG_CHANNELS if m in found]
    data = []
    for m in order:
        i = found[m]
        data.append(analogs[i].astype(float) * parse_unit(units[i] or "V")[1])
        used.add(i)
    converted = sorted({units[found[m]] for m in order if units[found[m]] and units[found[m]] != "V"})
    assumed = [labels[found[m]] for m in order if not units[found[m]]]
    notes.append("emg: channels " + ", ".join(f"{labels[found[m]]} → {m}" for m in order)
                 + (f"; {', '.join(converted)} → V" if converted else "")
                 + (f"; no unit stated for {', '.join(assumed)}, taken as V" if assumed else ""))
    return Stream("emg", np.column_stack(data), order, rate, "V", "sensor", t0)


def _other_analogs(analogs, labels, units, rest, rate, t0, meta) -> Stream:
    data, si_units = [], {}
    for i in rest:
        try:
            _, factor, si = parse_unit(units[i]) if units[i] else ("none", 1.0, units[i])
        except GaitDataError:
            factor, si = 1.0, units[i]
        data.append(analogs[i].astype(float) * factor)
        si_units[labels[i]] = si
    distinct = set(si_units.values())
    meta["analog_units"] = si_units
    names = tidy_labels([labels[i] for i in rest], [])
    return Stream("analogs", np.column_stack(data), names, rate,
                  distinct.pop() if len(distinct) == 1 else "mixed (see meta analog_units)", "sensor", t0)


_STRIKE = {"footstrike", "heelstrike", "footcontact", "initialcontact", "hs", "fs", "ic", "strike", "contact",
           "on", "footon"}
_OFF = {"footoff", "toeoff", "finalcontact", "to", "fo", "off", "lift", "footlift"}


def event_kind_side(label: str, context: str | None) -> tuple[str | None, str | None]:
    """('strike' | 'off' | None, 'left' | 'right' | None) of a C3D event label and context.

    Side from the context (``Left``/``Right``/``L``/``R``), else from the label: ``LHS``, ``RTO``,
    ``Left Foot Strike``, ``R_FS``, ``Foot Strike Left``.
    """
    ctx = re.sub(r"[^a-z]", "", (context or "").lower())
    side = {"left": "left", "l": "left", "right": "right", "r": "right"}.get(ctx)
    key = re.sub(r"[^a-z]", "", label.lower())
    kind = None
    for prefix, s in (("left", "left"), ("right", "right"), ("l", "left"), ("r", "right"), ("", None)):
        for suffix_side, rest in ((s, key[len(prefix):]) if key.startswith(prefix) else (None, None),):
            if rest is None:
                continue
            if rest in _STRIKE or rest in _OFF:
                kind = "strike" if rest in _STRIKE else "off"
                side = side or suffix_side
                break
        if kind:
            break
    if kind is None:
        for suffix, s in (("left", "left"), ("right", "right"), ("l", "left"), ("r", "right")):
            if key.endswith(suffix) and key[:-len(suffix)] in (_STRIKE | _OFF):
                kind = "strike" if key[:-len(suffix)] in _STRIKE else "off"
                side = side or s
                break
    return kind, side


def _file_events(c, source: str, notes: list[str], start_s: float) -> list[dict]:
    """The EVENT section as ``[{"label", "side", "time_s", "kind"}]``, times from the first sample."""
    used = _first(c, "EVENT", "USED")
    try:
        n = int(used) if used is not None else 0
    except (TypeError, ValueError):
        n = 0
    if n <= 0:
        return []
    times = np.asarray(_param(c, "EVENT", "TIMES", []), dtype=float)
    if times.ndim == 1:
        times = times.reshape(2, -1, order="F") if times.size % 2 == 0 else times.reshape(1, -1)
    if times.ndim == 2 and times.shape[0] == 1:
        times = np.vstack([np.zeros_like(times), times])
    labels = [str(x).strip() for x in (_param(c, "EVENT", "LABELS") or [])]
    contexts = [str(x).strip() for x in (_param(c, "EVENT", "CONTEXTS") or [])]
    have = times.shape[1] if times.ndim == 2 else 0
    if have < n:
        notes.append(f"EVENT:USED is {n} but EVENT:TIMES holds {have} events; {have} read")
        n = have
    if len(labels) < n:
        notes.append(f"EVENT:LABELS names {len(labels)} of {n} events; the others are unlabelled")
    if len(contexts) < n:
        notes.append(f"EVENT:CONTEXTS gives {len(contexts)} of {n} events; sides read from the labels")
    out = []
    for i in range(n):
        label = labels[i] if i < len(labels) else ""
        ctx = contexts[i] if i < len(contexts) else None
        kind, side = event_kind_side(label, ctx)
        t = float(times[0, i] * 60.0 + times[1, i]) - start_s
        out.append({"label": label or f"event{i + 1}", "side": side, "time_s": round(t, 6), "kind": kind,
                    "context": ctx})
    out.sort(key=lambda e: e["time_s"])
    return out


def _stances_from_file(file_events: list[dict]) -> list[GaitEvent] | None:
    found = [(e["side"], e["kind"], e["time_s"]) for e in file_events if e["side"] in SIDES and e["kind"]]
    return stances(found, "file") if found else None


def stances(events: list[tuple[str, str, float]], source: str | None = None) -> list[GaitEvent]:
    """Pair (side, 'strike' | 'off', time) events into stances, side by side, in time order."""
    out = []
    for side in SIDES:
        open_strike = None
        for _, kind, t in sorted((e for e in events if e[0] == side), key=lambda e: e[2]):
            if kind == "strike":
                if open_strike is not None:
                    out.append(GaitEvent(side, open_strike, None, source))
                open_strike = t
            else:
                out.append(GaitEvent(side, open_strike, t, source))
                open_strike = None
        if open_strike is not None:
            out.append(GaitEvent(side, open_strike, None, source))
    return sorted(out, key=lambda e: (e.heel_strike_s if e.heel_strike_s is not None else e.toe_off_s or 0.0))


# --- writer -------------------------------------------------------------------------------------

_PLATE_HALF_SIZE_M = (0.3, 0.25)
_PLATE_ORIGIN_M = np.array([0.0, 0.0, -0.04])  # transducer origin 40 mm below the surface centre


def write_c3d(recording: Recording, path: str | Path) -> None:
    """Markers, force plates (one per foot, TYPE 2) and EMG as a C3D (mm, N, N·mm, V).

    Plates are laid in the lab's axes under where each foot's centre of pressure lies, with
    ``GSE:PLATE_SIDES`` saying which foot each one carries, so :func:`read_c3d` recomputes
    ``grf_*``, ``cop_*`` (where loaded) and the vertical free moment. Analog streams must share one
    rate, an integer multiple of the marker rate, and span the same frames.
    """
    import ezc3d

    path = Path(path)
    analog_streams = [recording.stream(f"grf_{s}") for s in SIDES if recording.has(f"grf_{s}")]
    if recording.has("emg"):
        analog_streams.append(recording.stream("emg"))
    markers = recording.stream("markers") if recording.has("markers") else None
    if markers is None and not analog_streams:
        raise GaitDataError("nothing to write: no markers, grf_right/left or emg stream", "recording")
    analog_rate = analog_streams[0].rate_hz if analog_streams else None
    for s in analog_streams:
        if s.rate_hz != analog_rate:
            raise GaitDataError(f"all analog streams need one rate; {s.name} is at {s.rate_hz:g} Hz and "
                                f"{analog_streams[0].name} at {analog_rate:g} Hz", "recording")
    point_rate = markers.rate_hz if markers is not None else analog_rate
    n_frames = markers.n_samples if markers is not None else analog_streams[0].n_samples
    t0 = markers.t0_s if markers is not None else analog_streams[0].t0_s
    if n_frames > 65535:
        raise GaitDataError(f"{n_frames} frames: C3D headers count at most 65535 (ezc3d writes no more); "
                            "split the trial or lower the rate", "recording")
    ratio = 1
    if analog_rate is not None:
        ratio = analog_rate / point_rate
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise GaitDataError(f"the analog rate {analog_rate:g} Hz must be an integer multiple of the marker "
                                f"rate {point_rate:g} Hz", "recording")
        ratio = int(round(ratio))
        for s in analog_streams:
            if s.n_samples != n_frames * ratio or abs(s.t0_s - t0) > 0.5 / analog_rate:
                raise GaitDataError(f"{s.name} has {s.n_samples} samples from {s.t0_s:g} s; the {n_frames} "
                                    f"frames from {t0:g} s need {n_frames * ratio}", "recording")
    offset = float(recording.meta.get("capture_start_s") or 0.0)  # a C3D read here starts its streams at 0
    first_frame = (t0 + offset) * point_rate
    if abs(first_frame - round(first_frame)) > 1e-6 or first_frame < 0:
        raise GaitDataError(f"the first sample at {t0:g} s is not a whole frame of {point_rate:g} Hz",
                            "recording")

    c = ezc3d.c3d()
    c["header"]["points"]["first_frame"] = int(round(first_frame))
    c["parameters"]["POINT"]["RATE"]["value"] = [point_rate]
    if markers is not None:
        labels = recording.marker_labels()
        xyz = markers.columns([f"{m}_{a}" for m in labels for a in "xyz"]).reshape(n_frames, len(labels), 3)
        pts = np.ones((4, len(labels), n_frames))
        pts[:3] = np.transpose(xyz * 1000.0, (2, 1, 0))
        c["parameters"]["POINT"]["LABELS"]["value"] = labels
        c["data"]["points"] = pts
    else:
        c["parameters"]["POINT"]["LABELS"]["value"] = []
        c["data"]["points"] = np.zeros((4, 0, n_frames))
    c.add_parameter("POINT", "UNITS", "mm")

    channels, labels, units = [], [], []
    sides = [s for s in SIDES if recording.has(f"grf_{s}")]
    corners, origins = [], []
    for k, side in enumerate(sides):
        ch, corner = _plate_channels(recording, side)
        channels.append(ch)
        n = k + 1
        labels += [f"Fx{n}", f"Fy{n}", f"Fz{n}", f"Mx{n}", f"My{n}", f"Mz{n}"]
        units += ["N", "N", "N", "Nmm", "Nmm", "Nmm"]
        corners.append(corner * 1000.0)
        origins.append(_PLATE_ORIGIN_M * 1000.0)
    if recording.has("emg"):
        emg = recording.stream("emg")
        channels.append(emg.data)
        labels += list(emg.channels)
        units += ["V"] * len(emg.channels)
    c["parameters"]["ANALOG"]["RATE"]["value"] = [analog_rate if analog_rate else point_rate]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = labels
    data = np.column_stack(channels).T[None] if channels else np.zeros((1, 0, n_frames * ratio))
    c["data"]["analogs"] = data
    if labels:
        c.add_parameter("ANALOG", "UNITS", units)
        c.add_parameter("ANALOG", "SCALE", [1.0] * len(labels))
        c.add_parameter("ANALOG", "OFFSET", [0] * len(labels))
    if sides:
        n = len(sides)
        _add_int(c, "FORCE_PLATFORM", "USED", [n])
        _add_int(c, "FORCE_PLATFORM", "TYPE", [2] * n)
        _add_int(c, "FORCE_PLATFORM", "ZERO", [0, 0])
        c.add_parameter("FORCE_PLATFORM", "CORNERS", np.stack(corners, axis=2))
        c.add_parameter("FORCE_PLATFORM", "ORIGIN", np.stack(origins, axis=1))
        _add_int(c, "FORCE_PLATFORM", "CHANNEL", np.arange(1, 6 * n + 1).reshape(n, 6).T)
        c.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", np.repeat(np.eye(6)[:, :, None], n, axis=2))
        c.add_parameter("GSE", "PLATE_SIDES", sides)
    if "subject_mass_kg" in recording.meta:
        c.add_parameter("PROCESSING", "Bodymass", [float(recording.meta["subject_mass_kg"])])
    if "speed_mps" in recording.meta:
        c.add_parameter("GSE", "SPEED_MPS", [float(recording.meta["speed_mps"])])
    n_events = sum((e.heel_strike_s is not None) + (e.toe_off_s is not None)
                   for e in recording.events or [] if e.side in SIDES)
    if n_events > 255:
        raise GaitDataError(f"{n_events} foot strikes and offs: a C3D EVENT group holds at most 255 "
                            "(one-byte dimensions); split the trial or leave recording.events empty", "recording")
    for e in recording.events or []:
        if e.side not in SIDES:
            continue
        for label, t in (("Foot Strike", e.heel_strike_s), ("Foot Off", e.toe_off_s)):
            if t is not None:
                c.add_event([0, float(t) + offset], context=e.side.capitalize(), label=label)

    fd, tmp = tempfile.mkstemp(suffix=".c3d", dir=path.parent)
    os.close(fd)
    try:
        c.write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _add_int(c, group: str, name: str, values) -> None:
    """An INT parameter (ezc3d's add_parameter stores integer arrays as floats)."""
    from ezc3d import ezc3d as swig

    arr = np.atleast_1d(np.asarray(values, dtype=int))
    param = swig.Parameter(name, "")
    param.set(swig.VecInt([int(v) for v in arr.reshape(-1, order="F")]), swig.VecUInt(list(arr.shape)))
    c["parameters"].add_parameter(group, param)


def _plate_channels(recording: Recording, side: str) -> tuple[np.ndarray, np.ndarray]:
    """Analog channels (n, 6: N, N·mm about the transducer origin) and corners (3, 4, m) of one plate."""
    force = recording.stream(f"grf_{side}").columns(["fx", "fy", "fz"])
    n = len(force)
    cop = recording.stream(f"cop_{side}").columns(["x", "y", "z"]) if recording.has(f"cop_{side}") \
        else np.zeros((n, 3))
    free = recording.stream(f"grf_moment_{side}").columns(["tx", "ty", "tz"]) \
        if recording.has(f"grf_moment_{side}") else np.zeros((n, 3))
    loaded = np.abs(force[:, 2]) >= UNLOADED_N
    ref = cop[loaded] if loaded.any() else cop
    cx, cy, cz = (np.round(np.median(ref, axis=0), 3) if len(ref) else np.zeros(3))
    ax, ay = _PLATE_HALF_SIZE_M
    corners = np.array([[cx + ax, cy + ay, cz], [cx - ax, cy + ay, cz],
                        [cx - ax, cy - ay, cz], [cx + ax, cy - ay, cz]]).T
    r = cop - np.array([cx, cy, cz])
    r[:, 2] = 0.0
    m_centre = np.cross(r, force) + np.column_stack([np.zeros(n), np.zeros(n), free[:, 2]])
    m_raw = m_centre - np.cross(force, _PLATE_ORIGIN_M)
    return np.column_stack([force, m_raw * 1000.0]), corners
