"""Subjects (pseudonymous: a code, never a name) and prostheses (by slug)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request

from backend.auth import Admin, Clinician, Researcher, SessionDep, Viewer, client_ip
from backend.routers.common import IdPath, LimitQ, OffsetQ, ReleasingRoute
from backend.schemas import (
    Page,
    ProsthesisCreate,
    ProsthesisOut,
    ProsthesisUpdate,
    SubjectCreate,
    SubjectOut,
    SubjectUpdate,
)
from backend.services import prostheses as prosthesis_service
from backend.services import subjects as subject_service

router = APIRouter(route_class=ReleasingRoute, tags=["subjects and prostheses"])


@router.get("/subjects", response_model=Page[SubjectOut], summary="List subjects")
def list_subjects(db: SessionDep, _u: Viewer, limit: LimitQ = 50, offset: OffsetQ = 0,
                  group: Annotated[str | None, Query(max_length=20)] = None,
                  code: Annotated[str | None, Query(max_length=32)] = None):
    return subject_service.list_subjects(db, limit, offset, group=group, code=code)


@router.post("/subjects", response_model=SubjectOut, status_code=201, summary="Create a subject")
def create_subject(body: SubjectCreate, request: Request, db: SessionDep, user: Clinician):
    return subject_service.create_subject(db, user, body.model_dump(), ip=client_ip(request))  # Conflict → 409


@router.get("/subjects/{subject_id}", response_model=SubjectOut, summary="One subject")
def get_subject(subject_id: IdPath, db: SessionDep, _u: Viewer):
    return subject_service.subject_document(db, subject_service.get_subject(db, subject_id))


@router.patch("/subjects/{subject_id}", response_model=SubjectOut, summary="Change a subject")
def update_subject(subject_id: IdPath, body: SubjectUpdate, request: Request, db: SessionDep, user: Clinician):
    return subject_service.update_subject(db, user, subject_id, body.model_dump(exclude_unset=True),
                                          ip=client_ip(request))


@router.delete("/subjects/{subject_id}", status_code=204, summary="Delete a subject and its trials (admin)",
               responses={409: {"description": "the subject's data trained a model"}})
def delete_subject(subject_id: IdPath, request: Request, db: SessionDep, user: Admin):
    subject_service.delete_subject(db, user, subject_id, ip=client_ip(request))


# --- prostheses -------------------------------------------------------------------------------

@router.get("/prostheses", response_model=Page[ProsthesisOut], summary="The prosthesis catalogue")
def list_prostheses(db: SessionDep, _u: Viewer, limit: LimitQ = 100, offset: OffsetQ = 0,
                    component: Annotated[str | None, Query(max_length=20)] = None):
    return prosthesis_service.list_prostheses(db, limit, offset, component)


@router.post("/prostheses", response_model=ProsthesisOut, status_code=201, summary="Add a prosthesis")
def create_prosthesis(body: ProsthesisCreate, request: Request, db: SessionDep, user: Researcher):
    return prosthesis_service.create_prosthesis(db, user, body.model_dump(), ip=client_ip(request))  # Conflict → 409


@router.get("/prosthesis-parameters/{component}", summary="The simulation parameters a component may have",
            description="Each parameter's unit, type, physically possible range, and its default with the source "
                        "(required ones have a default); PATCH/POST /prostheses refuse a `sim` that does not fit.")
def prosthesis_parameters(component: str, _u: Viewer):
    from backend.services.prosthesis_params import schema_document

    return {"component": component, "parameters": schema_document(component)}


@router.get("/prostheses/{slug}", response_model=ProsthesisOut, summary="One prosthesis by slug")
def get_prosthesis(slug: str, db: SessionDep, _u: Viewer):
    return prosthesis_service.get_prosthesis(db, slug)


@router.patch("/prostheses/{slug}", response_model=ProsthesisOut, summary="Change a prosthesis")
def update_prosthesis(slug: str, body: ProsthesisUpdate, request: Request, db: SessionDep, user: Researcher):
    return prosthesis_service.update_prosthesis(db, user, slug, body.model_dump(exclude_unset=True),
                                                ip=client_ip(request))
