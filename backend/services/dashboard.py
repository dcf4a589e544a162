"""The dashboard's page documents: what each page shows, read from the database in one place.

Each function returns a plain dict of what its page's template takes (rows it lists are the ORM
rows the templates read, loaded with what they show); the pages (``frontend/pages.py``) add only
what is presentation: figures, grids, labels. A page's id that names nothing raises ``NotFound``.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session, selectinload

from backend.db.models import TERMINAL, Benchmark, GaitReference, Job, JobLog, Prosthesis, Subject, TrainedModel, Trial, \
    User
from backend.services import job_engine
from backend.services import jobs as job_service
from backend.services.errors import NotFound
from backend.services.models import model_document
from backend.services.runs import Run, latest_leg_runs, latest_runs, prosthesis_names, prostheses, replay_runs, \
    subject_symmetry, symmetry_by_subject
from backend.services.trials import trial_documents

_TRIAL_ROWS = (selectinload(Trial.files), selectinload(Trial.streams), selectinload(Trial.subject),
               selectinload(Trial.prosthesis))


def data_version(db: Session) -> tuple:
    """A cheap fingerprint of everything the dashboard's derived curves depend on (trials, ended jobs,
    subjects' body masses, prosthesis names); see ``frontend/cache.py``."""
    trials = db.execute(select(func.count(Trial.id), func.max(Trial.id), func.sum(Trial.analysis_job_id))).one()
    # every analysis (and anything else that stores results) ends as a job; the trial's JSON
    # columns are not compared here
    ended = db.execute(select(func.count(Job.id), func.max(Job.finished_at))
                       .where(Job.status.in_(TERMINAL))).one()
    subjects = tuple(db.execute(select(Subject.id, Subject.mass_kg, Subject.group).order_by(Subject.id)).all())
    names = tuple(db.execute(select(Prosthesis.slug, Prosthesis.name).order_by(Prosthesis.id)).all())
    return tuple(trials), tuple(ended), hash(subjects), hash(names)


def grid_version(db: Session) -> tuple:
    """What the figures of a grid of simulated runs (the comparison, a study) depend on besides the runs
    themselves, which their cache key names with each trial's analysis: the subjects' body size and
    prosthetic side (per-kg curves, which side is drawn), the prostheses' names (the legends) and the
    lab's references (versioned rows: a new one is a new id). A finished analysis of a capture or any
    other job's end leaves it as it is, so those figures are not built again for it."""
    subjects = tuple(db.execute(select(Subject.id, Subject.mass_kg, Subject.height_cm, Subject.group,
                                       Subject.amputated_side).order_by(Subject.id)).all())
    names = tuple(db.execute(select(Prosthesis.slug, Prosthesis.name).order_by(Prosthesis.id)).all())
    refs = db.execute(select(func.count(GaitReference.id), func.max(GaitReference.id))).one()
    return hash(subjects), hash(names), tuple(refs)


def user(db: Session, user_id: int) -> User | None:
    return db.get(User, user_id)


# --- home ---------------------------------------------------------------------------------------

def _captures_by_subject(db: Session) -> list[dict]:
    """The lab's subjects that have captures, each with its captures by speed (the way in to a trial)."""
    rows: dict[int, dict] = {}
    for t in db.scalars(select(Trial).where(Trial.source == "capture").options(selectinload(Trial.subject))
                        .order_by(Trial.speed_mps, Trial.id)):
        entry = rows.setdefault(t.subject_id, {"subject": t.subject, "captures": []})
        entry["captures"].append(t)
    return sorted(rows.values(), key=lambda e: (e["subject"].group != "amputee", e["subject"].code))


