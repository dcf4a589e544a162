"""simulate: one GSE test run, stored as a `simulated` trial with its streams.

The subject's capture (given, or the one nearest the speed) gives the pelvic trajectory and
the able-bodied reference (its right, intact side) the symmetry index is computed against.
"""

from __future__ import annotations

import time
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import selectinload

from backend.db.models import Prosthesis, Subject, Trial
from backend.db.session import session_scope
from backend.services.streams import load_recording
from backend.services.trials import draft_trial
from workers.runner import JobCancelled, JobContext, JobFailed

NEEDED = ("pelvis_position",)


def prosthesis_entry(p: Prosthesis) -> dict[str, Any]:
    """A prosthesis row as the core's catalogue dict (with any lab-edited `sim` values)."""
    return {"slug": p.slug, "name": p.name, "component": p.component, "weight_g": p.weight_g,
            "motion_range_deg": p.motion_range_deg, "drive": p.drive, "mechanism": p.mechanism,
            "max_support_kg": p.max_support_kg, "manufacturer": p.manufacturer, "source": p.source,
            "sim": dict(p.sim or {})}


def pick_capture(db, subject: Subject, speed_mps: float, trial_id: int | None) -> Trial:
    if trial_id is not None:
        trial = db.get(Trial, trial_id, options=[selectinload(Trial.streams)])
    else:
        captures = list(db.scalars(select(Trial).where(Trial.subject_id == subject.id, Trial.source == "capture")
                                   .options(selectinload(Trial.streams))))
        captures = [t for t in captures if {s.name for s in t.streams} >= set(NEEDED)]
        if not captures:
            raise JobFailed(f"subject {subject.code} has no capture trial with a pelvic trajectory to replay; "
                            "upload one (C3D or TRC with ASIS/PSIS markers) first")
        trial = min(captures, key=lambda t: (abs((t.speed_mps if t.speed_mps is not None else 1e9) - speed_mps), -t.id))
    missing = set(NEEDED) - {s.name for s in trial.streams}
    if missing:
        raise JobFailed(f"trial {trial.id} has no {', '.join(sorted(missing))} stream to replay")
    return trial


def run(ctx: JobContext, p) -> dict:
    from gse.errors import GSEError
    from gse.sim import PelvicTrajectory, ReferenceGait, SimulationCancelled, simulate

    with session_scope() as db:
        subject = db.scalar(select(Subject).where(Subject.code == p.subject))
        if subject is None:
            raise JobFailed(f"unknown subject {p.subject!r}")
        pros = db.scalar(select(Prosthesis).where(Prosthesis.slug == p.prosthesis))
        if pros is None:
            raise JobFailed(f"unknown prosthesis {p.prosthesis!r}")
        entry = prosthesis_entry(pros)
        capture = pick_capture(db, subject, p.speed_mps, p.trial)
        capture_id, mass = capture.id, subject.mass_kg
        ctx.progress(0.02, f"reading capture trial {capture.id}")
        recording = load_recording(ctx.store, capture)
    if mass is None:
        raise JobFailed(f"subject {p.subject} has no body mass; set mass_kg first")
    ctx.log(f"replaying trial {capture_id} ({p.subject}) with {entry['name']} at {p.speed_mps} m/s, "
            f"{p.controller} control, {p.duration_s:g} s, {p.rig} rig")
    trajectory = PelvicTrajectory.from_recording(recording)
    try:
        reference = ReferenceGait.from_recording(recording, side="right", mass_kg=mass)
    except GSEError as exc:
        ctx.log(f"no able-bodied reference from trial {capture_id}: {exc}")
        reference = None

    def progress(fraction: float, message: str = "") -> None:
        ctx.progress(0.05 + 0.85 * fraction, message)

    t_sim = time.perf_counter()
    try:
        if entry["component"] != "hip":  # issue 14: knee, knee–ankle, foot on the replayed thigh
            from workers.kinds._socket import simulate_socket_job
            run_ = simulate_socket_job(ctx, p, recording, entry, mass, progress)
        else:
            run_ = simulate(trajectory, entry, p.speed_mps, p.controller, p.duration_s, p.seed, mass,
                            reference=reference, progress=progress, should_stop=ctx.should_stop,
                            knee_free=p.knee_free or None, leg_length_m=p.leg_length_m, rig=p.rig)
    except SimulationCancelled:
        raise JobCancelled("cancelled during the simulation") from None
    metrics = run_.metrics
    ctx.log(f"simulated {p.duration_s:g} s in {time.perf_counter() - t_sim:.2f} s "
            f"(including inverse kinematics and metrics)")
    ctx.check_cancel()
    t_store = time.perf_counter()
    ctx.progress(0.92, "storing the simulated trial")
    summary = {k: metrics[k] for k in ("tracking", "interface", "hip", "grf", "stance_percent", "rig", "knee", "ankle",
                                        "leg_layout", "models") if k in metrics}
    with session_scope() as db:
        subject = db.scalar(select(Subject).where(Subject.code == p.subject))
        pros = db.scalar(select(Prosthesis).where(Prosthesis.slug == p.prosthesis))
    draft = draft_trial(ctx.store, subject_id=subject.id, recording=run_.recording, source="simulated",
                        speed_mps=p.speed_mps, prosthesis=pros, controller=p.controller, user_id=ctx.user_id,
                        produced_by_job_id=ctx.job_id, track=ctx.track, notes=f"PTSR replay of trial {capture_id}",
                        extra_meta={"capture_trial_id": capture_id, "seed": p.seed, "duration_s": p.duration_s,
                                    **({"models": metrics["models"]} if metrics.get("models") else {}),
                                    "summary": summary, "symmetry": metrics.get("symmetry", [])})
    with session_scope() as db:
        trial_id = draft.insert(db).id
    ctx.log(f"stored simulated trial {trial_id} in {time.perf_counter() - t_store:.2f} s")
    return {"trial_id": trial_id, "capture_trial_id": capture_id, **metrics}
