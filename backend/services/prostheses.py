"""Prostheses: a catalogue row as the science core's entry (the one conversion of a row to a dict)."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from backend.db.models import Prosthesis
from backend.services.common import page
from backend.services.errors import Conflict, Invalid, NotFound
from backend.services.users import record

ENTRY_FIELDS = ("slug", "name", "component", "weight_g", "motion_range_deg", "drive", "mechanism", "max_support_kg",
                "manufacturer", "source")


def prosthesis_entry(p: Prosthesis) -> dict[str, Any]:
    """A prosthesis row as the core's catalogue dict (``gse.catalogue``'s shape), with the lab's own
    ``sim`` values: what ``gse.sim`` and ``gse.prosthesis`` take."""
    return {**{k: getattr(p, k) for k in ENTRY_FIELDS}, "sim": dict(p.sim or {})}


# --- the catalogue, for the API -------------------------------------------------------------------

PROSTHESIS_NOT_NULL = ("name", "component", "sim", "manufacturer", "source")  # fields a change may not empty


def get_prosthesis(db: Session, slug: str) -> Prosthesis:
    p = db.scalar(select(Prosthesis).where(Prosthesis.slug == slug))
    if p is None:
        raise NotFound("prosthesis", slug)
    return p


def list_prostheses(db: Session, limit: int, offset: int, component: str | None = None) -> dict[str, Any]:
    """The catalogue in the order it was made, filtered, as a page of rows."""
    stmt = select(Prosthesis).order_by(Prosthesis.id)
    if component:
        stmt = stmt.where(Prosthesis.component == component)
    return page(db, stmt, limit, offset)


def create_prosthesis(db: Session, user, fields: dict[str, Any], *, ip: str = "") -> Prosthesis:
    """A new catalogue entry from checked fields (``Conflict`` when the slug is taken); audited, committed."""
    from backend.services.prosthesis_params import checked_sim
    from gse.prosthesis.params import complete_sim

    slug = fields.get("slug")
    if db.scalar(select(Prosthesis).where(Prosthesis.slug == slug)) is not None:
        raise Conflict(f"a prosthesis with slug {slug} already exists")
    # typed parameters: what is given is checked; what the component needs and is not given, its default
    fields = {**fields, "sim": complete_sim(fields["component"], checked_sim(fields["component"], fields.get("sim")))[0]}
    p = Prosthesis(**fields)
    db.add(p)
    try:
        db.flush()
        record(db, user, "create", "prosthesis", p.slug, {}, ip)
        db.commit()
    except IntegrityError:  # another request created the same slug between the check and here
        db.rollback()
        raise Conflict(f"a prosthesis with slug {slug} already exists") from None
    return p


def update_prosthesis(db: Session, user, slug: str, changes: dict[str, Any], *, ip: str = "") -> Prosthesis:
    """Change a catalogue entry's checked fields (those of ``PROSTHESIS_NOT_NULL`` may not be emptied);
    audited, committed."""
    from backend.services.prosthesis_params import checked_sim

    p = get_prosthesis(db, slug)
    for k, v in changes.items():
        if v is None and k in PROSTHESIS_NOT_NULL:
            raise Invalid(f"{k} cannot be null", fields=[((k,), "may not be null")])
    if "sim" in changes or "component" in changes:  # the parameters must fit the (new) component's schema
        changes = {**changes, "sim": checked_sim(changes.get("component", p.component), changes.get("sim", p.sim))}
    for k, v in changes.items():
        setattr(p, k, v)
    record(db, user, "update", "prosthesis", p.slug, {"fields": sorted(changes)}, ip)
    db.commit()
    return p
