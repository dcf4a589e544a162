"""One entry point for every format: detect it, read it, merge files of one capture."""

from __future__ import annotations

import warnings

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from gse.errors import GaitDataError, UnsupportedFormatError
from gse.recording import Recording, Stream

from ._c3d import read_c3d
from ._camargo import MODE, read_camargo_trial
from ._csv import read_csv
from ._mot import read_mot
from ._trc import read_trc

EXTENSIONS = {".c3d": "c3d", ".trc": "trc", ".mot": "mot", ".sto": "mot", ".csv": "csv", ".mat": "camargo"}
_HINTS = {
    ".csv": "; a GSE CSV is comma-separated, starts with a time_s column and has a units row",
    ".trc": "; a TRC starts with a PathFileType line",
    ".mot": "; a MOT/STO has a header ended by an endheader line",
    ".sto": "; a MOT/STO has a header ended by an endheader line",
}
READABLE = "C3D, OpenSim TRC and MOT/STO, GSE CSV, and Camargo benchmark .mat files"


def _c3d_signature(path: Path, head: bytes) -> bool:
    """Byte 2 is 0x50 and the parameter section the header points to names a known processor."""
    if len(head) < 2 or head[1] != 0x50 or head[0] < 2:
        return False
    offset = (head[0] - 1) * 512 + 3
    if offset < len(head):
        return head[offset] in (84, 85, 86)
    with path.open("rb") as fh:
        fh.seek(offset)
        byte = fh.read(1)
    return bool(byte) and byte[0] in (84, 85, 86)


def _sniff(path: Path, head: bytes, ext: str) -> str | None:
    if head.startswith((b"MATLAB 5.0 MAT-file", b"MATLAB 7.3 MAT-file")):
        return "mat"
    binary = b"\x00" in head[:512]
    if _c3d_signature(path, head) or (ext == ".c3d" and len(head) >= 2 and head[1] == 0x50 and len(head) <= 512):
        return "c3d"
    if binary:
        return None
    text = head.decode("utf-8", errors="replace").lstrip("\ufeff")
    lines = text.splitlines()
    if lines and lines[0].startswith("PathFileType"):
        return "trc"
    if any(ln.strip().lower() == "endheader" for ln in lines[:80]):
        return "mot"
    body = [ln for ln in lines if ln.strip() and not ln.startswith("#")]
    if text.startswith("# gse-csv") or (body and body[0].split(",")[0].strip() in ("time_s", "time")
                                        and "," in body[0]):
        return "csv"
    return None


def _camargo_place(path: Path) -> tuple[Path, str, str, str] | None:
    """(root, subject, date, trial) for ``<root>/ABxx/<date>/treadmill/<sensor>/<trial>.mat``."""
    parts = path.resolve().parts
    if len(parts) >= 6 and parts[-3] == MODE and parts[-5].startswith("AB"):
        return Path(*parts[:-5]), parts[-5], parts[-4], path.stem
    return None


def detect_format(path: str | Path) -> str:
    """``"c3d"``, ``"trc"``, ``"mot"``, ``"csv"`` or ``"camargo"``, from content first, then the name.

    A file whose content matches none: :class:`UnsupportedFormatError` for an unknown name, a
    :class:`GaitDataError` for a known extension (it claims a format but is damaged).
    """
    p = Path(path)
    source = str(p)
    if p.is_dir():
        raise UnsupportedFormatError("a folder, not a file (a benchmark tree is imported with "
                                     "scan_camargo_tree)", source)
    try:
        with p.open("rb") as fh:
            head = fh.read(8192)
    except FileNotFoundError:
        raise GaitDataError("file not found", source) from None
    except OSError as exc:
        raise GaitDataError(f"cannot read the file ({exc.strerror})", source) from None
    ext = p.suffix.lower()
    if not head.strip():
        raise GaitDataError("the file is empty", source)
    found = _sniff(p, head, ext)
    if found == "mat":
        if _camargo_place(p) is None:
            raise UnsupportedFormatError("a MATLAB file outside a Camargo benchmark tree "
                                         f"(<root>/ABxx/<date>/{MODE}/<sensor>/<trial>.mat)", source)
        return "camargo"
    if found:
        return found
    if ext in EXTENSIONS:
        raise GaitDataError(f"named {ext} but its content is not a valid {EXTENSIONS[ext].upper()} file "
                            f"(damaged, truncated or mislabelled{_HINTS.get(ext, '')})", source)
    raise UnsupportedFormatError(f"unknown file format{f' ({ext})' if ext else ''}; GSE Lab reads {READABLE}",
                                 source)


