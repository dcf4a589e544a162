"""Benchmark → OSL data conversion (paper section II-D-1) and the fitted :class:`Normalization`.

Each step is a small function over arrays, applied in this order by :func:`osl_signals` and
:meth:`Normalization.apply`:

1. F_z = GRF_z / (m·g), body mass in kg (1 kHz).
2. Sign flips to the OSL's conventions: θ_thigh = −(benchmark hip flexion); θ_knee = −knee_angle_r
   (the benchmark's knee flexion is negative, the OSL's positive); the ankle keeps its sign
   (dorsiflexion positive in both). Radians → degrees here: eq. 2, 4 and 6 work in degrees.
3. Forward 200 ms RMS envelopes of the five EMG channels (1 kHz); the value at t is the RMS over
   [t, t + 200 ms), so the last 200 ms of a trial have none and are dropped.
4. Eq. 4 synthetic stiffness and damping from F_z and the envelopes (1 kHz).
5. F_z and the synthetic parameters down to the 200 Hz grid of the joint angles (a centred
   5-sample mean, then sampling at the angle times).
6. Eq. 2 percentile offsets (knee 25th, ankle 70th percentile over the training subjects' samples).
7. Eq. 3 mid-stance knee constraint θ_knee ← θ_knee·(1 − F_z)².
8. Eq. 5 scaling of the synthetic parameters by their training 5th/95th percentiles, clipped to [0, 1].
9. Eq. 6 network units v_n = 0.1·v/g_v + 0.5 (g_v = 1 for F_z, 36 for angles in degrees).

Steps 1–5 need no fitted state (:func:`osl_signals`); 6–9 use the percentiles that
:meth:`Normalization.fit` takes from training subjects only.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from gse.errors import GaitDataError, ModelError
from gse.recording import EMG_CHANNELS, Recording

GRAVITY = 9.80665
RATE_HZ = 200.0
RMS_WINDOW_S = 0.2
KNEE_PERCENTILE = 25.0
ANKLE_PERCENTILE = 70.0
SCALE_PERCENTILES = (5.0, 95.0)
INPUT_GAINS = {"fz": 1.0, "thigh": 36.0, "knee": 36.0, "ankle": 36.0}
# Table I: generic impedance ranges the [0, 1] network outputs are scaled to (N·m/deg, N·m·s/deg)
IMPEDANCE_RANGES = {"k_knee": (3.0, 5.0), "k_ankle": (3.0, 8.0), "b_knee": (0.05, 0.5), "b_ankle": (0.05, 0.15)}
IMPEDANCE_OUTPUTS = ("k_knee", "k_ankle", "b_knee", "b_ankle")
EQUILIBRIUM_OUTPUTS = ("theta_eq_knee", "theta_eq_ankle")
INPUTS = ("fz", "thigh", "knee", "ankle")
EQUILIBRIUM_INPUTS = ("fz", "thigh")
WINDOW = 50  # samples of 5 ms = 250 ms, the networks' input window
# the OSL-DNN paper's bypass test, Table II: RMSD (deg) per able-bodied subject AB1, AB2, AB3
PAPER_BYPASS_RMSD_DEG = {"thigh": (11.53, 14.71, 6.84), "knee": (9.59, 15.33, 6.44), "ankle": (5.79, 5.41, 7.17)}
# what each network reads and predicts (gse.osl.networks builds them from this; the API checks a
# registry model against it without importing torch)
NETWORK_CHANNELS = {"equilibrium": (EQUILIBRIUM_INPUTS, EQUILIBRIUM_OUTPUTS),
                    "impedance": (INPUTS, IMPEDANCE_OUTPUTS)}

# The benchmark's ``ik`` columns (OpenSim names and signs) and the canonical ``joint_angles`` ones
_IK_COLUMNS = {"thigh": "hip_flexion_r", "knee": "knee_angle_r", "ankle": "ankle_angle_r"}
_CANONICAL_COLUMNS = {"thigh": "hip_flexion_r", "knee": "knee_flexion_r", "ankle": "ankle_dorsiflexion_r"}


# ---------------------------------------------------------------------------- steps 1–5 and 9


def vertical_load_fraction(grf_z_n: np.ndarray, body_mass_kg: float) -> np.ndarray:
    """F_z: vertical ground reaction in body weights (step 1)."""
    if not (np.isfinite(body_mass_kg) and body_mass_kg > 0):
        raise GaitDataError(f"body mass must be a positive number of kg, got {body_mass_kg!r}")
    return np.asarray(grf_z_n, dtype=float) / (body_mass_kg * GRAVITY)


def osl_thigh_deg(hip_flexion_rad: np.ndarray) -> np.ndarray:
    """OSL thigh angle (deg) from the benchmark's hip flexion (rad): the sign is reversed."""
    return -np.degrees(hip_flexion_rad)