def home_document(db: Session) -> dict[str, Any]:
    trials = trial_documents(db, db.scalars(select(Trial).where(Trial.source != "benchmark").options(*_TRIAL_ROWS)
                                            .order_by(Trial.id.desc()).limit(10)))
    jobs = [job_service.job_document(db, j, with_result=False)
            for j in db.scalars(select(Job).where(Job.parent_id.is_(None)).order_by(Job.id.desc()).limit(10))]
    running = [job_service.job_document(db, j, with_result=False)
               for j in db.scalars(select(Job).where(Job.status.in_(("queued", "running")))
                                   .order_by(Job.id.desc()).limit(20))]
    counts = {"subjects": db.scalar(select(func.count()).select_from(Subject)),
              "trials": db.scalar(select(func.count()).select_from(Trial).where(Trial.source != "benchmark")),
              "simulated": db.scalar(select(func.count()).select_from(Trial).where(Trial.source == "simulated")),
              "models": db.scalar(select(func.count()).select_from(TrainedModel))}
    study = db.scalar(select(Job).where(Job.kind == "study", Job.status == "succeeded").order_by(Job.id.desc()).limit(1))
    return {"trials": trials, "jobs": jobs, "running": running, "counts": counts, "names": prosthesis_names(db),
            "by_subject": _captures_by_subject(db), "study": study,
            "study_doc": job_service.job_document(db, study, with_result=False) if study else None}


# --- subjects -----------------------------------------------------------------------------------

def subjects_document(db: Session) -> dict[str, Any]:
    """The lab's subjects (those with captures, or no trials) and the benchmark's, each with its trial
    count and symmetry; the amputees first."""
    counts = dict(db.execute(select(Trial.subject_id, func.count(Trial.id)).group_by(Trial.subject_id)).all())
    captured = set(db.scalars(select(Trial.subject_id).where(Trial.source == "capture").distinct()))
    symmetry = symmetry_by_subject(db)
    rows, benchmark_rows = [], []
    for s in db.scalars(select(Subject).order_by(Subject.code)):
        row = {"subject": s, "trials": counts.get(s.id, 0), "symmetry": symmetry[s.id]}
        (rows if s.id in captured or not counts.get(s.id) else benchmark_rows).append(row)
    rows.sort(key=lambda r: (r["subject"].group != "amputee", r["subject"].code))
    return {"rows": rows, "benchmark_rows": benchmark_rows}


def subject_document(db: Session, subject_id: int) -> dict[str, Any]:
    """One subject: its captures and benchmark trials, its symmetry, and the newest simulated run per
    hip prosthesis, speed and controller that replays its walk."""
    s = db.get(Subject, subject_id)
    if s is None:
        raise NotFound("subject", subject_id)
    trials = trial_documents(db, db.scalars(select(Trial).where(Trial.subject_id == s.id, Trial.source != "simulated")
                                            .options(*_TRIAL_ROWS).order_by(Trial.source, Trial.speed_mps, Trial.id)))
    all_prostheses = prostheses(db)
    hips = [p.slug for p in all_prostheses if p.component == "hip"]
    n_simulated = db.scalar(select(func.count()).select_from(Trial).where(Trial.subject_id == s.id,
                                                                           Trial.source == "simulated")) or 0
    return {"subject": s, "trials": trials, "symmetry": subject_symmetry(db, s), "runs": latest_runs(db, hips, None, s.code),
            "prostheses": all_prostheses, "names": {p.slug: p.name for p in all_prostheses}, "n_simulated": n_simulated}


def _upload_subjects(db: Session) -> list[Subject]:
    """Subjects for the upload form: those with captures (the lab's own) first, benchmark subjects last."""
    captured = set(db.scalars(select(Trial.subject_id).where(Trial.source == "capture").distinct()))
    only_benchmark = set(db.scalars(select(Trial.subject_id).where(Trial.source == "benchmark").distinct())) - captured
    return sorted(db.scalars(select(Subject)), key=lambda s: (s.id in only_benchmark, s.id not in captured, s.code))


# --- prostheses ---------------------------------------------------------------------------------

def prostheses_document(db: Session) -> dict[str, Any]:
    simulated = dict(db.execute(select(Prosthesis.slug, func.count(Trial.id)).join(Trial, Trial.prosthesis_id == Prosthesis.id)
                                .where(Trial.source == "simulated").group_by(Prosthesis.slug)).all())
    speeds = sorted({round(v, 2) for v in db.scalars(select(Trial.speed_mps).where(Trial.source == "simulated")
                                                      .distinct()) if v is not None})
    return {"items": prostheses(db), "simulated": simulated, "speeds": speeds}


