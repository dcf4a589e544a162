"""What the pages and reports show, gathered from the database and the artifact store.

The backend's own documents are reused (``trial_document``, ``job_document``,
``model_document``); this module adds the views a clinician reads: gait-cycle curves of a trial
(from its analysis, or computed from its streams for simulated trials that were not analysed),
the normative reference band (a named, fixed published or lab set, see backend/services/references.py), a
subject's symmetry and suitability, and grids of simulated runs (a study, or the latest runs of
chosen prostheses) for the comparison figures.
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload

from backend.db.models import Job, Prosthesis, Subject, Trial
from backend.storage import get_store


# Display names and units of the gait quantities (cycles documents carry deg, deg/s, N, N·m).
QUANTITY_LABELS = {
    "grf_vertical": "Vertical ground reaction force",
    "hip_angle": "Hip flexion angle", "hip_velocity": "Hip angular velocity", "hip_moment": "Hip flexion moment",
    "knee_angle": "Knee flexion angle", "knee_velocity": "Knee angular velocity", "knee_moment": "Knee flexion moment",
    "ankle_angle": "Ankle dorsiflexion angle", "ankle_velocity": "Ankle angular velocity",
    "ankle_moment": "Ankle dorsiflexion moment",
}
PARAMETER_LABELS = {k: v.replace("Vertical ground reaction force", "Vertical GRF (peak)") for k, v in QUANTITY_LABELS.items()}
PER_KG = ("grf_vertical", "hip_moment", "knee_moment", "ankle_moment")  # shown per kg of body mass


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
    key = (trial.id, trial.analysis_job_id, trial.analysis is not None)
    with _cache_lock:
        hit = _cycle_cache.get(trial.id)
    if hit is not None and hit[0] == key:
        return hit[1]
    store = get_store()
    out: dict[str, dict[str, dict]] = {}
    path = f"trials/{trial.id}/cycles.json"
    if trial.analysis is not None and store.exists(path):
        out = json.loads(store.read_bytes(path))
    out = _complete_cycles(trial, out)
    with _cache_lock:
        if len(_cycle_cache) > 256:
            _cycle_cache.pop(next(iter(_cycle_cache)))
        _cycle_cache[trial.id] = (key, out)
    return out


SIMULATED_CYCLE_STREAMS = ("grf_left", "grf_right", "joint_angles", "joint_moments")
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
    return out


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


def subject_symmetry(db: Session, subject: Subject) -> dict[str, Any]:
    """Mean SI per parameter over the subject's analysed captures, and the suitability verdict."""
    from gse.gait import HIP_SI_LIMIT_PERCENT, KNEE_SI_LIMIT_PERCENT

    trials = list(db.scalars(select(Trial).where(Trial.subject_id == subject.id, Trial.source == "capture",
                                                 Trial.analysis.is_not(None)).order_by(Trial.id)))
    per: dict[str, list[tuple[float, float]]] = {}
    trials = [t for t in trials if isinstance(t.analysis, dict)]  # a JSON null is "no analysis" too
    for t in trials:
        for s in t.analysis.get("symmetry") or []:
            if isinstance(s, dict) and s.get("si_percent_mean") is not None:
                per.setdefault(s["parameter"], []).append((s["si_percent_mean"], s.get("si_percent_abs_mean")
                                                           or abs(s["si_percent_mean"])))
    rows = [{"parameter": p, "label": PARAMETER_LABELS.get(p, p), "si_percent_mean": float(np.mean([v for v, _ in vs])),
             "si_percent_sd": float(np.std([v for v, _ in vs])) if len(vs) > 1 else 0.0,
             "si_percent_abs_mean": float(np.mean([a for _, a in vs])), "n_trials": len(vs)}
            for p, vs in per.items()]
    by = {r["parameter"]: r for r in rows}
    hip = by.get("hip_angle", {}).get("si_percent_abs_mean")
    knee = by.get("knee_angle", {}).get("si_percent_abs_mean")
    verdict = None
    if hip is not None and knee is not None:
        verdict = bool(hip < HIP_SI_LIMIT_PERCENT and knee <= KNEE_SI_LIMIT_PERCENT)
    mean_si = float(np.mean([r["si_percent_abs_mean"] for r in rows])) if rows else None
    return {"rows": rows, "n_trials": len(trials), "hip_si_percent": hip, "knee_si_percent": knee,
            "suitable": verdict, "mean_si_percent": mean_si, "hip_limit_percent": HIP_SI_LIMIT_PERCENT,
            "knee_limit_percent": KNEE_SI_LIMIT_PERCENT}


# --- grids of simulated runs (a study, or chosen prostheses) ---------------------------------

