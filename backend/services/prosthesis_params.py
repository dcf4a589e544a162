"""Typed prosthesis parameters at the service edge: a ``sim`` dict checked against its component's
schema (``gse.prosthesis.params``) before it is stored, and every stored row brought up to date when
the model gains a parameter (seeding and migration 0005 call ``bring_up_to_date``)."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import Prosthesis
from backend.services.errors import Invalid


def schema_document(component: str) -> list[dict[str, Any]]:
    """A component's parameters with units, types, ranges, defaults and their sources."""
    from gse.prosthesis.params import ParameterError, schema

    try:
        return [p.describe() for p in schema(component).values()]
    except ParameterError as exc:
        raise Invalid(str(exc), field="component") from None


def checked_sim(component: str, sim: dict[str, Any] | None) -> dict[str, Any]:
    """``sim`` as it will be stored ({"value", "source"} per parameter), or Invalid naming each bad key."""
    from gse.prosthesis.params import ParameterError, check_sim

    try:
        return check_sim(component, sim or {})
    except ParameterError as exc:
        raise Invalid(f"sim: {exc}", fields=[(("sim", key), msg) for key, msg in exc.problems]) from None


def completed(rows: list[tuple[Any, str, str, dict | None]]) -> list[tuple[Any, dict[str, Any], list[str]]]:
    """For rows of (id, slug, component, sim): (id, the completed sim, the keys added) of those that
    lack a parameter their component's schema requires — a catalogue product gets its own catalogue
    values, a lab's own prosthesis the component's defaults; a value already there is never changed."""
    from gse import catalogue
    from gse.prosthesis.params import COMPONENTS, complete_sim

    products = {p["slug"]: p for p in catalogue.prostheses()}
    out = []
    for ident, slug, component, sim in rows:
        if component not in COMPONENTS:
            continue
        product = products.get(slug)
        if product is not None and product["component"] != component:
            product = None  # the lab changed what the row is: its catalogue values no longer apply
        new, keys = complete_sim(component, sim, product)
        if keys:
            out.append((ident, new, keys))
    return out


def bring_up_to_date(db: Session) -> dict[str, list[str]]:
    """Every prosthesis row completed (see ``completed``); the keys added, by slug."""
    rows = {p.id: p for p in db.scalars(select(Prosthesis).order_by(Prosthesis.id))}
    added = {}
    for ident, sim, keys in completed([(p.id, p.slug, p.component, p.sim) for p in rows.values()]):
        rows[ident].sim = sim
        added[rows[ident].slug] = keys
    db.flush()
    return added