def compare_document(db: Session, wanted: list[str], subject: str | None, speed: str) -> dict[str, Any]:
    """The comparison of hip prostheses (``wanted``, or all, in catalogue order): their newest runs
    (all speeds, and those at ``speed`` if runs exist at it), the subjects with simulated runs, and the
    newest knee, foot and knee–ankle runs."""
    hips = prostheses(db, "hip")
    chosen = [s for s in wanted if any(h.slug == s for h in hips)] or [h.slug for h in hips]
    chosen = [h.slug for h in hips if h.slug in chosen]  # catalogue order
    all_runs = latest_runs(db, chosen, None, subject)
    all_speeds = sorted({round(r.speed_mps, 2) for r in all_runs})
    try:
        sp = round(float(speed), 2) if speed else None
    except ValueError:
        sp = None
    if sp is not None and sp not in all_speeds:
        sp = None
    subjects = list(db.scalars(select(Subject.code).where(Subject.id.in_(
        select(Trial.subject_id).where(Trial.source == "simulated"))).order_by(Subject.code)))
    return {"hips": hips, "chosen": chosen, "speeds": all_speeds, "speed": sp, "subjects": subjects,
            "runs": [r for r in all_runs if sp is None or round(r.speed_mps, 2) == sp],
            "leg_runs": latest_leg_runs(db, subject, sp), "names": prosthesis_names(db)}


# --- trials -------------------------------------------------------------------------------------

TRIALS_PAGE = 50


def trials_document(db: Session, *, subject_id: str, prosthesis: str, source: str, controller: str, speed_mps: str,
                    offset: int) -> dict[str, Any]:
    """A page of trials under the filters (benchmark trials only when asked for), with the upload
    form's choices."""
    stmt = select(Trial).options(*_TRIAL_ROWS).order_by(Trial.id.desc())
    if subject_id.isdigit():
        stmt = stmt.where(Trial.subject_id == int(subject_id))
    if prosthesis:
        stmt = stmt.join(Prosthesis, Prosthesis.id == Trial.prosthesis_id).where(Prosthesis.slug == prosthesis)
    if source in ("capture", "simulated", "benchmark"):
        stmt = stmt.where(Trial.source == source)
    elif source != "all":
        stmt = stmt.where(Trial.source != "benchmark")  # benchmark trials are training data, shown on request
    if controller in ("ann", "position"):
        stmt = stmt.where(Trial.controller == controller)
    try:
        sp = float(speed_mps) if speed_mps else None
    except ValueError:
        sp = None
    if sp is not None:
        stmt = stmt.where(Trial.speed_mps.between(sp - 1e-6, sp + 1e-6))
    total = db.scalar(select(func.count()).select_from(stmt.order_by(None).subquery())) or 0
    items = trial_documents(db, db.scalars(stmt.limit(TRIALS_PAGE).offset(offset)))
    n_benchmark = 0 if source in ("all", "benchmark") else (db.scalar(
        select(func.count()).select_from(Trial).where(Trial.source == "benchmark")) or 0)
    all_prostheses = prostheses(db)
    return {"items": items, "total": total, "subjects": _upload_subjects(db), "prostheses": all_prostheses,
            "names": {p.slug: p.name for p in all_prostheses}, "n_benchmark": n_benchmark}


def trial_row(db: Session, trial_id: int) -> Trial:
    """A trial with its files, streams, subject and prosthesis loaded."""
    t = db.get(Trial, trial_id, options=list(_TRIAL_ROWS))
    if t is None:
        raise NotFound("trial", trial_id)
    return t


def bypass_result(db: Session, trial: Trial) -> dict | None:
    """The result of the bypass job that produced this trial, if one did."""
    if trial.produced_by_job_id is None:
        return None
    job = db.get(Job, trial.produced_by_job_id)
    return job.result if job is not None and job.kind == "bypass" and job.result else None


