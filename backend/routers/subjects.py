"""Subjects (pseudonymous: a code, never a name) and prostheses (by slug)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request
from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError

from backend.auth import Admin, Clinician, Researcher, SessionDep, Viewer, audit
from backend.db.models import ModelSubject, Prosthesis, Subject, TrainedModel, Trial
from backend.errors import Problem, not_found
from backend.routers.common import IdPath, LimitQ, OffsetQ, ReleasingRoute, paginate
from backend.schemas import (
    Page,
    ProsthesisCreate,
    ProsthesisOut,
    ProsthesisUpdate,
    SubjectCreate,
    SubjectOut,
    SubjectUpdate,
)

router = APIRouter(route_class=ReleasingRoute, tags=["subjects and prostheses"])


def _subject_doc(db, s: Subject) -> dict:
    n = db.scalar(select(func.count()).select_from(Trial).where(Trial.subject_id == s.id)) or 0
    doc = SubjectOut.model_validate(s).model_dump()
    doc["trials"] = n
    return doc


def _get_subject(db, subject_id: int) -> Subject:
    s = db.get(Subject, subject_id)
    if s is None:
        raise not_found("subject", subject_id)
    return s


@router.get("/subjects", response_model=Page[SubjectOut], summary="List subjects")
def list_subjects(db: SessionDep, _u: Viewer, limit: LimitQ = 50, offset: OffsetQ = 0,
                  group: Annotated[str | None, Query(max_length=20)] = None,
                  code: Annotated[str | None, Query(max_length=32)] = None):
    stmt = select(Subject).order_by(Subject.code)
    if group:
        stmt = stmt.where(Subject.group == group)
    if code:
        stmt = stmt.where(Subject.code == code)
    items, total = paginate(db, stmt, limit, offset)
    return {"items": [_subject_doc(db, s) for s in items], "total": total, "limit": limit, "offset": offset}


@router.post("/subjects", response_model=SubjectOut, status_code=201, summary="Create a subject")
def create_subject(body: SubjectCreate, request: Request, db: SessionDep, user: Clinician):
    if db.scalar(select(Subject).where(Subject.code == body.code)) is not None:
        raise Problem(409, f"a subject with code {body.code} already exists")
    s = Subject(**body.model_dump())
    db.add(s)
    try:
        db.flush()
    except IntegrityError:
        db.rollback()
        raise Problem(409, f"a subject with code {body.code} already exists") from None
    audit(db, user, "create", "subject", s.id, {"code": s.code}, request)
    db.commit()
    return _subject_doc(db, s)


@router.get("/subjects/{subject_id}", response_model=SubjectOut, summary="One subject")
def get_subject(subject_id: IdPath, db: SessionDep, _u: Viewer):
    return _subject_doc(db, _get_subject(db, subject_id))


@router.patch("/subjects/{subject_id}", response_model=SubjectOut, summary="Change a subject")
def update_subject(subject_id: IdPath, body: SubjectUpdate, request: Request, db: SessionDep, user: Clinician):
    s = _get_subject(db, subject_id)
    changes = body.model_dump(exclude_unset=True)
    for k, v in changes.items():
        if v is None and k in ("group", "amputation", "notes"):
            raise Problem(422, f"{k} cannot be null", errors=[{"loc": ["body", k], "msg": "may not be null"}])
        setattr(s, k, v)
    audit(db, user, "update", "subject", s.id, {"fields": sorted(changes)}, request)
    db.commit()
    return _subject_doc(db, s)


@router.delete("/subjects/{subject_id}", status_code=204, summary="Delete a subject and its trials (admin)",
               responses={409: {"description": "the subject's data trained a model"}})
def delete_subject(subject_id: IdPath, request: Request, db: SessionDep, user: Admin):
    from backend.services.trials import delete_trial_artifacts
    from backend.storage import get_store

    s = _get_subject(db, subject_id)
    models = list(db.scalars(select(TrainedModel.id).join(ModelSubject, ModelSubject.model_id == TrainedModel.id)
                             .where(ModelSubject.subject_id == s.id).order_by(TrainedModel.id)))
    if models:
        names = ", ".join(f"model {m}" for m in models)
        raise Problem(409, f"subject {s.code} trained {names}; delete those models first")
    trials = list(db.scalars(select(Trial).where(Trial.subject_id == s.id)))
    trial_ids = [t.id for t in trials]
    prefixes = [t.store_prefix for t in trials]
    for t in trials:
        db.delete(t)
    audit(db, user, "delete", "subject", s.id, {"code": s.code, "trials": trial_ids}, request)
    db.delete(s)
    db.commit()
    store = get_store()
    for prefix in prefixes:
        delete_trial_artifacts(store, prefix)


# --- prostheses -------------------------------------------------------------------------------

def _get_prosthesis(db, slug: str) -> Prosthesis:
    p = db.scalar(select(Prosthesis).where(Prosthesis.slug == slug))
    if p is None:
        raise not_found("prosthesis", slug)
    return p


@router.get("/prostheses", response_model=Page[ProsthesisOut], summary="The prosthesis catalogue")
def list_prostheses(db: SessionDep, _u: Viewer, limit: LimitQ = 100, offset: OffsetQ = 0,
                    component: Annotated[str | None, Query(max_length=20)] = None):
    stmt = select(Prosthesis).order_by(Prosthesis.id)
    if component:
        stmt = stmt.where(Prosthesis.component == component)
    items, total = paginate(db, stmt, limit, offset)
    return {"items": items, "total": total, "limit": limit, "offset": offset}


@router.post("/prostheses", response_model=ProsthesisOut, status_code=201, summary="Add a prosthesis")
def create_prosthesis(body: ProsthesisCreate, request: Request, db: SessionDep, user: Researcher):
    if db.scalar(select(Prosthesis).where(Prosthesis.slug == body.slug)) is not None:
        raise Problem(409, f"a prosthesis with slug {body.slug} already exists")
    p = Prosthesis(**body.model_dump())
    db.add(p)
    try:
        db.flush()
        audit(db, user, "create", "prosthesis", p.slug, {}, request)
        db.commit()
    except IntegrityError:  # another request created the same slug between the check and here
        db.rollback()
        raise Problem(409, f"a prosthesis with slug {body.slug} already exists") from None
    return p


@router.get("/prostheses/{slug}", response_model=ProsthesisOut, summary="One prosthesis by slug")
def get_prosthesis(slug: str, db: SessionDep, _u: Viewer):
    return _get_prosthesis(db, slug)


@router.patch("/prostheses/{slug}", response_model=ProsthesisOut, summary="Change a prosthesis")
def update_prosthesis(slug: str, body: ProsthesisUpdate, request: Request, db: SessionDep, user: Researcher):
    p = _get_prosthesis(db, slug)
    changes = body.model_dump(exclude_unset=True)
    for k, v in changes.items():
        if v is None and k in ("name", "component", "sim", "manufacturer", "source"):
            raise Problem(422, f"{k} cannot be null", errors=[{"loc": ["body", k], "msg": "may not be null"}])
        setattr(p, k, v)
    audit(db, user, "update", "prosthesis", p.slug, {"fields": sorted(changes)}, request)
    db.commit()
    return p
