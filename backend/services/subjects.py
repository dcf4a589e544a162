"""Subjects (pseudonymous: a code, never a name): the catalogue of the people a lab captures."""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.db.models import ModelSubject, Subject, TrainedModel, Trial
from backend.services.common import page
from backend.services.errors import Conflict, Invalid, NotFound
from backend.services.users import record
from backend.storage import get_store

__all__ = ["NOT_NULL", "subject_document", "subject_documents", "get_subject", "list_subjects", "create_subject",
           "update_subject", "delete_subject"]

NOT_NULL = ("group", "amputation", "notes")  # fields a change may not empty


def _trial_counts(db: Session, subject_ids: list[int]) -> dict[int, int]:
    if not subject_ids:
        return {}
    return dict(db.execute(select(Trial.subject_id, func.count()).where(Trial.subject_id.in_(subject_ids))
                           .group_by(Trial.subject_id)).all())


def _document(s: Subject, trials: int) -> dict[str, Any]:
    return {**{c.key: getattr(s, c.key) for c in Subject.__table__.columns}, "trials": trials}


def subject_documents(db: Session, subjects: list[Subject]) -> list[dict[str, Any]]:
    """Each subject as the API shows it, with its number of trials (one query for all)."""
    counts = _trial_counts(db, [s.id for s in subjects])
    return [_document(s, counts.get(s.id, 0)) for s in subjects]


def subject_document(db: Session, s: Subject) -> dict[str, Any]:
    return subject_documents(db, [s])[0]


def get_subject(db: Session, subject_id: int) -> Subject:
    s = db.get(Subject, subject_id)
    if s is None:
        raise NotFound("subject", subject_id)
    return s


def list_subjects(db: Session, limit: int, offset: int, *, group: str | None = None,
                  code: str | None = None) -> dict[str, Any]:
    """Subjects by code, filtered, as a page of documents."""
    stmt = select(Subject).order_by(Subject.code)
    if group:
        stmt = stmt.where(Subject.group == group)
    if code:
        stmt = stmt.where(Subject.code == code)
    return page(db, stmt, limit, offset, lambda items: subject_documents(db, items))


def create_subject(db: Session, user, fields: dict[str, Any], *, ip: str = "") -> dict[str, Any]:
    """A new subject (``Conflict`` when its code is taken); audited, committed; its document."""
    code = fields.get("code")
    if db.scalar(select(Subject).where(Subject.code == code)) is not None:
        raise Conflict(f"a subject with code {code} already exists")
    s = Subject(**fields)
    db.add(s)
    try:
        db.flush()
    except IntegrityError:  # another request created the same code between the check and here
        db.rollback()
        raise Conflict(f"a subject with code {code} already exists") from None
    record(db, user, "create", "subject", s.id, {"code": s.code}, ip)
    db.commit()
    return _document(s, 0)


def update_subject(db: Session, user, subject_id: int, changes: dict[str, Any], *, ip: str = "") -> dict[str, Any]:
    """Change a subject's fields (``group``, ``amputation`` and ``notes`` may not be emptied); audited,
    committed; its document."""
    s = get_subject(db, subject_id)
    for k, v in changes.items():
        if v is None and k in NOT_NULL:
            raise Invalid(f"{k} cannot be null", fields=[((k,), "may not be null")])
        setattr(s, k, v)
    record(db, user, "update", "subject", s.id, {"fields": sorted(changes)}, ip)
    db.commit()
    return subject_document(db, s)


def delete_subject(db: Session, user, subject_id: int, *, ip: str = "") -> None:
    """Delete a subject and its trials with their files; ``Conflict`` while a model trained on the
    subject's data exists. Audited; the rows go first (committed), then the files."""
    from backend.services.trials import delete_trial_artifacts

    s = get_subject(db, subject_id)
    models = list(db.scalars(select(TrainedModel.id).join(ModelSubject, ModelSubject.model_id == TrainedModel.id)
                             .where(ModelSubject.subject_id == s.id).order_by(TrainedModel.id)))
    if models:
        names = ", ".join(f"model {m}" for m in models)
        raise Conflict(f"subject {s.code} trained {names}; delete those models first")
    trials = list(db.scalars(select(Trial).where(Trial.subject_id == s.id)))
    trial_ids = [t.id for t in trials]
    prefixes = [t.store_prefix for t in trials]
    for t in trials:
        db.delete(t)
    record(db, user, "delete", "subject", s.id, {"code": s.code, "trials": trial_ids}, ip)
    db.delete(s)
    db.commit()
    store = get_store()
    for prefix in prefixes:
        delete_trial_artifacts(store, prefix)