def related_document(db: Session, t: Trial) -> dict[str, Any]:
    """Where a trial sits: the capture a simulated run replays, its study, its twin under the other
    controller, and the newest runs replaying the same capture (``siblings``, what its verdict compares it
    with); for a capture, the runs that replay it (``replay_runs``; None here)."""
    out: dict[str, Any] = {"capture": None, "study": None, "twin": None, "replays": None, "replay_runs": [],
                           "siblings": []}
    if t.source == "simulated":
        cid = (t.meta or {}).get("capture_trial_id")
        out["capture"] = db.get(Trial, cid, options=[selectinload(Trial.subject)]) if cid else None
        out["siblings"] = replay_runs(db, out["capture"]) if out["capture"] is not None else []
        producer = db.get(Job, t.produced_by_job_id) if t.produced_by_job_id else None
        if producer is not None and producer.parent_id is not None:
            parent = db.get(Job, producer.parent_id)
            out["study"] = parent if parent is not None and parent.kind == "study" else None
        if t.prosthesis is not None and t.speed_mps is not None:
            other = "position" if t.controller == "ann" else "ann"
            out["twin"] = db.scalar(
                select(Trial).where(Trial.source == "simulated", Trial.subject_id == t.subject_id,
                                    Trial.prosthesis_id == t.prosthesis_id, Trial.controller == other,
                                    Trial.speed_mps.between(t.speed_mps - 1e-6, t.speed_mps + 1e-6))
                .order_by(Trial.id.desc()).limit(1))
    elif t.source == "capture":
        out["replay_runs"] = replay_runs(db, t)
    return out


def trial_page_document(db: Session, trial_id: int) -> dict[str, Any]:
    """One trial: the row (what the figures are drawn from), its document, the analysis still
    pending (queued, running or failed), the job that produced it, a bypass test's result and where
    it sits among the lab's trials."""
    t = trial_row(db, trial_id)
    pending = None
    if t.analysis is None and t.analysis_job_id is not None:
        job = db.get(Job, t.analysis_job_id)
        if job is not None and job.status in ("queued", "running", "failed"):
            pending = job_service.job_document(db, job, with_result=False)
    producer = db.get(Job, t.produced_by_job_id) if t.produced_by_job_id else None
    return {"trial": t, "doc": trial_documents(db, [t])[0], "pending": pending, "producer": producer,
            "bypass": bypass_result(db, t), "related": related_document(db, t)}


# --- jobs ---------------------------------------------------------------------------------------

JOB_STATUSES = ("queued", "running", "succeeded", "failed", "cancelled")
JOBS_PAGE = 50


def jobs_document(db: Session, *, status: str, kind: str, offset: int) -> dict[str, Any]:
    """A page of top-level jobs, newest first, by status (one of :data:`JOB_STATUSES`) and kind."""
    stmt = select(Job).where(Job.parent_id.is_(None)).order_by(Job.id.desc())
    if status in JOB_STATUSES:
        stmt = stmt.where(Job.status == status)
    if kind:
        stmt = stmt.where(Job.kind == kind)
    total = db.scalar(select(func.count()).select_from(stmt.order_by(None).subquery())) or 0
    items = [job_service.job_document(db, j, with_result=False)
             for j in db.scalars(stmt.limit(JOBS_PAGE).offset(offset))]
    return {"items": items, "total": total}


def _subject_label(s: Subject) -> str:
    return f"{s.code} ({s.group}{', ' + s.amputation if s.amputation != 'none' else ''})"


