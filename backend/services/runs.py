"""Simulated runs as the dashboard compares them: a study's grid, the newest runs of chosen
prostheses, the newest knee, foot and knee–ankle runs, and the runs that replay a capture; and a
subject's symmetry over its analysed captures with the suitability verdict (the core's rule)."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload

from backend.db.models import Job, Prosthesis, Subject, Trial

CONTROLLER_LABELS = {"ann": "ANN control", "position": "position control"}

# Display names of the gait quantities (cycles documents carry deg, deg/s, N, N·m).
QUANTITY_LABELS = {
    "grf_vertical": "Vertical ground reaction force",
    "grf_anteroposterior": "Anterior-posterior ground reaction force",
    "grf_mediolateral": "Medio-lateral ground reaction force",
    "hip_angle": "Hip flexion angle", "hip_velocity": "Hip angular velocity", "hip_moment": "Hip flexion moment",
    "knee_angle": "Knee flexion angle", "knee_velocity": "Knee angular velocity", "knee_moment": "Knee flexion moment",
    "ankle_angle": "Ankle dorsiflexion angle", "ankle_velocity": "Ankle angular velocity",
    "ankle_moment": "Ankle dorsiflexion moment",
}
PARAMETER_LABELS = {k: v.replace("Vertical ground reaction force", "Vertical GRF (peak)") for k, v in QUANTITY_LABELS.items()}


def controller_name(c: str | None) -> str:
    return CONTROLLER_LABELS.get(c or "", c or "–")


def arm_name(name: str, models: tuple | None) -> str:
    """A prosthesis's display name, with the trained models that drove it (the OSL)."""
    return f"{name} with models {models[0]} & {models[1]}" if models else name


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

    def as_metrics(self) -> dict[str, Any]:
        """The run as the core's study tables take it (``gse.sim._study``): its metrics and its cell."""
        return {**self.metrics, "prosthesis": self.prosthesis, "speed_mps": self.speed_mps,
                "controller": self.controller, "symmetry": self.symmetry,
                "trial_id": self.trial.id if self.trial else None,
                **({"models": {"equilibrium": self.models[0], "impedance": self.models[1]}} if self.models else {})}


def prosthesis_names(db: Session) -> dict[str, str]:
    return {p.slug: p.name for p in db.scalars(select(Prosthesis))}


def prostheses(db: Session, component: str | None = None) -> list[Prosthesis]:
    stmt = select(Prosthesis).order_by(Prosthesis.id)
    if component:
        stmt = stmt.where(Prosthesis.component == component)
    return list(db.scalars(stmt))


def run_from_trial(t: Trial, names: dict[str, str], result: dict | None = None) -> Run:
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


def study_runs(db: Session, job: Job) -> list[Run]:
    """The runs of a study's result, with their trials (read in one query) where they were stored."""
    names = prosthesis_names(db)
    kids = {k.id: k for k in db.scalars(select(Job).where(Job.parent_id == job.id))}
    rows = (job.result or {}).get("runs", [])
    ids = [r["trial_id"] for r in rows if r.get("trial_id")]
    trials = {t.id: t for t in db.scalars(select(Trial).where(Trial.id.in_(ids))
                                          .options(selectinload(Trial.subject), selectinload(Trial.prosthesis)))} \
        if ids else {}
    runs = []
    for r in rows:
        t = trials.get(r.get("trial_id")) if r.get("trial_id") else None
        kid = kids.get(r.get("job_id"))
        if t is not None:
            runs.append(run_from_trial(t, names, kid.result if kid else None))
        else:
            res = kid.result if kid and kid.result else {}
            m = r.get("models") or res.get("models")
            models = (m.get("equilibrium"), m.get("impedance")) if m else None
            runs.append(Run(r["prosthesis"], arm_name(names.get(r["prosthesis"], r["prosthesis"]), models),
                            float(r["speed_mps"]), r["controller"], None, res, res.get("symmetry", []), models))
    return runs


def latest_runs(db: Session, slugs: list[str], controller: str | None, subject_code: str | None = None) -> list[Run]:
    """The newest simulated trial per (prosthesis, speed, controller) for the chosen prostheses."""
    names = prosthesis_names(db)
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
            seen[key] = run_from_trial(t, names)
    order = {s: i for i, s in enumerate(slugs)}
    return sorted(seen.values(), key=lambda r: (r.speed_mps, order.get(r.prosthesis, 99), r.controller))


