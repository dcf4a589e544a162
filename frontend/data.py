"""What the pages and reports show of a trial: its gait-cycle curves (the analysis' stored
cycles.json, completed from its streams for quantities it lacks, e.g. simulated trials that were not
analysed), the normative reference band (a named, fixed published or lab set, see
backend/services/references.py), and its time series. The database is read by the services: runs of
a study or of chosen prostheses and a subject's symmetry come from ``backend.services.runs``.
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass
from typing import Any

import numpy as np

from backend.services.runs import CONTROLLER_LABELS, PARAMETER_LABELS, QUANTITY_LABELS, Run, arm_name, \
    controller_name, run_from_trial
from backend.services.streams import cycles_key
from backend.storage import get_store

__all__ = ["CONTROLLER_LABELS", "PARAMETER_LABELS", "QUANTITY_LABELS", "Run", "arm_name", "controller_name",
           "run_from_trial", "Band", "trial_cycles", "trial_band", "trial_reference", "reference_band",
           "prosthetic_side", "per_kg", "speeds", "tracking_error", "stream_series"]

Session = Trial = Any  # the request's database session and a trial row, as the services hand them over

PER_KG = ("grf_vertical", "grf_anteroposterior", "grf_mediolateral", "hip_moment", "knee_moment", "ankle_moment")  # shown per kg of body mass


@dataclass
class Band:
    """Mean ± SD over gait cycles at 0–100 % of the cycle, in display units."""

    percent: list[float]
    mean: list[float | None]
    sd: list[float | None]
    n: int
    units: str
    label: str = ""

    def scaled(self, factor: float, units: str) -> "Band":
        f = lambda v: None if v is None else v * factor  # noqa: E731
        return Band(self.percent, [f(v) for v in self.mean], [f(v) for v in self.sd], self.n, units, self.label)


def _band(doc: dict, label: str = "") -> Band:
    return Band(list(doc["percent"]), list(doc["mean"]), list(doc["sd"]), int(doc.get("n", 0)), doc.get("units", ""),
                label)


# --- a trial's gait-cycle curves ------------------------------------------------------------

_cycle_cache: dict[int, tuple[tuple, dict]] = {}
_cache_lock = threading.Lock()


def trial_cycles(db: Session, trial: Trial) -> dict[str, dict[str, dict]]:
    """``{quantity: {side: band document}}``: the analysis' cycles.json, completed from the trial's
    streams for the quantities it lacks (joint angles from markers, simulated trials that were not
    analysed), cut at the analysis' events or at the contacts the trial carries."""
    store = get_store()
    # the store's root too: one process may serve (or test) more than one lab, each with its trial 1
    key = (trial.id, trial.analysis_job_id, trial.analysis is not None, getattr(store, "root", None))
    with _cache_lock:
        hit = _cycle_cache.get(trial.id)
    if hit is not None and hit[0] == key:
        return hit[1]
    out: dict[str, dict[str, dict]] = {}
    path = cycles_key(trial.store_prefix)  # where the analysis wrote them
    if trial.analysis is not None and store.exists(path):
        out = json.loads(store.read_bytes(path))
    out = _complete_cycles(trial, out)
    with _cache_lock:
        if len(_cycle_cache) > 256:
            _cycle_cache.pop(next(iter(_cycle_cache)))
        _cycle_cache[trial.id] = (key, out)
    return out


SIMULATED_CYCLE_STREAMS = ("grf_left", "grf_right", "joint_angles", "joint_moments", "pelvis_orientation")
PLANE_KEY = "{}@plane"  # cycles key of a plane angle (gse.gait.plane_band), beside the analysis' own quantities
SKIP_STREAMS = ("emg", "ann_terms", "robot_joint_torques", "robot_joint_reference", "robot_joint_positions",
                "pelvis_position_reference", "pelvis_orientation_reference")


def _complete_cycles(trial: Trial, have: dict[str, dict[str, dict]]) -> dict[str, dict[str, dict]]:
    from backend.services.streams import load_recording
    from gse.errors import GSEError
    from gse.gait import QUANTITIES, cycle_band
    from gse.recording import GaitEvent

    events = (trial.analysis or {}).get("events") or (trial.meta or {}).get("events")
    if not events:
        return have
    out = {q: dict(sides) for q, sides in have.items()}
    names = [s.name for s in trial.streams if s.name not in SKIP_STREAMS]
    if trial.source == "simulated" and "joint_angles" in names:
        # a simulated run's cycles need only its forces and joints (reading the rest is most of the cost)
        names = [n for n in names if n in SIMULATED_CYCLE_STREAMS]
    rec = load_recording(get_store(), trial, names=names)
    rec.events = [GaitEvent(e.get("side"), e.get("heel_strike_s"), e.get("toe_off_s")) for e in events]
    for q in QUANTITIES:
        for side in ("left", "right"):
            if side in out.get(q, {}):
                continue
            try:
                band = cycle_band(rec, rec.events, q, side)
            except (GSEError, ValueError, KeyError, IndexError):
                continue
            if band is not None and band.n > 0:
                out.setdefault(q, {})[side] = band.to_dict()
    _complete_report_cycles(rec, out)
    return out


