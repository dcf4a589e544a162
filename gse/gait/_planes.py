"""Joint and pelvis angles in three planes for the clinical gait report, and the ground reaction
force's three components, per side, as cycle bands.

Each angle comes from what the recording carries, in this order (the first that has it):

1. ``model_angles``: the file's own model outputs (Plug-in Gait ``LHipAngles`` …, read by the C3D
   reader), in the model's conventions, which are those of the published bands (Schwartz 2008, CGM 2.3);
2. ``joint_angles``: inverse kinematics (OpenSim ``hip_adduction_r`` …) or a simulated run's joints;
3. the pelvis only: ``pelvis_orientation`` (lab list/tilt/rotation, from the pelvic markers), turned
   into each side's Plug-in Gait convention: obliquity positive when that side is up (left: +list,
   right: −list), rotation positive when that side is forward (left: −rotation, right: +rotation);
4. sagittal hip, knee and ankle only: the analysis' own angles (:func:`gse.gait._cycles.quantity_signal`,
   from the file's joint angles or its markers).

A plane the recording does not carry has no signal (None): nothing is invented.
"""

from __future__ import annotations

import numpy as np

from gse.gait._cycles import CycleBand, _band, gait_cycles, loaded_cycles, quantity_signal
from gse.gait._events import DEFAULT_THRESHOLD_N, side_plate_force
from gse.recording import SIDE_SUFFIX, SIDES, GaitEvent, Recording

PLANES = ("sagittal", "frontal", "transverse")
SEGMENTS = ("pelvis", "hip", "knee", "ankle")

# segment -> plane -> (quantity, channel in model_angles / joint_angles, label with the positive direction)
PLANE_ANGLES: dict[str, dict[str, tuple[str, str, str]]] = {
    "pelvis": {"sagittal": ("pelvis_tilt", "pelvis_tilt", "Pelvic tilt (anterior +)"),
               "frontal": ("pelvis_obliquity", "pelvis_obliquity", "Pelvic obliquity (up +)"),
               "transverse": ("pelvis_rotation", "pelvis_rotation", "Pelvic rotation (forward +)")},
    "hip": {"sagittal": ("hip_angle", "hip_flexion", "Hip flexion (+) / extension"),
            "frontal": ("hip_adduction", "hip_adduction", "Hip adduction (+) / abduction"),
            "transverse": ("hip_rotation", "hip_rotation", "Hip internal (+) / external rotation")},
    "knee": {"sagittal": ("knee_angle", "knee_flexion", "Knee flexion (+) / extension"),
             "frontal": ("knee_adduction", "knee_adduction", "Knee varus (+) / valgus"),
             "transverse": ("knee_rotation", "knee_rotation", "Knee internal (+) / external rotation")},
    "ankle": {"sagittal": ("ankle_angle", "ankle_dorsiflexion", "Ankle dorsiflexion (+) / plantarflexion"),
              "frontal": ("ankle_inversion", "ankle_inversion", "Ankle inversion (+) / eversion"),
              "transverse": ("foot_progression", "foot_progression", "Foot progression, internal (+) / external")},
}
PLANE_QUANTITIES = tuple(q for seg in SEGMENTS for q, _c, _l in PLANE_ANGLES[seg].values())

PLANE_SOURCES = {"model_angles": "the file's own model outputs (e.g. Plug-in Gait)",
                 "joint_angles": "the file's joint angles (inverse kinematics or the simulation)",
                 "pelvis_orientation": "the pelvis pose from the pelvic markers",
                 "markers": "the analysis' sagittal angles (from the markers where the file has no joint angles)"}

# the three GRF components (force of the ground on the foot, lab frame: x forward, y left, z up)
GRF_COMPONENTS = (("grf_anteroposterior", "fx", "Anterior-posterior (forward +)"),
                  ("grf_mediolateral", "fy", "Medio-lateral (left +)"),
                  ("grf_vertical", "fz", "Vertical (up +)"))


def plane_signal(recording: Recording, quantity: str, side: str) -> tuple[np.ndarray, np.ndarray, str, str] | None:
    """(time, values in rad, "rad", source stream) of one plane quantity on one side, or None when the
    recording does not carry it."""
    where = next(((seg, plane) for seg in SEGMENTS for plane, (q, _c, _l) in PLANE_ANGLES[seg].items()
                  if q == quantity), None)
    if where is None:
        raise KeyError(quantity)
    seg, plane = where
    channel = f"{PLANE_ANGLES[seg][plane][1]}_{SIDE_SUFFIX[side]}"
    for name in ("model_angles", "joint_angles"):
        s = recording.streams.get(name)
        if s is not None and s.has(channel):
            return s.time, s.channel(channel), "rad", name
    if seg == "pelvis":
        po = recording.streams.get("pelvis_orientation")
        if po is not None and all(po.has(c) for c in ("list", "tilt", "rotation")):
            sign = 1.0 if side == "left" else -1.0
            values = {"sagittal": po.channel("tilt"), "frontal": sign * po.channel("list"),
                      "transverse": -sign * po.channel("rotation")}[plane]
            return po.time, values, "rad", "pelvis_orientation"
    if plane == "sagittal" and seg != "pelvis":
        sig = quantity_signal(recording, quantity, side)
        if sig is not None:
            return sig[0], sig[1], sig[2], "markers" if not recording.has("joint_angles") else "joint_angles"
    return None


def plane_band(recording: Recording, events: list[GaitEvent], quantity: str, side: str) -> tuple[CycleBand, str] | None:
    """Mean ± SD over ``side``'s cycles of a plane quantity, with the stream it came from; None when the
    recording does not carry it."""
    sig = plane_signal(recording, quantity, side)
    if sig is None:
        return None
    t, v, units, source = sig
    return _band(quantity, side, (t, v, units), gait_cycles(events)[side]), source


def side_force(recording: Recording, side: str, threshold_n: float = DEFAULT_THRESHOLD_N) -> tuple[np.ndarray, np.ndarray] | None:
    """(time, (n, 3) fx, fy, fz) of one foot: its own ``grf_<side>`` stream, or the unassigned plates'
    force during that foot's contacts (the contacts the vertical force is cut at)."""
    return side_plate_force(recording, side, ("fx", "fy", "fz"), threshold_n)


def grf_component_bands(recording: Recording, events: list[GaitEvent], side: str,
                        threshold_n: float = DEFAULT_THRESHOLD_N) -> dict[str, CycleBand]:
    """The three GRF components of one foot over the cycles whose stance the force plates measured (N),
    ``{quantity: band}``; empty when the recording has no force for that foot."""
    f = side_force(recording, side, threshold_n)
    if f is None:
        return {}
    t, xyz = f
    cycles = loaded_cycles(t, xyz[:, 2], gait_cycles(events)[side], threshold_n)
    return {q: _band(q, side, (t, xyz[:, k], "N"), cycles) for k, (q, _c, _l) in enumerate(GRF_COMPONENTS)}


def mean_toe_off_percent(events: list[GaitEvent]) -> dict[str, float | None]:
    """Per side, the mean toe-off time as % of the gait cycle (heel strike to heel strike) from the events."""
    out = {}
    cycles = gait_cycles(events)
    for side in SIDES:
        p = [c.stance_percent for c in cycles[side] if c.stance_percent is not None]
        out[side] = float(np.mean(p)) if p else None
    return out
