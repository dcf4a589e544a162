"""study: the paper's grid (prostheses × speeds × controllers) as child `simulate` jobs, then its
tables: tracking-error reductions (Figs. 6–7), interface force/torque (Table IV), SI (Fig. 10)."""

from __future__ import annotations

import itertools

from sqlalchemy import select

from backend.db.models import Subject
from backend.db.session import session_scope
from backend.services.streams import load_recording
from workers.kinds.simulate import pick_capture
from workers.runner import JobContext, succeeded_children


def leg_for_study(ctx: JobContext, subject_code: str, duration_s: float) -> float | None:
    """One leg for every run: sized from the subject's capture nearest 1.0 m/s."""
    from gse.sim import PelvicTrajectory, default_leg_length_m

    with session_scope() as db:
        subject = db.scalar(select(Subject).where(Subject.code == subject_code))
        capture = pick_capture(db, subject, 1.0, None)
        recording = load_recording(ctx.store, capture, names=["pelvis_position", "pelvis_orientation",
                                                              "grf_left", "grf_right"])
    return default_leg_length_m(PelvicTrajectory.from_recording(recording), duration_s)


def run(ctx: JobContext, p) -> dict:
    if ctx.phase != "collect":
        leg = p.leg_length_m or leg_for_study(ctx, p.subject, p.duration_s)
        if leg is not None:
            ctx.log(f"one leg for every run: {leg:.3f} m from sensor face to sole")
        grid = list(itertools.product(p.prostheses, p.speeds_mps, p.controllers))
        for slug, speed, controller in grid:
            ctx.check_cancel()
            ctx.submit_child("simulate", {"subject": p.subject, "prosthesis": slug, "speed_mps": speed,
                                          "controller": controller, "duration_s": p.duration_s, "seed": p.seed,
                                          "rig": p.rig,
                                          "allow_unsuitable": p.allow_unsuitable,
                                          **({"reference": p.reference} if p.reference else {}),
                                          **({"leg_length_m": round(leg, 4)} if leg is not None else {})})
        ctx.log(f"submitted {len(grid)} simulate jobs")
        ctx.wait_for_children()

    from gse.sim import study_tables

    kids = succeeded_children(ctx.job_id, lambda k: f"run {k['id']} ({k['params'].get('prosthesis')}, "
                                                    f"{k['params'].get('speed_mps')} m/s, {k['params'].get('controller')})")
    ctx.progress(0.95, "tabulating")
    metrics = [k["result"] for k in kids]
    tables = study_tables(metrics)
    runs = [{"prosthesis": k["params"]["prosthesis"], "speed_mps": k["params"]["speed_mps"],
             "controller": k["params"]["controller"], "job_id": k["id"], "trial_id": k["result"]["trial_id"]}
            for k in kids]
    from workers.study_evaluation import evaluate_study  # Figs. 8–10 with paired statistics (issue 13)

    evaluation = evaluate_study(ctx, metrics)
    return {"subject": p.subject, "rig": p.rig, "runs": runs, **tables, **evaluation,
            "paper": {"position_reduction_percent_1mps": {"x": 45.2, "y": 37.1, "z": 39.3},
                      "velocity_reduction_percent_1mps": {"x": 38.9, "y": 27.6, "z": 40.5},
                      "position_reduction_percent_mean": {"0.5": 34.9, "1.2": 41.6},
                      "velocity_reduction_percent_mean": {"0.5": 29.3, "1.2": 38.2}}}