def job_form_options(db: Session) -> dict[str, list[dict]]:
    """The choices of the job forms: subjects, prostheses, captures, trials, models, benchmarks and
    references, each as ``{"value", "label"}``."""
    from backend.services.references import list_references

    models = list(db.scalars(select(TrainedModel).order_by(TrainedModel.id.desc()).limit(300)))
    all_prostheses = prostheses(db)
    by_component = {c: [p for p in all_prostheses if p.component == c] for c in ("hip", "knee", "knee-ankle", "foot")}
    return {
        "subjects": [{"value": s.code, "label": _subject_label(s)} for s in db.scalars(select(Subject).order_by(Subject.code))],
        "capture_subjects": [{"value": s.code, "label": _subject_label(s)}
                             for s in db.scalars(select(Subject).where(Subject.id.in_(
                                 select(Trial.subject_id).where(Trial.source == "capture"))).order_by(Subject.code))],
        "hips": [{"value": p.slug, "label": p.name} for p in by_component["hip"]],
        # simulate also takes knees, the OSL knee–ankle and a foot alone (issue 14)
        "rig_prostheses": [{"value": p.slug, "label": f"{p.name} ({p.component})"}
                           for c in ("hip", "knee", "knee-ankle", "foot") for p in by_component[c]],
        "captures": [{"value": t.id, "label": f"trial {t.id}: {t.subject.code}, {t.speed_mps or '?'} m/s"}
                     for t in db.scalars(select(Trial).where(Trial.source == "capture")
                                         .options(selectinload(Trial.subject)).order_by(Trial.id.desc()).limit(300))],
        "trials": [{"value": t.id, "label": f"trial {t.id}: {t.subject.code}, {t.source}"}
                   for t in db.scalars(select(Trial).options(selectinload(Trial.subject)).order_by(Trial.id.desc()).limit(300))],
        "models": [{"value": m.id, "label": f"model {m.id}: {m.kind} network"} for m in models],
        "models_equilibrium": [{"value": m.id, "label": f"model {m.id}: equilibrium-angle network"}
                               for m in models if m.kind == "equilibrium"],
        "models_impedance": [{"value": m.id, "label": f"model {m.id}: impedance network"}
                             for m in models if m.kind == "impedance"],
        "benchmarks": [{"value": b.id, "label": f"benchmark {b.id}: {b.name}"} for b in db.scalars(select(Benchmark))],
        "references": [{"value": r["id"], "label": f"{r['name']} ({r['id']})"} for r in list_references(db)],
        "benchmark_subjects": [{"value": c, "label": c} for c in db.scalars(
            select(Subject.code).where(Subject.id.in_(select(Trial.subject_id).where(Trial.source == "benchmark")))
            .order_by(Subject.code))],
        "benchmark_trials": [{"value": t.id, "label": f"trial {t.id}: {t.subject.code}, {t.speed_mps or '?'} m/s"}
                             for t in db.scalars(select(Trial).where(Trial.source == "benchmark")
                                                 .options(selectinload(Trial.subject)).order_by(Trial.id).limit(500))],
    }


def job_page_document(db: Session, job_id: int) -> dict[str, Any]:
    """One job: its document, its log (the first 2000 lines), its children's documents and who submitted it."""
    job = db.get(Job, job_id)
    if job is None:
        raise NotFound("job", job_id)
    doc = job_service.job_document(db, job)
    logs = list(db.scalars(select(JobLog).where(JobLog.job_id == job_id).order_by(JobLog.seq).limit(2000)))
    kids = sorted(db.scalars(select(Job).where(Job.parent_id == job_id)),
                  key=lambda c: job_engine.child_order(c.child_key, c.id))  # grid order, not submission order
    children = [job_service.job_document(db, c, with_result=False) for c in kids]
    by = db.get(User, job.submitted_by) if job.submitted_by else None
    return {"job": doc, "logs": logs, "children": children, "submitter": by.email if by else "–",
            "names": prosthesis_names(db)}


# --- models -------------------------------------------------------------------------------------

def model_rows(db: Session, limit: int = 200) -> list[TrainedModel]:
    return list(db.scalars(select(TrainedModel).options(selectinload(TrainedModel.artifacts))
                           .order_by(TrainedModel.id.desc()).limit(limit)))


def models_document(db: Session) -> dict[str, Any]:
    models = model_rows(db)
    return {"models": models, "items": [model_document(m) for m in models],
            "n_benchmarks": db.scalar(select(func.count()).select_from(Benchmark)) or 0}


def model_row(db: Session, model_id: int) -> TrainedModel:
    m = db.get(TrainedModel, model_id, options=[selectinload(TrainedModel.artifacts)])
    if m is None:
        raise NotFound("model", model_id)
    return m


