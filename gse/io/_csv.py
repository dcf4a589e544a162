"""GSE Lab's CSV layout: a table a lab can make in a spreadsheet, with units stated per column.

::

    # gse-csv 1                                   (optional comment lines, any order)
    # meta subject_mass_kg=72.5
    # stream grf_right rate_hz=1000 frame=lab
    # event right 0.623 1.405
    time_s,grf_right.fx,grf_right.fy,grf_right.fz,markers.RASI_x,…
    s,N,N,N,mm,…
    0.000,12.1,3.0,705.2,612.3,…

The header names columns ``<stream>.<channel>``; the row under it gives each column's unit
(converted to SI on reading, and a wrong kind of unit for a known stream is an error). Streams
may have different rates in one table: an empty cell means "this stream has no sample at this
time", while ``NaN`` marks a missing value inside a stream's samples. Values follow the
recording conventions (lab frame x forward, y left, z up; knee flexion positive). See
``docs/formats.md``.
"""

from __future__ import annotations

import io
import json
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from gse.errors import GaitDataError
from gse.recording import GaitEvent, Recording, Stream

from ._text import read_text
from ._units import CANONICAL_QUANTITY, SI, parse_unit
from ._validate import (UNLOADED_N, check_angles, check_cop, check_forces, check_positions, fill_gaps,
                        hold_unloaded_cop, time_base)

MAGIC = "# gse-csv 1"
_NAN_TOKENS = {"nan", "na", "#n/a", "n/a"}
_DEFAULT_FRAME = {"joint_angles": "joint", "joint_moments": "joint", "ik": "joint", "emg": "sensor",
                  "analogs": "sensor"}


def read_csv(path: str | Path) -> Recording:
    source = str(path)
    text = read_text(path, source)
    lines = text.splitlines()
    comments, k = [], 0
    while k < len(lines) and (lines[k].startswith("#") or not lines[k].strip()):
        comments.append(lines[k])
        k += 1
    if k + 1 >= len(lines):
        raise GaitDataError("a GSE CSV needs a header row, a units row and data rows", source)
    header = [h.strip() for h in lines[k].split(",")]
    units = [u.strip() for u in lines[k + 1].split(",")]
    if header[0] not in ("time_s", "time"):
        raise GaitDataError(f"the first column must be 'time_s', found {header[0]!r}", source)
    if len(units) != len(header):
        raise GaitDataError(f"the units row (line {k + 2}) has {len(units)} cells for {len(header)} columns",
                            source)
    if len(set(header)) != len(header):
        dup = sorted({h for h in header if header.count(h) > 1})
        raise GaitDataError(f"columns appear twice: {', '.join(dup)}", source)
    if all(_is_number(u) for u in units):
        raise GaitDataError(f"line {k + 2} must state each column's unit (s, m, N, rad, V, …); it holds numbers",
                            source)
    meta, events, stream_opts = _comments(comments, source)
    try:
        frame = pd.read_csv(io.StringIO("\n".join(lines[k + 2:])), header=None, names=range(len(header)),
                            dtype=str, na_filter=False, index_col=False, skip_blank_lines=True)
    except (ValueError, pd.errors.ParserError) as exc:
        raise GaitDataError(f"cannot parse the table ({exc})", source) from None
    if len(frame) < 2:
        raise GaitDataError("fewer than two data rows", source)
    cells = frame.to_numpy(dtype=str)
    present = np.char.strip(cells) != ""
    values = _numbers(cells, present, header, k + 3, source)

    q, tf, _ = parse_unit(units[0], source, "time")
    if q != "time":
        raise GaitDataError(f"the time column's unit is {units[0]!r}, not a time", source)
    if not present[:, 0].all():
        row = int(np.flatnonzero(~present[:, 0])[0])
        raise GaitDataError(f"row {k + 3 + row} has no time", source)
    times = values[:, 0] * tf

    groups: dict[str, list[int]] = {}
    for j, h in enumerate(header[1:], start=1):
        if "." not in h:
            raise GaitDataError(f"column {h!r} must be named <stream>.<channel>", source)
        groups.setdefault(h.split(".", 1)[0], []).append(j)
    notes: list[str] = []
    rec = Recording(meta={"format": "csv", **meta}, notes=notes, events=events)
    for name, cols in groups.items():
        rec.add(_stream(name, cols, header, units, values, present, times, stream_opts.get(name, {}), source,
                        notes))
    _check_and_repair(rec, source, notes)
    return rec


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _comments(comments: list[str], source: str):
    meta, events, opts = {}, None, {}
    for line in comments:
        words = line.lstrip("#").split()
        if len(words) < 2:
            continue
        if words[0] == "meta" and "=" in words[1]:
            key, val = " ".join(words[1:]).split("=", 1)
            try:
                meta[key.strip()] = json.loads(val)
            except json.JSONDecodeError:
                meta[key.strip()] = val.strip()
            except RecursionError:
                raise GaitDataError(f"meta {key.strip()}: the JSON value is nested too deeply", source) from None
        elif words[0] == "event":
            if len(words) != 4:
                raise GaitDataError(f"'{line.strip()}': an event line is '# event <side> <heel_strike_s> "
                                    "<toe_off_s>' with '-' for an unknown value", source)
            side = None if words[1] == "-" else words[1]
            try:
                hs, to = (None if w == "-" else float(w) for w in words[2:4])
            except ValueError:
                raise GaitDataError(f"'{line.strip()}': event times must be numbers or '-'", source) from None
            events = (events or []) + [GaitEvent(side, hs, to)]
        elif words[0] == "stream":
            o = {}
            for w in words[2:]:
                if "=" in w:
                    a, b = w.split("=", 1)
                    o[a] = b
            opts[words[1]] = o
    return meta, events, opts


