"""The common in-memory recording every reader returns and every analysis reads.

A :class:`Recording` is a set of named :class:`Stream` objects (each a regularly sampled
2-D array with its own rate, start time, units and frame) plus gait events and metadata.

Conventions (the contract between readers, the generator, the analysis and the simulation):

* Units inside a recording are SI: m, s, rad, N, N·m, kg, V. Readers convert at the file
  boundary (mm → m, deg → rad, mV → V) and record what they converted in ``notes``.
* Lab frame: x forward (walking direction), y left, z up. Readers rotate Y-up files
  (OpenSim) into it.
* Canonical stream names (a reader provides those its file holds):

  ==================  ======================================================  ======  =========
  name                channels                                                units   frame
  ==================  ======================================================  ======  =========
  markers             ``<label>_x``, ``<label>_y``, ``<label>_z`` per marker    m       lab
  grf_right/left      ``fx``, ``fy``, ``fz`` (force the ground applies)         N       lab
  cop_right/left      ``x``, ``y``, ``z`` (centre of pressure)                  m       lab
  grf_moment_r./l.    ``tx``, ``ty``, ``tz`` (free moment about the COP)        N·m     lab
  joint_angles        ``hip_flexion_r``, ``hip_adduction_r``, ``hip_rotation_r``,  rad  joint
                      ``knee_flexion_r``, ``ankle_dorsiflexion_r`` and ``_l``;
                      ``pelvis_tilt``, ``pelvis_list``, ``pelvis_rotation``
  joint_moments       ``hip_flexion_moment_r`` … as above with ``_moment``      N·m     joint
  pelvis_position     ``x``, ``y``, ``z`` (pelvis centre)                       m       lab
  pelvis_orientation  ``list``, ``tilt``, ``rotation``: R = Rz(rotation)·Ry(tilt)·Rx(list)  rad  lab
  emg                 ``gluteusmedius``, ``vastusmedialis``, ``bicepsfemoris``,  V       sensor
                      ``gastrocmed``, ``tibialisanterior`` (right leg)
  ==================  ======================================================  ======  =========

  Signs: flexion, adduction, internal rotation and dorsiflexion positive; knee flexion is
  positive (files where it is negative, e.g. OpenSim gait2354 and the benchmark's ``ik``, are
  flipped by the reader). ``pelvis_tilt`` positive = anterior tilt.

* Other streams (e.g. a C3D's raw analog channels, simulation outputs) may use any name; they
  keep the same structure.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gse.errors import GaitDataError

EMG_CHANNELS = ("gluteusmedius", "vastusmedialis", "bicepsfemoris", "gastrocmed", "tibialisanterior")
SIDES = ("right", "left")
SIDE_SUFFIX = {"right": "r", "left": "l"}


@dataclass
class Stream:
    """A regularly sampled signal: ``data`` has shape (n_samples, n_channels).

    Sample ``i`` is at ``t0_s + i / rate_hz`` seconds from the first sample of the file.
    """

    name: str
    data: np.ndarray
    channels: list[str]
    rate_hz: float
    units: str
    frame: str = "lab"
    t0_s: float = 0.0

    def __post_init__(self) -> None:
        self.data = np.asarray(self.data, dtype=float)
        if self.data.ndim == 1:
            self.data = self.data[:, None]
        if self.data.ndim != 2:
            raise GaitDataError(f"stream {self.name!r}: data must be 2-D, got shape {self.data.shape}")
        if self.data.shape[1] != len(self.channels):
            raise GaitDataError(
                f"stream {self.name!r}: {self.data.shape[1]} columns but {len(self.channels)} channel names"
            )
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise GaitDataError(f"stream {self.name!r}: sampling rate must be positive, got {self.rate_hz}")

    @property
    def n_samples(self) -> int:
        return int(self.data.shape[0])

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.rate_hz

    @property
    def time(self) -> np.ndarray:
        """Sample times in seconds, shape (n_samples,)."""
        return self.t0_s + np.arange(self.n_samples) / self.rate_hz

    def channel(self, name: str) -> np.ndarray:
        """One channel as a 1-D array; a clear error if it is missing."""
        try:
            return self.data[:, self.channels.index(name)]
        except ValueError:
            raise GaitDataError(
                f"stream {self.name!r} has no channel {name!r} (has: {', '.join(self.channels)})"
            ) from None

    def has(self, name: str) -> bool:
        return name in self.channels

    def columns(self, names: list[str] | tuple[str, ...]) -> np.ndarray:
        """Several channels as (n_samples, len(names))."""
        return np.column_stack([self.channel(n) for n in names])

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "rate_hz": self.rate_hz, "units": self.units, "frame": self.frame,
                "channels": list(self.channels), "n_samples": self.n_samples, "t0_s": self.t0_s}


@dataclass
class GaitEvent:
    """One stance of one foot. A stance cut off by the file's start or end has ``None`` there."""

    side: str | None
    heel_strike_s: float | None
    toe_off_s: float | None
    source: str | None = None  # "plate" | "kinematics" | "file" (INTERFACE.md); None when not said


@dataclass
class Recording:
    streams: dict[str, Stream] = field(default_factory=dict)
    events: list[GaitEvent] | None = None  # from the file itself (e.g. the benchmark's gc files)
    meta: dict[str, Any] = field(default_factory=dict)  # e.g. speed_mps, subject_mass_kg, source
    notes: list[str] = field(default_factory=list)  # conversions made, short gaps filled, …

    def add(self, stream: Stream) -> Stream:
        self.streams[stream.name] = stream
        return stream

    def stream(self, name: str) -> Stream:
        try:
            return self.streams[name]
        except KeyError:
            have = ", ".join(sorted(self.streams)) or "none"
            raise GaitDataError(f"the recording has no {name!r} stream (has: {have})") from None

    def has(self, name: str) -> bool:
        return name in self.streams

    def marker(self, label: str) -> np.ndarray:
        """One marker's trajectory, shape (n, 3), metres, lab frame (NaN where occluded)."""
        m = self.stream("markers")
        return m.columns([f"{label}_x", f"{label}_y", f"{label}_z"])

    def marker_labels(self) -> list[str]:
        if not self.has("markers"):
            return []
        return list(dict.fromkeys(c.rsplit("_", 1)[0] for c in self.streams["markers"].channels))