def job_row(db: Session, job_id: int | None) -> Job | None:
    return db.get(Job, job_id) if job_id else None


def latest_evaluation(db: Session, m: TrainedModel) -> dict | None:
    """The model's newest evaluation: its job's result, with the gait-cycle bands from evaluation.json."""
    import json

    from backend.storage import get_store

    found = None
    for job in db.scalars(select(Job).where(Job.kind == "evaluate", Job.status == "succeeded").order_by(Job.id.desc())):
        if (job.params or {}).get("model") == m.id and job.result:
            found = {"job_id": job.id, **job.result}
            break
    art = next((a for a in m.artifacts if a.name == "evaluation.json"), None)
    if art is not None:
        try:
            doc = json.loads(get_store().read_bytes(art.key))
        except (OSError, ValueError):
            doc = {}
        found = {**doc, **(found or {})} if found else {"job_id": (m.metrics or {}).get("evaluation_job_id"), **doc}
        found.setdefault("cycles", doc.get("cycles"))
    return found


def rig_runs(db: Session, m: TrainedModel, limit: int = 200) -> list[dict[str, Any]]:
    """Succeeded `simulate` runs of the OSL on the PTSR that used this model (issue 14), newest first,
    with their knee and ankle RMSD against the replayed capture — which model walks best on the rig."""
    key = "model_equilibrium" if m.kind == "equilibrium" else "model_impedance"
    out = []
    for job in db.scalars(select(Job).where(Job.kind == "simulate", Job.status == "succeeded").order_by(Job.id.desc())):
        params = job.params or {}
        if params.get(key) != m.id or not job.result:
            continue
        r = job.result
        out.append({"job_id": job.id, "trial_id": r.get("trial_id"), "subject": params.get("subject"),
                    "speed_mps": params.get("speed_mps"), "partner_model": params.get(
                        "model_impedance" if key == "model_equilibrium" else "model_equilibrium"),
                    "knee_rmsd_deg": (r.get("knee") or {}).get("rmsd_vs_reference_deg"),
                    "ankle_rmsd_deg": (r.get("ankle") or {}).get("rmsd_vs_reference_deg"),
                    "knee_peak_swing_deg": (r.get("knee") or {}).get("peak_flexion_swing_deg")})
        if len(out) >= limit:
            break
    return out


# --- studies ------------------------------------------------------------------------------------

def studies_document(db: Session) -> dict[str, Any]:
    items = [job_service.job_document(db, j, with_result=True)
             for j in db.scalars(select(Job).where(Job.kind == "study").order_by(Job.id.desc()).limit(100))]
    return {"items": items, "names": prosthesis_names(db)}


def newest_studies(db: Session, n: int) -> list[Job]:
    """The ``n`` newest succeeded studies (what the page warmer builds ahead of their first visit)."""
    return list(db.scalars(select(Job).where(Job.kind == "study", Job.status == "succeeded")
                           .order_by(Job.id.desc()).limit(n)))


def study_job(db: Session, job_id: int) -> Job:
    """A study's job, read afresh (a page may have held it while its result was written)."""
    job = db.get(Job, job_id)
    if job is None or job.kind != "study":
        raise NotFound("study", job_id)
    db.refresh(job)
    return job


def study_document(db: Session, job: Job) -> dict[str, Any]:
    """A study's job document, its runs (with their trials) and the prosthesis names."""
    from backend.services.runs import study_runs

    return {"study": job_service.job_document(db, job), "runs": study_runs(db, job) if job.result else [],
            "names": prosthesis_names(db)}


__all__ = ["Run", "bypass_result", "compare_document", "data_version", "grid_version", "home_document", "job_form_options",
           "job_page_document", "job_row", "jobs_document", "latest_evaluation", "model_row", "model_rows",
           "models_document", "newest_studies", "prostheses_document", "related_document", "rig_runs", "studies_document",
           "study_document", "study_job", "subject_document", "subjects_document", "trial_page_document",
           "trial_row", "trials_document", "user"]
