"""Seed data, idempotent: the prosthesis catalogue (Table II and more) and Table III's subjects.

Re-running adds what is missing and never overwrites a lab's edits: a prosthesis row that lacks a
simulation parameter its component's schema requires gets it (its own catalogue value, else the
component's default).
"""

from __future__ import annotations

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import Prosthesis, Subject
from gse import catalogue

PROSTHESIS_FIELDS = ("name", "component", "weight_g", "motion_range_deg", "drive", "mechanism", "max_support_kg",
                     "manufacturer", "source", "sim")


def seed_prostheses(db: Session) -> dict[str, int]:
    """Add the catalogue's prostheses a lab lacks, and bring every row's simulation parameters up to
    date with the typed schema (a parameter added to the model reaches existing rows; a lab's values
    are never changed)."""
    from backend.services.prosthesis_params import bring_up_to_date

    added = 0
    for entry in catalogue.prostheses():
        row = db.scalar(select(Prosthesis).where(Prosthesis.slug == entry["slug"]))
        if row is None:
            db.add(Prosthesis(slug=entry["slug"], **{k: entry.get(k) for k in PROSTHESIS_FIELDS}))
            added += 1
    db.flush()
    updated = bring_up_to_date(db)
    return {"prostheses_added": added, "prostheses_updated": len(updated)}


def seed_subjects(db: Session) -> dict[str, int]:
    added = 0
    for entry in catalogue.demo_subjects():
        if db.scalar(select(Subject).where(Subject.code == entry["code"])) is None:
            fields = {k: v for k, v in entry.items() if k != "mean_si_percent"}
            db.add(Subject(**fields, notes=f"Table III of the GSE paper (reported mean SI {entry['mean_si_percent']} %)"))
            added += 1
    db.flush()
    return {"subjects_added": added}


def seed_all(db: Session) -> dict[str, int]:
    out = seed_prostheses(db)
    out.update(seed_subjects(db))
    return out
