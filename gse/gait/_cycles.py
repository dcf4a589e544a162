"""Gait cycles (heel strike to the next heel strike of the same foot), normalised to 0–100 %."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gse.errors import GaitDataError
from gse.gait._events import DEFAULT_THRESHOLD_N, side_vertical_force
from gse.gait._kinematics import marker_joint_angles
from gse.gait._smoothing import smooth
from gse.recording import SIDE_SUFFIX, SIDES, GaitEvent, Recording

PERCENT = np.linspace(0.0, 100.0, 101)

# A cycle longer than this many times the median cycle spans a missed heel strike
# (a foot off the plates overground, a data gap) and is not a gait cycle.
_MAX_CYCLE_RATIO = 1.5

# Differentiating an angle: Gaussian scale-space width (s). Gait content lies below ~6 Hz; at
# 10 ms the filter keeps 98 % of a 3 Hz component and removes marker/IK jitter.
VELOCITY_SIGMA_S = 0.01

JOINTS = ("hip", "knee", "ankle")
_ANGLE_CHANNEL = {"hip": "hip_flexion", "knee": "knee_flexion", "ankle": "ankle_dorsiflexion"}

QUANTITIES = ("grf_vertical",) + tuple(f"{j}_{k}" for j in JOINTS for k in ("angle", "velocity", "moment"))


@dataclass(frozen=True)
class GaitCycle:
    side: str
    start_s: float  # heel strike
    end_s: float  # next heel strike of the same foot
    toe_off_s: float | None  # inside the cycle, when known

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    @property
    def stance_percent(self) -> float | None:
        if self.toe_off_s is None:
            return None
        return 100.0 * (self.toe_off_s - self.start_s) / self.duration_s


@dataclass
class CycleBand:
    """Mean ± SD over cycles of one quantity on one side, at 0, 1, …, 100 % of the cycle (SI units)."""

    quantity: str
    side: str
    units: str
    percent: np.ndarray
    mean: np.ndarray
    sd: np.ndarray
    n: int
    curves: np.ndarray  # (n, 101)
    cycles: list[GaitCycle] = field(default_factory=list)

    def to_dict(self) -> dict:
        """The ``/trials/{id}/cycles`` document; angles in degrees there, NaN as null."""
        scale, units = _display_units(self.units)
        return {"quantity": self.quantity, "side": self.side,
                "percent": [float(p) for p in self.percent],
                "mean": _json_list(self.mean * scale), "sd": _json_list(self.sd * scale),
                "n": int(self.n), "units": units}


def gait_cycles(events: list[GaitEvent]) -> dict[str, list[GaitCycle]]:
    """Complete cycles per side from consecutive heel strikes of that side."""
    out: dict[str, list[GaitCycle]] = {}
    for side in SIDES:
        stances = sorted((e for e in events if e.side == side and e.heel_strike_s is not None),
                         key=lambda e: e.heel_strike_s)
        cycles = []
        for a, b in zip(stances, stances[1:]):
            if b.heel_strike_s <= a.heel_strike_s:
                continue
            to = a.toe_off_s if a.toe_off_s is not None and a.heel_strike_s < a.toe_off_s < b.heel_strike_s \
                else None
            cycles.append(GaitCycle(side, float(a.heel_strike_s), float(b.heel_strike_s), to))
        out[side] = cycles
    durations = [c.duration_s for cs in out.values() for c in cs]
    if len(durations) >= 2:
        limit = _MAX_CYCLE_RATIO * float(np.median(durations))
        out = {side: [c for c in cs if c.duration_s <= limit] for side, cs in out.items()}
    return out


def quantity_signal(recording: Recording, quantity: str, side: str, *,
                    threshold_n: float = DEFAULT_THRESHOLD_N) -> tuple[np.ndarray, np.ndarray, str] | None:
    """(time, values, units) of one quantity on one side in SI units, or None if the file lacks it.

    ``threshold_n`` matters only for unassigned force plates, whose contacts are split by foot.
    """
    if side not in SIDES:
        raise GaitDataError(f"side must be 'right' or 'left', got {side!r}")
    if quantity == "grf_vertical":
        tf = side_vertical_force(recording, side, threshold_n)
        return None if tf is None else (tf[0], tf[1], "N")
    joint, _, kind = quantity.partition("_")
    if joint not in JOINTS or kind not in ("angle", "velocity", "moment"):
        raise GaitDataError(f"unknown gait quantity {quantity!r} (known: {', '.join(QUANTITIES)})")
    s = SIDE_SUFFIX[side]
    if kind == "moment":
        stream = recording.streams.get("joint_moments")
        name = f"{_ANGLE_CHANNEL[joint]}_moment_{s}"
        if stream is None or not stream.has(name):
            return None
        return stream.time, stream.channel(name), "N·m"
    # the file's joint angles when it has any, else sagittal angles from its markers
    stream = recording.streams.get("joint_angles") or marker_joint_angles(recording)
    name = f"{_ANGLE_CHANNEL[joint]}_{s}"
    if stream is None or not stream.has(name):
        return None
    angle = stream.channel(name)
    if kind == "angle":
        return stream.time, angle, "rad"
    velocity = np.gradient(smooth(angle, stream.rate_hz, VELOCITY_SIGMA_S)) * stream.rate_hz
    return stream.time, velocity, "rad/s"


def normalise_cycles(time: np.ndarray, values: np.ndarray, cycles: list[GaitCycle]) -> tuple[np.ndarray, np.ndarray]:
    """Resample each cycle at 0…100 % → (curves (m, 101), indices of the cycles kept).

    A cycle is kept when the signal covers it and has no NaN inside it.
    """
    if not cycles or time.size < 2:
        return np.empty((0, PERCENT.size)), np.empty(0, dtype=int)
    start = np.array([c.start_s for c in cycles])
    end = np.array([c.end_s for c in cycles])
    tol = 0.5 / max((time.size - 1) / (time[-1] - time[0]), 1e-9)
    covered = (start >= time[0] - tol) & (end <= time[-1] + tol)
    at = start[:, None] + (end - start)[:, None] * (PERCENT[None, :] / 100.0)
    curves = np.interp(at, time, values)
    if np.isnan(values).any():
        i0 = np.searchsorted(time, start, "left")
        i1 = np.searchsorted(time, end, "right")
        bad = np.isnan(values)
        nan_count = np.concatenate([[0], np.cumsum(bad)])
        covered &= (nan_count[np.minimum(i1 + 1, time.size)] - nan_count[np.maximum(i0 - 1, 0)]) == 0
    keep = np.flatnonzero(covered)
    return curves[keep], keep


# A cycle's ground reaction force counts when the foot is on a force plate for this share of its stance
# (overground, most strides miss the plates: their force is zero, not the foot's).
LOADED_STANCE_SHARE = 0.9


def loaded_cycles(time: np.ndarray, fz: np.ndarray, cycles: list[GaitCycle],
                  threshold_n: float = DEFAULT_THRESHOLD_N) -> list[GaitCycle]:
    """The cycles whose stance (heel strike to toe off) carries vertical force above ``threshold_n`` for
    at least :data:`LOADED_STANCE_SHARE` of its samples: the strides whose force the recording measured."""
    out = []
    for c in cycles:
        end = c.toe_off_s if c.toe_off_s is not None else c.start_s + 0.6 * c.duration_s
        sel = (time >= c.start_s) & (time <= end)
        if sel.sum() >= 2 and np.mean(np.nan_to_num(fz[sel]) > threshold_n) >= LOADED_STANCE_SHARE:
            out.append(c)
    return out


def cycle_band(recording: Recording, events: list[GaitEvent], quantity: str, side: str) -> CycleBand:
    """Mean ± SD band of ``quantity`` over ``side``'s complete cycles (n = 0 when none are usable)."""
    signal = quantity_signal(recording, quantity, side)
    if signal is None:
        raise GaitDataError(f"the recording has no data for {quantity} on the {side} side")
    cycles = gait_cycles(events)[side]
    if quantity == "grf_vertical":
        cycles = loaded_cycles(signal[0], signal[1], cycles)
    return _band(quantity, side, signal, cycles)


def _band(quantity: str, side: str, signal, cycles: list[GaitCycle]) -> CycleBand:
    time, values, units = signal
    curves, keep = normalise_cycles(time, values, cycles)
    n = curves.shape[0]
    mean = curves.mean(axis=0) if n else np.full(PERCENT.size, np.nan)
    sd = curves.std(axis=0, ddof=1) if n > 1 else np.full(PERCENT.size, np.nan)
    return CycleBand(quantity, side, units, PERCENT.copy(), mean, sd, n, curves, [cycles[i] for i in keep])


def _display_units(units: str) -> tuple[float, str]:
    if units == "rad":
        return float(np.degrees(1.0)), "deg"
    if units == "rad/s":
        return float(np.degrees(1.0)), "deg/s"
    return 1.0, units


def _json_list(a: np.ndarray) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in np.asarray(a, dtype=float)]
