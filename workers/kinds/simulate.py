"""simulate: one GSE test run, stored as a `simulated` trial with its streams.

The subject's capture (given, or the one nearest the speed) gives the pelvic trajectory and
the able-bodied reference (its right, intact side) the symmetry index is computed against.
"""

from __future__ import annotations

import time

from backend.services import job_data
from backend.services.prostheses import prosthesis_entry
from backend.services.streams import load_recording
from backend.services.trials import draft_trial
from workers.runner import JobCancelled, JobContext, JobFailed

pick_capture = job_data.pick_capture  # the capture a run replays (also used by the study kind)


MARKS = ("reference", "reference_symmetry", "unsuitable_capture", "capture_suitability", "plausibility")


def run_reference(db, subject, p):
    """The normative reference a run is read against: the named one without this subject, else the
    published set of the run's speed class."""
    from backend.services.references import get_reference, leg_length_m
    from gse.gait import default_reference

    if getattr(p, "reference", None):
        return get_reference(db, p.reference, exclude_subject_id=subject.id)
    return default_reference(p.speed_mps, leg_length_m(subject))


def run_marks(metrics: dict, capture_analysis: dict, reference, allow_unsuitable: bool, mass: float | None) -> dict:
    """What a run's result, page and report say beside its figures: its reference, SI against it, whether
    the replayed capture failed the suitability rule, and plausibility flags."""
    from gse.gait import plausibility_flags, reference_symmetry

    suitable = capture_analysis.get("suitable")
    grf = metrics.get("grf") or {}
    return {
        "reference": {**reference.tag(), "stance_percent": (reference.spatiotemporal or {}).get("stance_percent")},
        "reference_symmetry": reference_symmetry(metrics.get("per_stride") or {}, reference),
        "unsuitable_capture": bool(suitable is False and allow_unsuitable),
        "capture_suitability": {"suitable": suitable, **(capture_analysis.get("suitability") or {})},
        "plausibility": {"flags": plausibility_flags(
            stance_percent={"prosthetic side": metrics.get("stance_percent")},
            grf_peak_n_per_kg={"prosthetic side": grf.get("peak_n_per_kg")}, mass_kg=mass,
            stance_range=(reference.spatiotemporal or {}).get("stance_percent"), reference_name=reference.name)},
    }


def _inputs(db, p, trial_id: int | None):
    """A run's subject, prosthesis row and the capture it replays (JobFailed naming what is missing)."""
    subject = job_data.subject_by_code(db, p.subject)
    if subject is None:
        raise JobFailed(f"unknown subject {p.subject!r}")
    pros = job_data.prosthesis_by_slug(db, p.prosthesis)
    if pros is None:
        raise JobFailed(f"unknown prosthesis {p.prosthesis!r}")
    return subject, pros, pick_capture(db, subject, p.speed_mps, trial_id)


def run(ctx: JobContext, p) -> dict:
    from gse.errors import GSEError
    from gse.sim import PelvicTrajectory, ReferenceGait, SimulationCancelled, simulate

    with job_data.session() as db:
        subject, pros, capture = _inputs(db, p, p.trial)
        entry = prosthesis_entry(pros)
        capture_id, mass = capture.id, subject.mass_kg
        capture_analysis = dict(capture.analysis or {})
        norm = run_reference(db, subject, p)
    ctx.progress(0.02, f"reading capture trial {capture.id}")
    recording = load_recording(ctx.store, capture)  # the session is closed: no transaction held over file reads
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
                            knee_free=p.knee_free or None, leg_length_m=p.leg_length_m, rig=p.rig,
                            ann_parts=p.ann_parts, rig_overrides=p.rig_overrides or None)
    except SimulationCancelled:
        raise JobCancelled("cancelled during the simulation") from None
    metrics = run_.metrics
    metrics.update(run_marks(metrics, capture_analysis, norm, p.allow_unsuitable, mass))
    if metrics["unsuitable_capture"]:
        ctx.log(f"trial {capture_id} fails the suitability rule; replayed because allow_unsuitable=true")
    ctx.log(f"simulated {p.duration_s:g} s in {time.perf_counter() - t_sim:.2f} s "
            f"(including inverse kinematics and metrics)")
    ctx.check_cancel()
    t_store = time.perf_counter()
    ctx.progress(0.92, "storing the simulated trial")
    summary = {k: metrics[k] for k in ("tracking", "interface", "hip", "grf", "stance_percent", "rig", "knee", "ankle",
                                        "leg_layout", "leg_controller", "models") if k in metrics}
    draft = draft_trial(ctx.store, subject_id=subject.id, recording=run_.recording, source="simulated",
                        speed_mps=p.speed_mps, prosthesis=pros, controller=p.controller, user_id=ctx.user_id,
                        produced_by_job_id=ctx.job_id, track=ctx.track, prefix=ctx.new_folder("trial"),
                        notes=f"PTSR replay of trial {capture_id}",
                        extra_meta={"capture_trial_id": capture_id, "seed": p.seed, "duration_s": p.duration_s,
                                    **({"models": metrics["models"]} if metrics.get("models") else {}),
                                    "summary": summary, "symmetry": metrics.get("symmetry", []),
                                    **{k: metrics[k] for k in MARKS}})
    ctx.log(f"stored the simulated trial's files in {time.perf_counter() - t_store:.2f} s")
    # the trial's rows are written with the job's success, in one transaction (none if it loses)
    ctx.on_success(lambda db: {"trial_id": draft.insert(db).id}, "stored simulated trial {trial_id}")
    return {"capture_trial_id": capture_id, **metrics}