def osl_knee_deg(knee_angle_rad: np.ndarray) -> np.ndarray:
    """OSL knee angle (deg, flexion positive) from the benchmark's knee_angle_r (rad, flexion negative)."""
    return -np.degrees(knee_angle_rad)


def knee_offset(knee_deg: np.ndarray, knee_p25_deg: float) -> np.ndarray:
    """Eq. 2, knee: θ = max{0, θ_subject − θ^25}."""
    return np.maximum(0.0, np.asarray(knee_deg, dtype=float) - knee_p25_deg)


def ankle_offset(ankle_deg: np.ndarray, ankle_p70_deg: float) -> np.ndarray:
    """Eq. 2, ankle: θ = θ_subject − θ^70."""
    return np.asarray(ankle_deg, dtype=float) - ankle_p70_deg


def mid_stance_knee(knee_deg: np.ndarray, fz: np.ndarray) -> np.ndarray:
    """Eq. 3: θ_knee ← θ_knee·(1 − F_z)², which straightens the knee under load."""
    return np.asarray(knee_deg, dtype=float) * (1.0 - np.asarray(fz, dtype=float)) ** 2


def forward_rms_envelope(emg: np.ndarray, rate_hz: float, window_s: float = RMS_WINDOW_S) -> np.ndarray:
    """RMS over [t, t + window) for every sample t, along axis 0; NaN where the window runs past the end."""
    x = np.asarray(emg, dtype=float)
    n_win = int(round(window_s * rate_hz))
    if n_win < 1:
        raise GaitDataError(f"an RMS window of {window_s} s is empty at {rate_hz} Hz")
    squares = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x * x, axis=0)])
    out = np.full(x.shape, np.nan)
    n_full = x.shape[0] - n_win + 1
    if n_full > 0:
        mean_square = (squares[n_win:n_win + n_full] - squares[:n_full]) / n_win
        out[:n_full] = np.sqrt(np.maximum(mean_square, 0.0))
    return out