_READERS = {"c3d": read_c3d, "trc": read_trc, "mot": read_mot, "csv": read_csv}


def read(paths: str | Path | Iterable[str | Path]) -> Recording:
    """Read one file, or several files of one capture (e.g. a TRC with its MOT files) into one
    :class:`Recording`. Adds the pelvis pose from markers when the files give none."""
    if isinstance(paths, (str, Path)):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise GaitDataError("no file given")
    parts, seen_trials = [], set()
    for p in paths:
        fmt = detect_format(p)
        if fmt == "camargo":
            place = _camargo_place(p)
            if place in seen_trials:
                continue
            seen_trials.add(place)
            rec = read_camargo_trial(*place)
        else:
            rec = _READERS[fmt](p)
        parts.append((p, fmt, rec))
    rec = parts[0][2] if len(parts) == 1 else _merge(parts)
    rec.meta["sources"] = [p.name for p, _, _ in parts]
    _face_forward(rec)
    _add_pelvis_pose(rec)
    return rec


def _merge(parts: list[tuple[Path, str, Recording]]) -> Recording:
    out = Recording(meta={"format": [fmt for _, fmt, _ in parts]})
    owner: dict[str, Path] = {}
    for path, _, rec in parts:
        for name, stream in rec.streams.items():
            if name in owner:
                raise GaitDataError(f"both {owner[name].name} and {path.name} provide a {name!r} stream; "
                                    "give one file per kind of data", str(path))
            owner[name] = path
            out.add(stream)
        out.notes += [f"{path.name}: {n}" for n in rec.notes]
        if rec.events:
            out.events = (out.events or []) + rec.events
        for k, v in rec.meta.items():
            if k == "format":
                continue
            if k in out.meta and out.meta[k] != v:
                out.notes.append(f"{path.name}: meta {k}={v!r} differs from {out.meta[k]!r} of an earlier file; "
                                 "the earlier value is kept")
            else:
                out.meta.setdefault(k, v)
    if out.events:
        out.events.sort(key=lambda e: e.heel_strike_s if e.heel_strike_s is not None else e.toe_off_s)

    spans = {}
    for path, _, rec in parts:
        starts = [s.t0_s for s in rec.streams.values()]
        ends = [s.t0_s + (s.n_samples - 1) / s.rate_hz for s in rec.streams.values()]
        spans[path] = (min(starts), max(ends))
    for a, (a0, a1) in spans.items():
        for b, (b0, b1) in spans.items():
            if a != b and (a1 < b0 or b1 < a0):
                raise GaitDataError(f"{a.name} covers {a0:.3f}–{a1:.3f} s and {b.name} {b0:.3f}–{b1:.3f} s; "
                                    "files of one capture overlap in time", str(b))
    if "markers" in out.streams:
        m = out.streams["markers"]
        for name in ("ik", "joint_angles"):
            s = out.streams.get(name)
            if s is not None and owner[name] != owner["markers"] and s.rate_hz != m.rate_hz:
                raise GaitDataError(f"{owner[name].name} gives coordinates at {s.rate_hz:g} Hz but "
                                    f"{owner['markers'].name} has markers at {m.rate_hz:g} Hz; inverse kinematics "
                                    "of these markers would share their rate", str(owner[name]))
        for name, s in out.streams.items():
            if name.startswith("grf_") and owner[name] != owner["markers"]:
                ratio = s.rate_hz / m.rate_hz
                if abs(ratio - round(ratio)) > 1e-6:
                    out.notes.append(f"{name} at {s.rate_hz:g} Hz is not a whole multiple of the marker rate "
                                     f"{m.rate_hz:g} Hz")
    return out