@dataclass
class Run:
    prosthesis: str
    prosthesis_name: str
    speed_mps: float
    controller: str
    trial: Trial | None
    metrics: dict[str, Any] = field(default_factory=dict)  # the run's summary: tracking, interface, hip, grf, …
    symmetry: list[dict] = field(default_factory=list)
    models: tuple[int, int] | None = None  # the OSL's trained models (equilibrium, impedance), if any

    @property
    def arm(self) -> tuple:
        """What a study compares: the prosthesis, and for the OSL the models that drove it."""
        return (self.prosthesis, self.models or ())

    @property
    def label(self) -> str:
        return f"{self.prosthesis_name}, {self.speed_mps:g} m/s, {controller_name(self.controller)}"


CONTROLLER_LABELS = {"ann": "ANN control", "position": "position control"}


def controller_name(c: str | None) -> str:
    return CONTROLLER_LABELS.get(c or "", c or "–")


def _names(db: Session) -> dict[str, str]:
    return {p.slug: p.name for p in db.scalars(select(Prosthesis))}


def _run_from_trial(t: Trial, names: dict[str, str], result: dict | None = None) -> Run:
    meta = t.meta or {}
    metrics = dict(meta.get("summary") or {})
    if result:
        for k in ("tracking", "interface", "hip", "grf", "stance_percent", "per_stride"):
            if k in result:
                metrics.setdefault(k, result[k])
    slug = t.prosthesis.slug if t.prosthesis else "?"
    m = meta.get("models") or (result or {}).get("models")
    models = (m.get("equilibrium"), m.get("impedance")) if m else None
    return Run(slug, arm_name(names.get(slug, slug), models), float(t.speed_mps or 0.0), t.controller or "", t,
               metrics, list(meta.get("symmetry") or (result or {}).get("symmetry") or []), models)


def arm_name(name: str, models: tuple | None) -> str:
    """A prosthesis's display name, with the trained models that drove it (the OSL)."""
    return f"{name} with models {models[0]} & {models[1]}" if models else name


def study_runs(db: Session, job: Job) -> list[Run]:
    names = _names(db)
    runs = []
    kids = {k.id: k for k in db.scalars(select(Job).where(Job.parent_id == job.id))}
    for r in (job.result or {}).get("runs", []):
        t = db.get(Trial, r.get("trial_id"), options=[selectinload(Trial.subject), selectinload(Trial.prosthesis)]) \
            if r.get("trial_id") else None
        kid = kids.get(r.get("job_id"))
        if t is not None:
            runs.append(_run_from_trial(t, names, kid.result if kid else None))
        else:
            res = kid.result if kid and kid.result else {}
            m = r.get("models") or res.get("models")
            models = (m.get("equilibrium"), m.get("impedance")) if m else None
            runs.append(Run(r["prosthesis"], arm_name(names.get(r["prosthesis"], r["prosthesis"]), models),
                            float(r["speed_mps"]), r["controller"], None, res, res.get("symmetry", []), models))
    return runs


def latest_runs(db: Session, slugs: list[str], controller: str | None, subject_code: str | None = None) -> list[Run]:
    """The newest simulated trial per (prosthesis, speed, controller) for the chosen prostheses."""
    names = _names(db)
    stmt = (select(Trial).join(Prosthesis, Prosthesis.id == Trial.prosthesis_id)
            .where(Trial.source == "simulated", Prosthesis.slug.in_(slugs))
            .options(selectinload(Trial.subject), selectinload(Trial.prosthesis)).order_by(Trial.id.desc()))
    if controller:
        stmt = stmt.where(Trial.controller == controller)
    if subject_code:
        stmt = stmt.join(Subject, Subject.id == Trial.subject_id).where(Subject.code == subject_code)
    seen: dict[tuple, Run] = {}
    for t in db.scalars(stmt):
        key = (t.prosthesis.slug, round(t.speed_mps or 0.0, 2), t.controller)
        if key not in seen:
            seen[key] = _run_from_trial(t, names)
    order = {s: i for i, s in enumerate(slugs)}
    return sorted(seen.values(), key=lambda r: (r.speed_mps, order.get(r.prosthesis, 99), r.controller))


def latest_leg_runs(db: Session, subject_code: str | None = None, speed_mps: float | None = None) -> list[Run]:
    """The newest simulated trial per arm (knee, foot or knee–ankle prosthesis, and the OSL's models),
    speed and robot controller."""
    names = _names(db)
    stmt = (select(Trial).join(Prosthesis, Prosthesis.id == Trial.prosthesis_id)
            .where(Trial.source == "simulated", Prosthesis.component != "hip")
            .options(selectinload(Trial.subject), selectinload(Trial.prosthesis)).order_by(Trial.id.desc()).limit(500))
    if subject_code:
        stmt = stmt.join(Subject, Subject.id == Trial.subject_id).where(Subject.code == subject_code)
    seen: dict[tuple, Run] = {}
    for t in db.scalars(stmt):
        r = _run_from_trial(t, names)
        if speed_mps is not None and round(r.speed_mps, 2) != speed_mps:
            continue
        seen.setdefault((r.arm, round(r.speed_mps, 2), r.controller), r)
    return sorted(seen.values(), key=lambda r: (r.speed_mps, r.arm, r.controller))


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