def synthetic_impedance(fz: np.ndarray, envelopes: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Eq. 4 from F_z and the RMS envelopes keyed by the benchmark's EMG channel names."""
    gm, vm, bf = envelopes["gluteusmedius"], envelopes["vastusmedialis"], envelopes["bicepsfemoris"]
    g, ta = envelopes["gastrocmed"], envelopes["tibialisanterior"]
    return {"k_knee": fz * (gm + vm + bf), "k_ankle": fz * (gm + g + ta),
            "b_knee": vm * bf, "b_ankle": g * ta}


def percentile_scale(p: np.ndarray, p5: float, p95: float) -> np.ndarray:
    """Eq. 5, bounded: (p − p5)/(p95 − p5) clipped to [0, 1]."""
    spread = p95 - p5
    if not spread > 0:
        raise ModelError(f"the 5th and 95th percentiles coincide ({p5}); the parameter carries no signal")
    return np.clip((np.asarray(p, dtype=float) - p5) / spread, 0.0, 1.0)


def downsample(x: np.ndarray, rate_hz: float, t0_s: float, times_s: np.ndarray) -> np.ndarray:
    """Values of a signal sampled at ``rate_hz`` (from ``t0_s``) at ``times_s`` (step 5).

    The signal is first averaged over a centred window as long as one output period (5 samples for
    1 kHz → 200 Hz), which removes what the coarser grid cannot carry, then interpolated linearly.
    The window shrinks at the ends of the record; ``times_s`` must lie inside it.
    """
    x = np.asarray(x, dtype=float)
    if len(times_s) > 1:
        out_rate = 1.0 / float(np.median(np.diff(times_s)))
    else:
        out_rate = rate_hz
    width = max(1, int(round(rate_hz / out_rate)))
    if width > 1:
        half = width // 2
        csum = np.concatenate([np.zeros((1,) + x.shape[1:]), np.cumsum(x, axis=0)])
        idx = np.arange(x.shape[0])
        lo = np.clip(idx - half, 0, x.shape[0])
        hi = np.clip(idx - half + width, 0, x.shape[0])
        count = (hi - lo).reshape((-1,) + (1,) * (x.ndim - 1))
        x = (csum[hi] - csum[lo]) / count
    src_t = t0_s + np.arange(x.shape[0]) / rate_hz
    if x.ndim == 1:
        return np.interp(times_s, src_t, x)
    return np.column_stack([np.interp(times_s, src_t, x[:, j]) for j in range(x.shape[1])])


def network_units(v: np.ndarray, name: str) -> np.ndarray:
    """Eq. 6: v_n = 0.1·v/g_v + 0.5 (F_z in body weights, angles in degrees)."""
    return 0.1 * np.asarray(v, dtype=float) / INPUT_GAINS[name] + 0.5


def physical_units(v_n: np.ndarray, name: str) -> np.ndarray:
    """Inverse of eq. 6."""
    return (np.asarray(v_n, dtype=float) - 0.5) * INPUT_GAINS[name] / 0.1


# ---------------------------------------------------------------------------- one trial


@dataclass
class OSLSignals:
    """One benchmark trial on the 200 Hz grid after steps 1–5 (nothing fitted yet).

    Angles in degrees (OSL signs), ``fz`` in body weights, ``impedance`` the raw eq.-4 values.
    ``heel_strikes`` are sample indices of right heel strikes on this grid.
    """

    subject: str
    trial: str
    speed_mps: float
    body_mass_kg: float
    time_s: np.ndarray
    fz: np.ndarray
    thigh_deg: np.ndarray
    knee_deg: np.ndarray
    ankle_deg: np.ndarray
    impedance: dict[str, np.ndarray]
    heel_strikes: np.ndarray

    @property
    def n_samples(self) -> int:
        return int(self.time_s.shape[0])


@dataclass
class ConvertedTrial:
    """One trial in network units: ``inputs`` (n, 4) = eq.-6 (F_z, θ_thigh, θ_knee, θ_ankle);
    ``angles`` (n, 2) = eq.-6 knee and ankle (the equilibrium targets, read 20 samples later);
    ``impedance`` (n, 4) = eq.-5 k_knee, k_ankle, b_knee, b_ankle in [0, 1]."""

    signals: OSLSignals
    inputs: np.ndarray
    angles: np.ndarray
    impedance: np.ndarray

    @property
    def subject(self) -> str:
        return self.signals.subject

    @property
    def trial(self) -> str:
        return self.signals.trial


def _trial_name(rec: Recording) -> str:
    subject = rec.meta.get("subject", "?")
    return f"{subject}/{rec.meta.get('trial', '?')}"


def _finite_columns(rec: Recording, stream_name: str, channels: Sequence[str]) -> np.ndarray:
    source = _trial_name(rec)
    try:
        stream = rec.stream(stream_name)
        data = stream.columns(list(channels))
    except GaitDataError as exc:
        raise GaitDataError(str(exc), source=source) from None
    bad = ~np.isfinite(data)
    if bad.any():
        counts = bad.sum(axis=0)
        named = ", ".join(f"{c} ({k} of {len(data)})" for c, k in zip(channels, counts) if k)
        raise GaitDataError(f"stream {stream_name!r} has non-finite samples in {named}", source=source)
    return data


def osl_signals(rec: Recording) -> OSLSignals:
    """Steps 1–5 for one benchmark trial (see the module docstring for the streams it reads)."""
    source = _trial_name(rec)
    meta = rec.meta
    subject = meta.get("subject")
    if not subject:
        raise GaitDataError("the trial names no subject (meta['subject'])", source=source)
    mass = meta.get("subject_mass_kg")
    if mass is None or not np.isfinite(mass) or mass <= 0:
        raise GaitDataError(f"the trial has no usable subject mass (meta['subject_mass_kg'] = {mass!r})",
                            source=source)
    speed = meta.get("speed_mps")
    if speed is None or not np.isfinite(speed) or speed <= 0:
        raise GaitDataError(f"the trial has no treadmill speed (meta['speed_mps'] = {speed!r})", source=source)

    if rec.has("ik"):
        angle_stream, columns, knee_sign = "ik", _IK_COLUMNS, -1.0
    elif rec.has("joint_angles"):
        angle_stream, columns, knee_sign = "joint_angles", _CANONICAL_COLUMNS, 1.0
    else:
        raise GaitDataError("the trial has no joint angles (an 'ik' or 'joint_angles' stream)", source=source)
    for needed in ("grf_right", "emg"):
        if not rec.has(needed):
            raise GaitDataError(f"the trial has no {needed!r} stream (has: {', '.join(sorted(rec.streams))})",
                                source=source)
    ik = rec.stream(angle_stream)
    angles = _finite_columns(rec, angle_stream, [columns["thigh"], columns["knee"], columns["ankle"]])
    grf = rec.stream("grf_right")
    grf_z = _finite_columns(rec, "grf_right", ["fz"])[:, 0]
    emg = rec.stream("emg")
    emg_data = _finite_columns(rec, "emg", list(EMG_CHANNELS))

    # the 200 Hz grid: the angle samples' span, cut to where load and a full EMG window exist
    start = max(ik.t0_s, grf.t0_s, emg.t0_s)
    stop = min(ik.t0_s + (ik.n_samples - 1) / ik.rate_hz,
               grf.t0_s + (grf.n_samples - 1) / grf.rate_hz,
               emg.t0_s + (emg.n_samples - 1 - 3) / emg.rate_hz - RMS_WINDOW_S)
    n = int(np.floor((stop - start) * RATE_HZ + 1e-9)) + 1
    if n < 1:
        raise GaitDataError("angles, load and EMG do not overlap in time", source=source)
    time_s = start + np.arange(n) / RATE_HZ

    fz_1k = vertical_load_fraction(grf_z, mass)
    envelopes = forward_rms_envelope(emg_data, emg.rate_hz)
    fz_at_emg = np.interp(emg.t0_s + np.arange(emg.n_samples) / emg.rate_hz, grf.time, fz_1k)
    raw_k_b = synthetic_impedance(fz_at_emg, {c: envelopes[:, j] for j, c in enumerate(EMG_CHANNELS)})
    impedance = {name: downsample(np.nan_to_num(v), emg.rate_hz, emg.t0_s, time_s) for name, v in raw_k_b.items()}

    ik_rad = np.column_stack([np.interp(time_s, ik.time, angles[:, j]) for j in range(3)])
    ankle_deg = np.degrees(ik_rad[:, 2])
    knee_deg = osl_knee_deg(ik_rad[:, 1]) if knee_sign < 0 else np.degrees(ik_rad[:, 1])
    fz = downsample(fz_1k, grf.rate_hz, grf.t0_s, time_s)

    heel = [e.heel_strike_s for e in (rec.events or []) if e.side in ("right", None) and e.heel_strike_s is not None]
    if heel:
        strikes = np.round((np.asarray(sorted(heel)) - start) * RATE_HZ).astype(int)
        strikes = strikes[(strikes >= 0) & (strikes < n)]
    else:
        strikes = heel_strikes_from_load(fz, RATE_HZ)
    return OSLSignals(subject=str(subject), trial=str(meta.get("trial", "?")), speed_mps=float(speed),
                      body_mass_kg=float(mass), time_s=time_s, fz=fz, thigh_deg=osl_thigh_deg(ik_rad[:, 0]),
                      knee_deg=knee_deg, ankle_deg=ankle_deg, impedance=impedance, heel_strikes=strikes)


def heel_strikes_from_load(fz: np.ndarray, rate_hz: float, threshold: float = 0.1,
                           min_stance_s: float = 0.2, min_swing_s: float = 0.1) -> np.ndarray:
    """Indices where F_z rises through ``threshold`` after a swing and stays up for a stance."""
    loaded = np.asarray(fz) > threshold
    rises = np.flatnonzero(loaded[1:] & ~loaded[:-1]) + 1
    falls = np.flatnonzero(~loaded[1:] & loaded[:-1]) + 1
    keep = []
    for r in rises:
        after = falls[falls > r]
        stance = (after[0] if len(after) else len(loaded)) - r
        before = falls[falls < r]
        swing = r - before[-1] if len(before) else r
        if stance >= min_stance_s * rate_hz and swing >= min_swing_s * rate_hz:
            keep.append(r)
    return np.asarray(keep, dtype=int)


# ---------------------------------------------------------------------------- fitted state


@dataclass
class Normalization:
    """Everything that maps benchmark signals to network units and network outputs back.

    Fitted on training subjects only; serialised as ``normalization.json`` beside a model.
    """

    knee_p25_deg: float
    ankle_p70_deg: float
    impedance_p5: dict[str, float]
    impedance_p95: dict[str, float]
    subjects: list[str] = field(default_factory=list)
    gravity_mps2: float = GRAVITY
    rate_hz: float = RATE_HZ
    window_samples: int = 50
    horizon_samples: int = 20
    input_gains: dict[str, float] = field(default_factory=lambda: dict(INPUT_GAINS))
    impedance_ranges: dict[str, list[float]] = field(
        default_factory=lambda: {k: list(v) for k, v in IMPEDANCE_RANGES.items()})
    conventions: dict[str, str] = field(default_factory=lambda: {
        "fz": "vertical ground reaction / (body mass · gravity)",
        "thigh": "deg, minus the benchmark's hip flexion (OSL sign)",
        "knee": "deg, flexion positive, after eq. 2 offset and eq. 3 (the OSL knee encoder's range)",
        "ankle": "deg, dorsiflexion positive, after eq. 2 offset",
        "network_input": "v_n = 0.1·v/g_v + 0.5 (eq. 6)",
        "theta_eq_knee": "deg = (y − 0.5)·36/0.1",
        "theta_eq_ankle": "deg = −(y − 0.5)·36/0.1 (eq.-1 equilibrium is the negated prediction)",
        "impedance": "lo + y·(hi − lo) per impedance_ranges, N·m/deg and N·m·s/deg",
    })

    @classmethod
    def fit(cls, signals: Iterable[OSLSignals]) -> "Normalization":
        signals = list(signals)
        if not signals:
            raise ModelError("no training trials to fit the normalisation on")
        knee = np.concatenate([s.knee_deg for s in signals])
        ankle = np.concatenate([s.ankle_deg for s in signals])
        p5, p95 = {}, {}
        for name in IMPEDANCE_OUTPUTS:
            values = np.concatenate([s.impedance[name] for s in signals])
            lo, hi = np.percentile(values, SCALE_PERCENTILES)
            if not hi > lo:
                raise ModelError(f"synthetic {name} is constant over the training trials (EMG missing or flat?)")
            p5[name], p95[name] = float(lo), float(hi)
        return cls(knee_p25_deg=float(np.percentile(knee, KNEE_PERCENTILE)),
                   ankle_p70_deg=float(np.percentile(ankle, ANKLE_PERCENTILE)),
                   impedance_p5=p5, impedance_p95=p95, subjects=sorted({s.subject for s in signals}))

    def osl_angles(self, s: OSLSignals) -> tuple[np.ndarray, np.ndarray]:
        """Knee and ankle in the OSL's range (eq. 2, then eq. 3 for the knee), deg."""
        knee = mid_stance_knee(knee_offset(s.knee_deg, self.knee_p25_deg), s.fz)
        return knee, ankle_offset(s.ankle_deg, self.ankle_p70_deg)

    def apply(self, s: OSLSignals) -> ConvertedTrial:
        knee, ankle = self.osl_angles(s)
        inputs = np.column_stack([network_units(s.fz, "fz"), network_units(s.thigh_deg, "thigh"),
                                  network_units(knee, "knee"), network_units(ankle, "ankle")])
        angles = np.column_stack([network_units(knee, "knee"), network_units(ankle, "ankle")])
        impedance = np.column_stack([percentile_scale(s.impedance[n], self.impedance_p5[n], self.impedance_p95[n])
                                     for n in IMPEDANCE_OUTPUTS])
        return ConvertedTrial(signals=s, inputs=inputs, angles=angles, impedance=impedance)

    def to_physical(self, name: str, y: np.ndarray) -> np.ndarray:
        """A network output in [0, 1] → its physical value (deg, N·m/deg or N·m·s/deg)."""
        y = np.asarray(y, dtype=float)
        if name == "theta_eq_knee":
            return physical_units(y, "knee")
        if name == "theta_eq_ankle":
            return -physical_units(y, "ankle")
        if name in self.impedance_ranges:
            lo, hi = self.impedance_ranges[name]
            return lo + y * (hi - lo)
        raise ModelError(f"unknown network output {name!r}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Normalization":
        known = {f for f in cls.__dataclass_fields__}
        return cls(**{k: v for k, v in d.items() if k in known})

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2))
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Normalization":
        return cls.from_dict(json.loads(Path(path).read_text()))
