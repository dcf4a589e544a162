"""Checks every reader applies: time base, gaps, required channels, plausible units.

Each check raises :class:`GaitDataError` naming the file (``source``) and what is wrong,
or returns what it repaired so the reader can list it in ``Recording.notes``.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PchipInterpolator

from gse.errors import GaitDataError
from gse.recording import Stream

MAX_GAP_S = 0.1  # longest run of missing samples that may be filled by interpolation
UNLOADED_N = 20.0  # below this vertical force a centre of pressure means nothing


def tidy_rate(rate: float) -> float:
    """A rate estimated from rounded time stamps, snapped to a whole number when that close."""
    nearest = round(rate)
    if nearest > 0 and abs(rate - nearest) <= 1e-4 * rate:
        return float(nearest)
    return float(rate)


def time_base(times: np.ndarray, source: str | None, what: str = "time column",
              stated_rate_hz: float | None = None) -> tuple[float, float]:
    """``(t0_s, rate_hz)`` of a regularly sampled time column, or a clear error.

    Stamps rounded by the file (e.g. 60 Hz written to 1 ms) are accepted: each stamp may sit
    up to a quarter of a sample period off the regular grid.
    """
    t = np.asarray(times, dtype=float)
    if t.size < 2:
        raise GaitDataError(f"{what}: needs at least two samples, found {t.size}", source)
    bad = ~np.isfinite(t)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise GaitDataError(f"{what}: time stamp {i + 1} is not a number", source)
    dt = np.diff(t)
    if (dt == 0).any():
        i = int(np.flatnonzero(dt == 0)[0])
        raise GaitDataError(f"{what}: duplicated time stamp {t[i]:.6g} s (samples {i + 1} and {i + 2})", source)
    if (dt < 0).any():
        i = int(np.flatnonzero(dt < 0)[0])
        raise GaitDataError(
            f"{what}: time is not monotonic, {t[i + 1]:.6g} s follows {t[i]:.6g} s (sample {i + 2})", source)
    rate = tidy_rate((t.size - 1) / (t[-1] - t[0]))
    if stated_rate_hz is not None:
        if not (np.isfinite(stated_rate_hz) and stated_rate_hz > 0):
            raise GaitDataError(f"the stated sampling rate {stated_rate_hz!r} is not a positive number", source)
        if abs(rate - stated_rate_hz) > 0.005 * stated_rate_hz:
            raise GaitDataError(
                f"the header states {stated_rate_hz:g} Hz but the {what} gives {rate:.6g} Hz", source)
        rate = float(stated_rate_hz)
    off = np.abs(t - (t[0] + np.arange(t.size) / rate))
    worst = int(np.argmax(off))
    if off[worst] > 0.25 / rate:
        raise GaitDataError(
            f"{what}: irregular sampling, the stamp at sample {worst + 1} ({t[worst]:.6g} s) is "
            f"{off[worst] * 1e3:.3g} ms off a regular {rate:.6g} Hz grid", source)
    return float(t[0]), rate


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Start and end (exclusive) of each run of True."""
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def fill_gaps(stream: Stream, source: str | None, notes: list[str], max_gap_s: float = MAX_GAP_S,
              keep_long: bool = False) -> Stream:
    """Fill runs of NaN up to ``max_gap_s`` (shape-preserving PCHIP inside, nearest value at the ends).

    A longer run is an error naming the channel, where it starts and how long it is, unless
    ``keep_long`` (marker trajectories, where occlusion is normal): then it stays NaN and is noted.
    """
    data = stream.data
    missing = np.isnan(data)
    if not missing.any():
        return stream
    data = data.copy()
    t = stream.time
    filled_runs, filled_samples, longest, kept = 0, 0, 0, []
    for j, name in enumerate(stream.channels):
        col_missing = missing[:, j]
        if not col_missing.any():
            continue
        if col_missing.all():
            if keep_long:
                kept.append(f"{name} (no data)")
                continue
            raise GaitDataError(f"channel {stream.name}.{name} holds no data (every sample is missing)", source)
        good = ~col_missing
        interp = None
        for a, b in _runs(col_missing):
            n = b - a
            if n / stream.rate_hz > max_gap_s + 1e-9:
                if keep_long:
                    kept.append(f"{name} {t[a]:.3f}-{t[b - 1]:.3f} s")
                    continue
                raise GaitDataError(
                    f"channel {stream.name}.{name}: {n / stream.rate_hz:.3f} s of missing data from "
                    f"{t[a]:.3f} s ({n} samples), longer than the {max_gap_s:g} s that may be filled", source)
            if a == 0:
                data[a:b, j] = data[b, j]
            elif b == len(t):
                data[a:b, j] = data[a - 1, j]
            else:
                if interp is None:
                    interp = np.flatnonzero(good)
                # PCHIP is local (a knot's slope depends on its two neighbours only), so four good
                # samples either side of the gap give exactly the global interpolant inside it
                k = np.searchsorted(interp, a)
                idx = interp[max(0, k - 4):k + 4]
                data[a:b, j] = (PchipInterpolator(idx, data[idx, j])(np.arange(a, b)) if idx.size > 1
                                else data[a - 1, j])
            filled_runs += 1
            filled_samples += n
            longest = max(longest, n)
    if filled_runs:
        notes.append(f"{stream.name}: filled {filled_runs} gap(s) of at most {max_gap_s:g} s "
                     f"({filled_samples} samples, longest {longest / stream.rate_hz * 1e3:.0f} ms) "
                     "by PCHIP interpolation")
    if kept:
        shown = "; ".join(kept[:8]) + (f"; … {len(kept) - 8} more" if len(kept) > 8 else "")
        notes.append(f"{stream.name}: gaps longer than {max_gap_s:g} s left missing: {shown}")
    return Stream(stream.name, data, list(stream.channels), stream.rate_hz, stream.units, stream.frame,
                  stream.t0_s)


