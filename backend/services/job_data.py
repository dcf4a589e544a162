"""What the job kinds and their submission checks read from the lab, and the rows they write: the
inputs of a run (subject, prosthesis, the capture it replays), a benchmark's trials, a trained model
and its artifacts. The kinds and ``workers.params`` reach the database only through here.

Rows come back loaded with what the caller reads (``expire_on_commit`` is off), so a kind closes its
session before it reads artifacts from the store."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload

from backend.db.models import Benchmark, ModelArtifact, ModelSubject, Prosthesis, Subject, TrainedModel, Trial
from backend.db.session import session_scope
from backend.services.errors import Invalid

REPLAY_STREAMS = ("pelvis_position",)  # what a run replays from a capture


@contextlib.contextmanager
def session() -> Iterator[Session]:
    """A short session for a kind's reads and writes (committed and closed at the end of the block)."""
    with session_scope() as db:
        yield db


# --- subjects, prostheses, trials ----------------------------------------------------------------

def subject_by_code(db: Session, code: str) -> Subject | None:
    return db.scalar(select(Subject).where(Subject.code == code))


def subject(db: Session, subject_id: int) -> Subject | None:
    return db.get(Subject, subject_id)


def subject_id_by_code(db: Session, code: str) -> int | None:
    return db.scalar(select(Subject.id).where(Subject.code == code))


def prosthesis_by_slug(db: Session, slug: str) -> Prosthesis | None:
    return db.scalar(select(Prosthesis).where(Prosthesis.slug == slug))


def prosthesis_component(db: Session, slug: str) -> str | None:
    return db.scalar(select(Prosthesis.component).where(Prosthesis.slug == slug))


def trial(db: Session, trial_id: int, *, streams: bool = False, subject: bool = False) -> Trial | None:
    options = ([selectinload(Trial.streams)] if streams else []) + ([selectinload(Trial.subject)] if subject else [])
    return db.get(Trial, trial_id, options=options)


def pick_capture(db: Session, subject: Subject, speed_mps: float, trial_id: int | None) -> Trial:
    """The capture a run replays: the one asked for, else the subject's capture (with a pelvic
    trajectory) nearest the run's speed, the newest of equals. Invalid when there is none."""
    if trial_id is not None:
        found = db.get(Trial, trial_id, options=[selectinload(Trial.streams)])
        if found is None:
            raise Invalid(f"trial {trial_id} does not exist", field="params.trial")
    else:
        captures = list(db.scalars(select(Trial).where(Trial.subject_id == subject.id, Trial.source == "capture")
                                   .options(selectinload(Trial.streams))))
        captures = [t for t in captures if {s.name for s in t.streams} >= set(REPLAY_STREAMS)]
        if not captures:
            raise Invalid(f"subject {subject.code} has no capture trial with a pelvic trajectory to replay; "
                          "upload one (C3D or TRC with ASIS/PSIS markers) first")
        found = min(captures, key=lambda t: (abs((t.speed_mps if t.speed_mps is not None else 1e9) - speed_mps), -t.id))
    missing = set(REPLAY_STREAMS) - {s.name for s in found.streams}
    if missing:
        raise Invalid(f"trial {found.id} has no {', '.join(sorted(missing))} stream to replay")
    return found


def set_trial_analysis(db: Session, trial_id: int, job_id: int, document: dict[str, Any]) -> None:
    """Only the trial's current analysis job may write its document."""
    from sqlalchemy import update

    db.execute(update(Trial).where(Trial.id == trial_id, Trial.analysis_job_id == job_id).values(analysis=document))


def set_analysis_job(db: Session, trial_id: int, job_id: int) -> None:
    db.get(Trial, trial_id).analysis_job_id = job_id


# --- benchmarks ---------------------------------------------------------------------------------

def benchmark(db: Session, benchmark_id: int | None) -> Benchmark | None:
    """The benchmark asked for, else the newest."""
    if benchmark_id:
        return db.get(Benchmark, benchmark_id)
    return db.scalar(select(Benchmark).order_by(Benchmark.id.desc()))


def any_benchmark(db: Session) -> bool:
    return db.scalar(select(Benchmark.id).limit(1)) is not None


def benchmark_trials(db: Session, benchmark_id: int) -> list[Trial]:
    return list(db.scalars(select(Trial).where(Trial.benchmark_id == benchmark_id, Trial.source == "benchmark")
                           .options(selectinload(Trial.streams), selectinload(Trial.subject)).order_by(Trial.id)))


def add_benchmark(db: Session, **fields: Any) -> Benchmark:
    bench = Benchmark(**fields)
    db.add(bench)
    db.flush()
    return bench


def subject_for_benchmark(db: Session, code: str, mass_kg: float | None, height_m: float | None, note: str) -> Subject:
    """A benchmark's subject: the lab's row of that code, made (able-bodied) when there is none."""
    s = subject_by_code(db, code)
    if s is None:
        s = Subject(code=code, group="able-bodied", amputation="none", mass_kg=mass_kg,
                    height_cm=height_m * 100 if height_m else None, notes=note)
        db.add(s)
        db.flush()
    return s


def subjects_by_codes(db: Session, codes: set[str]) -> dict[str, Subject]:
    return {s.code: s for s in db.scalars(select(Subject).where(Subject.code.in_(codes)))}


# --- trained models -------------------------------------------------------------------------------

def model(db: Session, model_id: int, *, artifacts: bool = False) -> TrainedModel | None:
    return db.get(TrainedModel, model_id, options=[selectinload(TrainedModel.artifacts)] if artifacts else [])


def add_model(db: Session, artifacts: list[dict[str, Any]], subject_codes: list[str], **fields: Any) -> TrainedModel:
    """A trained model's rows: the model, its artifacts (already in the store) and the subjects it
    was trained on (those the lab has)."""
    m = TrainedModel(**fields)
    db.add(m)
    db.flush()
    for a in artifacts:
        db.add(ModelArtifact(model_id=m.id, **a))
    for code in subject_codes:
        sid = subject_id_by_code(db, code)
        if sid is not None:
            db.add(ModelSubject(model_id=m.id, subject_id=sid))
    return m


def artifact_names(db: Session, model_id: int) -> set[str]:
    return {a.name for a in db.scalars(select(ModelArtifact).where(ModelArtifact.model_id == model_id))}


def add_artifacts(db: Session, model_id: int, artifacts: list[dict[str, Any]]) -> None:
    """Artifact rows for files already in the store; a name the model has meanwhile is kept."""
    have = artifact_names(db, model_id)
    for a in artifacts:
        if a["name"] not in have:
            db.add(ModelArtifact(model_id=model_id, **a))


def replace_evaluation(db: Session, model_id: int, job_id: int, figures: dict[str, Any], artifact: dict[str, Any]) -> list[str]:
    """A model's new evaluation: its figures merged into the metrics and its evaluation.json artifact
    replaced. Returns the store keys of the files it replaced (to delete once committed)."""
    m = db.get(TrainedModel, model_id)
    if m is None:
        raise Invalid(f"model {model_id} was deleted while it was evaluated")
    m.metrics = {**(m.metrics or {}), **figures, "evaluation_job_id": job_id}
    old = db.scalar(select(ModelArtifact).where(ModelArtifact.model_id == model_id,
                                                ModelArtifact.name == "evaluation.json"))
    replaced = []
    if old is not None:
        replaced.append(old.key)
        db.delete(old)
        db.flush()
    db.add(ModelArtifact(model_id=model_id, name="evaluation.json", **artifact))
    return replaced