def _numbers(cells: np.ndarray, present: np.ndarray, header: list[str], first_line: int, source: str):
    out = np.full(cells.shape, np.nan)
    for j in range(cells.shape[1]):
        col = cells[:, j]
        nums = pd.to_numeric(pd.Series(np.where(present[:, j], col, "nan")), errors="coerce").to_numpy()
        bad = np.isnan(nums) & present[:, j] & ~np.isin(np.char.lower(np.char.strip(col)), list(_NAN_TOKENS))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise GaitDataError(f"line {first_line + i}, column {header[j]}: {col[i].strip()[:30]!r} is not a "
                                "number", source)
        out[:, j] = nums
    return out


def _stream(name, cols, header, units, values, present, times, opts, source, notes) -> Stream:
    rows = present[:, cols].any(axis=1)
    if rows.sum() < 2:
        raise GaitDataError(f"stream {name} has fewer than two samples", source)
    partial = present[np.ix_(rows, cols)]
    if not partial.all():
        r = int(np.flatnonzero(~partial.all(axis=1))[0])
        raise GaitDataError(f"stream {name}: the row at {times[rows][r]:.6g} s leaves some of its columns empty "
                            "(write NaN for a missing value)", source)
    stated = float(opts["rate_hz"]) if "rate_hz" in opts else None
    t0, rate = time_base(times[rows], source, f"time of stream {name}", stated_rate_hz=stated)
    expected = CANONICAL_QUANTITY.get(name)
    quantity, data, converted = None, [], set()
    for j in cols:
        q, f, _ = parse_unit(units[j], source, header[j])
        if expected and q != expected:
            raise GaitDataError(f"column {header[j]} is in {units[j] or 'no unit'!r} but {name} holds a {expected} "
                                f"({SI[expected]})", source)
        if quantity is not None and q != quantity:
            raise GaitDataError(f"stream {name} mixes units ({units[cols[0]]!r} and {units[j]!r})", source)
        quantity = q
        data.append(values[rows, j] * f)
        if f != 1.0:
            converted.add(units[j])
    if converted:
        notes.append(f"{name}: {', '.join(sorted(converted))} → {SI[quantity]}")
    return Stream(name, np.column_stack(data), [header[j].split(".", 1)[1] for j in cols], rate, SI[quantity],
                  opts.get("frame", _DEFAULT_FRAME.get(name, "lab")), t0)


