"""Normative references: the published sets and a lab's frozen ones (INTERFACE.md ``GET /references``)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Path, Request
from pydantic import BaseModel, Field

from backend.auth import Researcher, SessionDep, Viewer, audit
from backend.routers.common import MAX_ID, ReleasingRoute
from backend.services import references as svc

router = APIRouter(route_class=ReleasingRoute, tags=["references"])

RefPath = Annotated[str, Path(min_length=1, max_length=64, pattern=r"^[a-z0-9][a-z0-9-]*$")]


class ReferenceIn(BaseModel):
    name: str = Field(min_length=1, max_length=200)
    trial_ids: list[Annotated[int, Field(ge=1, le=MAX_ID)]] = Field(min_length=1, max_length=500)
    population: str = Field(default="", max_length=500)
    notes: str = Field(default="", max_length=5000)


@router.get("/references", summary="Normative references: published sets and the lab's frozen ones")
def list_references(db: SessionDep, _u: Viewer):
    return svc.list_references(db)


@router.get("/references/{reference_id}", summary="One reference with its bands")
def read_reference(reference_id: RefPath, db: SessionDep, _u: Viewer):
    return svc.reference_document(db, reference_id)


@router.post("/references", status_code=201, summary="Freeze a lab reference from chosen analysed captures")
def create_reference(body: ReferenceIn, request: Request, db: SessionDep, user: Researcher):
    row = svc.create_reference(db, name=body.name, trial_ids=body.trial_ids, user_id=user.id,
                               population=body.population, notes=body.notes)
    audit(db, user, "create", "reference", row.id, {"name": row.name, "version": row.version,
                                                    "trial_ids": row.trial_ids}, request)
    db.commit()
    return svc.reference_document(db, svc.lab_reference_id(row))