def require(available, required, source: str | None, what: str) -> None:
    """Error naming every required channel (or stream, or column) that is absent."""
    have = set(available)
    absent = [r for r in required if r not in have]
    if absent:
        raise GaitDataError(f"{what} lacks required {'column' if len(absent) == 1 else 'columns'} "
                            f"{', '.join(absent)}", source)


# --- plausibility of units --------------------------------------------------------------------
# Limits are generous physical bounds for human gait; values outside them mean the unit is wrong.

def check_positions(values_m: np.ndarray, source: str | None, what: str, stated: str) -> None:
    """Marker positions (n, 3k) already converted to metres from the ``stated`` unit."""
    v = values_m[np.isfinite(values_m)]
    if v.size == 0:
        return
    biggest = float(np.max(np.abs(v)))
    if biggest > 100.0:
        raise GaitDataError(
            f"{what}: positions reach {biggest:.4g} m with the stated unit {stated!r}; that is not a lab "
            "(are the values in mm?)", source)
    extent = _extent(values_m)
    if values_m.shape[1] >= 6 and extent < 0.02:
        raise GaitDataError(
            f"{what}: all positions lie within {extent * 1e3:.3g} mm with the stated unit {stated!r}; "
            "a body is bigger than that (are the values in m?)", source)


def _extent(values: np.ndarray) -> float:
    """Largest spread, over the three axes, of (n, 3k) position columns."""
    cols = values.reshape(values.shape[0], -1, 3)
    spreads = []
    for axis in range(cols.shape[2]):
        a = cols[:, :, axis]
        a = a[np.isfinite(a)]
        if a.size:
            spreads.append(float(a.max() - a.min()))
    return max(spreads) if spreads else 0.0


def check_forces(vertical_n: list[np.ndarray], source: str | None, stated: str = "N") -> None:
    """Vertical forces of all plates in a file, in N after conversion from ``stated``."""
    peaks = [float(np.nanmax(np.abs(v))) for v in vertical_n if np.isfinite(v).any()]
    if not peaks:
        return
    peak = max(peaks)
    if 0.2 < peak < 10.0:
        raise GaitDataError(
            f"the largest vertical force is {peak:.3g} N with the stated unit {stated!r}; a person weighs "
            "far more (are the forces in kN?)", source)
    if peak > 2.0e4:
        raise GaitDataError(
            f"the largest vertical force is {peak:.4g} N with the stated unit {stated!r}; that is not "
            "walking (wrong unit or scale?)", source)


def check_cop(cop_m: np.ndarray, loaded: np.ndarray, source: str | None, what: str) -> None:
    """Centre of pressure (n, 3) in metres; only samples under load are meaningful."""
    v = cop_m[loaded]
    v = v[np.isfinite(v)]
    if v.size and float(np.max(np.abs(v))) > 50.0:
        raise GaitDataError(
            f"{what}: the centre of pressure under load reaches {float(np.max(np.abs(v))):.4g} m "
            "(are the values in mm?)", source)


def check_angles(values_rad: np.ndarray, source: str | None, what: str, stated: str) -> None:
    """Joint angles (n, k) in rad after conversion from the ``stated`` unit."""
    v = values_rad[np.isfinite(values_rad)]
    if v.size == 0:
        return
    biggest = float(np.max(np.abs(v)))
    if biggest > 3.0 * np.pi:
        raise GaitDataError(
            f"{what}: angles reach {biggest:.4g} rad with the stated unit {stated!r} "
            "(are the values in degrees?)", source)
    if values_rad.shape[1] >= 3 and values_rad.shape[0] > 10 and biggest < np.radians(2.0):
        raise GaitDataError(
            f"{what}: no angle exceeds {np.degrees(biggest):.3g} degrees with the stated unit {stated!r}; "
            "walking moves the joints more (are the values in radians?)", source)


def hold_unloaded_cop(cop: np.ndarray, vertical_n: np.ndarray) -> tuple[np.ndarray, int]:
    """Centre of pressure where the foot is unloaded, held at the nearest loaded value.

    Returns the new array and how many samples were replaced. With no load at all the
    centre of pressure is set to zero.
    """
    loaded = np.abs(vertical_n) >= UNLOADED_N
    n_unloaded = int((~loaded).sum())
    if n_unloaded == 0:
        return cop, 0
    out = cop.copy()
    if not loaded.any():
        out[:] = 0.0
        return out, n_unloaded
    idx = np.where(loaded, np.arange(len(loaded)), -1)
    last = np.maximum.accumulate(idx)
    first = int(np.flatnonzero(loaded)[0])
    last[last < 0] = first
    out[:] = cop[last]
    return out, n_unloaded