def latest_leg_runs(db: Session, subject_code: str | None = None, speed_mps: float | None = None) -> list[Run]:
    """The newest simulated trial per arm (knee, foot or knee–ankle prosthesis, and the OSL's models),
    speed and robot controller."""
    names = prosthesis_names(db)
    stmt = (select(Trial).join(Prosthesis, Prosthesis.id == Trial.prosthesis_id)
            .where(Trial.source == "simulated", Prosthesis.component != "hip")
            .options(selectinload(Trial.subject), selectinload(Trial.prosthesis)).order_by(Trial.id.desc()).limit(500))
    if subject_code:
        stmt = stmt.join(Subject, Subject.id == Trial.subject_id).where(Subject.code == subject_code)
    seen: dict[tuple, Run] = {}
    for t in db.scalars(stmt):
        r = run_from_trial(t, names)
        if speed_mps is not None and round(r.speed_mps, 2) != speed_mps:
            continue
        seen.setdefault((r.arm, round(r.speed_mps, 2), r.controller), r)
    return sorted(seen.values(), key=lambda r: (r.speed_mps, r.arm, r.controller))


def replay_runs(db: Session, capture: Trial) -> list[Run]:
    """The newest simulated run per (prosthesis, controller) that replays ``capture``, in catalogue
    order of the hip prostheses, ANN control first."""
    names = prosthesis_names(db)
    replays = [r for r in db.scalars(select(Trial).where(Trial.source == "simulated", Trial.subject_id == capture.subject_id)
                                     .options(selectinload(Trial.subject), selectinload(Trial.prosthesis))
                                     .order_by(Trial.id.desc()))
               if (r.meta or {}).get("capture_trial_id") == capture.id]
    seen: dict[tuple, Run] = {}
    for r in replays:
        seen.setdefault((r.prosthesis.slug if r.prosthesis else "", r.controller), run_from_trial(r, names))
    order = {p.slug: i for i, p in enumerate(prostheses(db, "hip"))}
    return sorted(seen.values(), key=lambda r: (order.get(r.prosthesis, 99), r.controller != "ann"))


# --- a subject's symmetry and suitability ----------------------------------------------------

def _analysed_captures(db: Session, subject_ids: Iterable[int] | None = None) -> list[Trial]:
    stmt = select(Trial).where(Trial.source == "capture", Trial.analysis.is_not(None)).order_by(Trial.id)
    if subject_ids is not None:
        stmt = stmt.where(Trial.subject_id.in_(list(subject_ids)))
    return [t for t in db.scalars(stmt) if isinstance(t.analysis, dict)]  # a JSON null is "no analysis" too


def symmetry_of(trials: list[Trial]) -> dict[str, Any]:
    """Mean SI per parameter over analysed captures, and the suitability verdict (``gse.gait``'s rule)."""
    from gse.gait import HIP_SI_LIMIT_PERCENT, KNEE_SI_LIMIT_PERCENT, suitable_for_robot

    per: dict[str, list[tuple[float, float]]] = {}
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
    mean_si = float(np.mean([r["si_percent_abs_mean"] for r in rows])) if rows else None
    return {"rows": rows, "n_trials": len(trials), "hip_si_percent": hip, "knee_si_percent": knee,
            "suitable": suitable_for_robot(hip, knee), "mean_si_percent": mean_si,
            "hip_limit_percent": HIP_SI_LIMIT_PERCENT, "knee_limit_percent": KNEE_SI_LIMIT_PERCENT}


def subject_symmetry(db: Session, subject: Subject) -> dict[str, Any]:
    return symmetry_of(_analysed_captures(db, [subject.id]))


def symmetry_by_subject(db: Session) -> dict[int, dict[str, Any]]:
    """:func:`subject_symmetry` of every subject, from one query (a subject without captures included)."""
    trials: dict[int, list[Trial]] = defaultdict(list)
    for t in _analysed_captures(db):
        trials[t.subject_id].append(t)
    return {sid: symmetry_of(trials.get(sid, [])) for sid in db.scalars(select(Subject.id))}