def _check_and_repair(rec: Recording, source: str, notes: list[str]) -> None:
    if rec.has("markers"):
        m = rec.stream("markers")
        if len(m.channels) % 3 == 0 and all(c.endswith(("_x", "_y", "_z")) for c in m.channels):
            check_positions(m.data, source, "markers", "as stated")
        rec.add(fill_gaps(m, source, notes, keep_long=True))
    if rec.has("joint_angles"):
        check_angles(rec.stream("joint_angles").data, source, "joint_angles", "as stated")
    grfs = [s for n, s in rec.streams.items() if n.startswith("grf_") and not n.startswith("grf_moment_")]
    check_forces([s.channel("fz") for s in grfs if s.has("fz")], source)
    for name in list(rec.streams):
        if name != "markers":
            rec.add(fill_gaps(rec.stream(name), source, notes))
    for name in list(rec.streams):
        if not name.startswith("cop_"):
            continue
        key = name[len("cop_"):]
        cop, grf = rec.stream(name), rec.streams.get(f"grf_{key}")
        if grf is None or not grf.has("fz") or grf.n_samples != cop.n_samples or grf.rate_hz != cop.rate_hz:
            continue
        check_cop(cop.data, np.abs(grf.channel("fz")) >= UNLOADED_N, source, name)
        held, n = hold_unloaded_cop(cop.data, grf.channel("fz"))
        if n:
            notes.append(f"{name}: {n} samples with vertical force below {UNLOADED_N:g} N held at the nearest "
                         "loaded value")
            rec.add(Stream(name, held, cop.channels, cop.rate_hz, cop.units, cop.frame, cop.t0_s))


def write_csv(recording: Recording, path: str | Path, streams: list[str] | None = None) -> None:
    """Streams (all by default) as one GSE CSV; different rates share the table through empty cells."""
    names = streams if streams is not None else list(recording.streams)
    chosen = [recording.stream(n) for n in names]
    if not chosen:
        raise GaitDataError("nothing to write: the recording has no streams", "recording")
    for s in chosen:
        if "." in s.name or "," in s.name or any("," in c for c in s.channels):
            raise GaitDataError(f"stream {s.name!r}: names in a CSV cannot hold ',' (nor '.' in a stream name)",
                                "recording")
    keys = [np.round(s.time * 1e9).astype(np.int64) for s in chosen]
    grid = np.unique(np.concatenate(keys))
    columns = {"time_s": [f"{k / 1e9:.9f}" for k in grid]}
    unit_row = ["s"]
    for s, key in zip(chosen, keys):
        where = np.searchsorted(grid, key)
        for j, ch in enumerate(s.channels):
            col = np.full(len(grid), "", dtype=object)
            col[where] = [("NaN" if math.isnan(v) else repr(float(v))) for v in s.data[:, j]]
            columns[f"{s.name}.{ch}"] = col
            unit_row.append(s.units)
    head = [MAGIC]
    for k, v in recording.meta.items():
        if isinstance(v, (int, float, str, bool)) and k != "format":
            head.append(f"# meta {k}={json.dumps(v)}")
    for s in chosen:
        head.append(f"# stream {s.name} rate_hz={s.rate_hz!r} frame={s.frame}")
    for e in recording.events or []:
        f = lambda v: "-" if v is None else repr(float(v))  # noqa: E731
        head.append(f"# event {e.side or '-'} {f(e.heel_strike_s)} {f(e.toe_off_s)}")
    table = pd.DataFrame(columns)
    body = table.to_csv(index=False, header=False, lineterminator="\n")
    text = "\n".join(head) + "\n" + ",".join(columns) + "\n" + ",".join(unit_row) + "\n" + body
    tmp = Path(f"{path}.part")
    tmp.write_text(text)
    os.replace(tmp, path)