def _complete_report_cycles(rec, out: dict[str, dict[str, dict]]) -> None:
    """The clinical report's curves the analysis does not store: pelvis, hip, knee and ankle angles in
    three planes (under ``PLANE_KEY``, each band naming the stream it came from) and the GRF's
    anterior-posterior and medio-lateral components, cut at the same events."""
    from gse.errors import GSEError
    from gse.gait import PLANE_QUANTITIES, grf_component_bands, plane_band

    for q in PLANE_QUANTITIES:
        key = PLANE_KEY.format(q)
        for side in ("left", "right"):
            if side in out.get(key, {}):
                continue
            try:
                found = plane_band(rec, rec.events, q, side)
            except (GSEError, ValueError, KeyError, IndexError):
                continue
            if found is not None and found[0].n > 0:
                out.setdefault(key, {})[side] = {**found[0].to_dict(), "source": found[1]}
    for side in ("left", "right"):
        if all(side in out.get(q, {}) for q in ("grf_anteroposterior", "grf_mediolateral")):
            continue
        try:
            bands = grf_component_bands(rec, rec.events, side)
        except (GSEError, ValueError, KeyError, IndexError):
            continue
        for q in ("grf_anteroposterior", "grf_mediolateral"):
            if q in bands and bands[q].n > 0:
                out.setdefault(q, {})[side] = bands[q].to_dict()


def per_kg(band: Band, quantity: str, mass_kg: float | None) -> Band:
    if quantity in PER_KG and mass_kg:
        return band.scaled(1.0 / mass_kg, f"{band.units}/kg")
    return band


def trial_band(db: Session, trial: Trial, quantity: str, side: str, normalise: bool = True) -> Band | None:
    doc = trial_cycles(db, trial).get(quantity, {}).get(side)
    if doc is None:
        return None
    band = _band(doc)
    mass = trial.subject.mass_kg if trial.subject else None
    return per_kg(band, quantity, mass) if normalise else band


# --- the normative reference band ----------------------------------------------------------

def trial_reference(db: Session, trial: Trial | None, speed_mps: float | None = None):
    """The named, fixed reference a trial is read against (``gse.gait.Reference``): the one its analysis
    names (a lab set without the trial's own subject), else the published set of its speed class."""
    from backend.services import references
    from backend.services.errors import DomainError

    if trial is None:
        from gse.gait import default_reference

        return default_reference(speed_mps)
    named = ((trial.analysis or {}).get("reference") or {}).get("id")
    if named:
        try:
            return references.reference_for(db, trial, named)
        except DomainError:
            pass  # a lab set since deleted: fall back to the published default
    if speed_mps is not None and trial.speed_mps != speed_mps:
        from gse.gait import default_reference

        return default_reference(speed_mps, references.leg_length_m(trial.subject))
    return references.reference_for(db, trial)


def reference_band(db: Session, quantity: str, speed_mps: float | None, trial: Trial | None = None,
                   reference=None) -> Band | None:
    """The reference's mean ± SD of ``quantity`` in display units (per kg where the trial's curves are),
    labelled with the reference's name and size; None when the reference carries no such band."""
    if reference is None:
        if trial is None and speed_mps is None:
            return None
        reference = trial_reference(db, trial, speed_mps)
    b = reference.bands.get(quantity)
    if b is None:
        return None
    clean = lambda a: [None if not np.isfinite(v) else float(v) for v in a]  # noqa: E731
    return Band([float(p) for p in range(101)], clean(b.mean), clean(b.sd), int(b.n or 0), b.units,
                reference.label())


# --- subjects ----------------------------------------------------------------------------------

def prosthetic_side(trial: Trial) -> str | None:
    side = (trial.meta or {}).get("prosthetic_side")
    if side:
        return side
    if trial.subject is not None and trial.subject.group == "amputee":
        return trial.subject.amputated_side
    return None


def speeds(runs: list[Run]) -> list[float]:
    return sorted({round(r.speed_mps, 2) for r in runs})


# --- simulated trial time series ----------------------------------------------------------

def tracking_error(trial: Trial, max_points: int = 1500) -> dict[str, Any] | None:
    """Reference − tracked pelvis position (mm) and velocity (mm/s) per axis over time."""
    from backend.services.streams import load_recording

    rec = load_recording(get_store(), trial, names=["pelvis_position", "pelvis_position_reference"])
    a, b = rec.streams.get("pelvis_position"), rec.streams.get("pelvis_position_reference")
    if a is None or b is None:
        return None
    n = min(a.n_samples, b.n_samples)
    err = (b.data[:n, :3] - a.data[:n, :3]) * 1000.0
    t = a.time[:n]
    vel = np.gradient(err, t, axis=0)
    step = max(1, n // max_points)
    return {"time_s": t[::step].tolist(), "position_mm": {ax: err[::step, i].tolist() for i, ax in enumerate("xyz")},
            "velocity_mm_s": {ax: vel[::step, i].tolist() for i, ax in enumerate("xyz")}}


def stream_series(trial: Trial, name: str, max_points: int = 1500) -> dict[str, Any] | None:
    from backend.services.streams import load_recording

    rec = load_recording(get_store(), trial, names=[name])
    s = rec.streams.get(name)
    if s is None:
        return None
    step = max(1, s.n_samples // max_points)
    return {"time_s": s.time[::step].tolist(), "units": s.units,
            "channels": {c: s.data[::step, i].tolist() for i, c in enumerate(s.channels)}}