def _add_pelvis_pose(rec: Recording) -> None:
    from gse.pelvis import pelvis_pose

    if not rec.has("markers") or rec.has("pelvis_position") or rec.has("pelvis_orientation"):
        return
    try:
        position, orientation = pelvis_pose(rec)
    except GaitDataError as exc:
        rec.notes.append(f"pelvis pose not computed: {exc}")
        return
    rec.add(position)
    rec.add(orientation)


_TRIPLETS = (("x", "y", "z"), ("fx", "fy", "fz"), ("tx", "ty", "tz"))


def _face_forward(rec: Recording) -> None:
    """Turn the lab axes by a multiple of 90° about z so that x is the walking direction.

    The direction is the horizontal displacement of the markers' centroid over the trial; a
    treadmill or in-place trial (under 1 m) or a diagonal walk (more than 20° off an axis) is left
    as it is. Turning by quarter turns keeps every number exact.
    """
    if not rec.has("markers"):
        return
    xyz = rec.stream("markers").data.reshape(rec.stream("markers").n_samples, -1, 3)
    with np.errstate(all="ignore"):
        with warnings.catch_warnings():  # frames where no marker is seen give NaN, quietly
            warnings.simplefilter("ignore", RuntimeWarning)
            centroid = np.nanmean(xyz, axis=1)
    valid = np.isfinite(centroid).all(axis=1)
    if valid.sum() < 2:
        return
    dx, dy = centroid[valid][-1, :2] - centroid[valid][0, :2]
    if np.hypot(dx, dy) < 1.0:
        return
    heading = np.degrees(np.arctan2(dy, dx))
    quarter = int(np.round(heading / 90.0)) % 4
    if abs(((heading - 90.0 * quarter) + 180.0) % 360.0 - 180.0) > 20.0:
        rec.notes.append(f"walking direction is {heading:.0f}° from the x axis, not along an axis; axes kept")
        return
    if quarter == 0:
        return
    for name, s in list(rec.streams.items()):
        rec.streams[name] = _turned(s, quarter)
    for plate in rec.meta.get("force_plates", []):
        if "corners_m" in plate:
            plate["corners_m"] = [list(_quarter_turn(np.array(c, dtype=float)[None], quarter)[0])
                                  for c in plate["corners_m"]]
    rec.notes.append(f"the subject walks along {('+x', '+y', '−x', '−y')[quarter]} in the file; lab axes turned "
                     f"by {(-90, 180, 90)[quarter - 1]:+d}° about z so that x is forward")


def _quarter_turn(xy: np.ndarray, quarter: int) -> np.ndarray:
    """Rotate (…, ≥2) vectors by −90°·quarter about z, exactly."""
    out = xy.copy()
    x, y = xy[..., 0], xy[..., 1]
    out[..., 0], out[..., 1] = {1: (y, -x), 2: (-x, -y), 3: (-y, x)}[quarter]
    return out


def _turned(s: Stream, quarter: int) -> Stream:
    data = s.data.copy()
    if s.frame == "lab":
        chans = s.channels
        groups = [[chans.index(c) for c in t] for t in _TRIPLETS if all(c in chans for c in t)]
        groups += [[chans.index(f"{c[:-2]}_{a}") for a in "xyz"] for c in chans
                   if c.endswith("_x") and all(f"{c[:-2]}_{a}" in chans for a in "yz")]
        for g in groups:
            data[:, g] = _quarter_turn(data[:, g], quarter)
    for channel in ("rotation", "pelvis_rotation"):
        if channel in s.channels and s.name in ("pelvis_orientation", "joint_angles"):
            j = s.channels.index(channel)
            data[:, j] = np.unwrap(np.angle(np.exp(1j * (data[:, j] - quarter * np.pi / 2))))
    return Stream(s.name, data, list(s.channels), s.rate_hz, s.units, s.frame, s.t0_s)