def _load_cell(store, p):
    """The subject's capture for a prosthesis and speed: (catalogue entry, trajectory, reference, mass, capture id)."""
    from gse.errors import GSEError
    from gse.sim import PelvicTrajectory, ReferenceGait

    with job_data.session() as db:
        subject, pros, capture = _inputs(db, p, None)
        entry = prosthesis_entry(pros)
        capture_id, mass = capture.id, subject.mass_kg
    recording = load_recording(store, capture)
    if mass is None:
        raise JobFailed(f"subject {p.subject} has no body mass; set mass_kg first")
    trajectory = PelvicTrajectory.from_recording(recording)
    try:
        reference = ReferenceGait.from_recording(recording, side="right", mass_kg=mass)
    except GSEError:
        reference = None
    return entry, trajectory, reference, mass, capture_id


def run_batch(ctx: JobContext, p) -> dict:
    """Several runs of one prosthesis and speed from one loaded capture, sharing the robot's joint
    reference; each run's compact metrics (gse.sim._study.compact_metrics), no trial stored. A run
    that fails (an unstable draw, a refused override) is reported with its reason, not fatal."""
    from gse.errors import GSEError
    from gse.sim import SimulationCancelled, simulate
    from gse.sim._study import compact_metrics

    entry, trajectory, reference, mass, capture_id = _load_cell(ctx.store, p)
    ctx.log(f"{len(p.variants)} runs of {entry['name']} at {p.speed_mps} m/s from trial {capture_id}, "
            f"{p.duration_s:g} s each")
    cache: dict = {}
    out = []
    t0 = time.perf_counter()
    for i, v in enumerate(p.variants):
        ctx.check_cancel()
        ctx.progress(i / len(p.variants), f"run {i + 1} of {len(p.variants)}")
        row = {"controller": v.controller, "draw": v.draw,
               "ann_parts": list(v.ann_parts) if v.ann_parts is not None else None}
        try:
            run_ = simulate(trajectory, entry, p.speed_mps, v.controller, p.duration_s, p.seed, mass,
                            reference=reference, should_stop=ctx.should_stop, leg_length_m=p.leg_length_m, rig=p.rig,
                            ann_parts=v.ann_parts, rig_overrides=v.rig_overrides or None, reference_cache=cache)
        except SimulationCancelled:
            raise JobCancelled("cancelled during the simulation") from None
        except (GSEError, ValueError) as exc:
            out.append({**row, "error": str(exc)})
            continue
        out.append({**row, **compact_metrics(run_.metrics)})
    wall = time.perf_counter() - t0
    failed = sum(1 for r in out if "error" in r)
    ctx.log(f"{len(out)} runs in {wall:.1f} s ({failed} failed)")
    return {"prosthesis": p.prosthesis, "speed_mps": p.speed_mps, "rig": p.rig, "capture_trial_id": capture_id,
            "duration_s": p.duration_s, "seed": p.seed, "runs": out, "wall_time_s": wall}
