"""Normative references: the published sets shipped with the core, and a lab's own frozen sets.

A lab set is built once from chosen, analysed captures (``create_reference``) and never changes after:
uploads that come later are not in it. When a subject is analysed against a lab set that holds their own
captures, those captures are left out (``get_reference(..., exclude_subject_id=)``): a subject is never
part of their own reference. The default for a trial is the published Schwartz 2008 class that matches
its speed (dimensionless, by the subject's leg length from their height when known).
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from sqlalchemy import func, select
from sqlalchemy.orm import Session, selectinload

from backend.db.models import GaitReference, Subject, Trial
from backend.services.errors import Invalid, NotFound
from backend.services.streams import cycles_key
from backend.storage import get_store

LAB_PREFIX = "lab-"
PER_KG = {"grf_vertical": "N/kg", "hip_moment": "N·m/kg", "knee_moment": "N·m/kg", "ankle_moment": "N·m/kg"}


def _core():
    import gse.gait as gait

    return gait


def leg_length_m(subject: Subject | None) -> float | None:
    if subject is None or not subject.height_cm:
        return None
    return _core().leg_length_from_height(subject.height_cm / 100.0)


def lab_reference_id(row: GaitReference) -> str:
    return f"{LAB_PREFIX}{row.id}"


def _lab_reference(row: GaitReference, exclude_subject_id: int | None = None):
    gait = _core()
    parts = [c for c in row.contributions if exclude_subject_id is None or c.get("subject_id") != exclude_subject_id]
    bands = gait.pool_bands([c["bands"] for c in parts])
    subjects = {c.get("subject_id") for c in parts}
    n_cycles = max((b.n or 0 for b in bands.values()), default=0)
    name = f"{row.name} v{row.version}"
    if exclude_subject_id is not None and len(parts) < len(row.contributions):
        name += " (without the subject's own captures)"
    return gait.Reference(lab_reference_id(row), name, "lab captures: trials " + ", ".join(
        str(c["trial_id"]) for c in parts), row.population or "able-bodied captures of this lab", row.speed_class,
        bands, dict(row.spatiotemporal or {}), n_subjects=len(subjects), n_cycles=n_cycles)


def list_references(db: Session) -> list[dict[str, Any]]:
    out = [r.summary() for r in _core().published_references()]
    for row in db.scalars(select(GaitReference).order_by(GaitReference.id)):
        s = _lab_reference(row).summary()
        s.update(version=row.version, trial_ids=list(row.trial_ids), created_at=row.created_at)
        out.append(s)
    return out


def get_reference(db: Session, reference_id: str, exclude_subject_id: int | None = None):
    """The core :class:`~gse.gait.Reference` named ``reference_id``; 404 when unknown."""
    ref = _core().published_reference(reference_id)
    if ref is not None:
        return ref
    row = _lab_row(db, reference_id)
    if row is None:
        raise NotFound("reference", reference_id)
    return _lab_reference(row, exclude_subject_id)


def _lab_row(db: Session, reference_id: str) -> GaitReference | None:
    if not reference_id.startswith(LAB_PREFIX) or not reference_id[len(LAB_PREFIX):].isdigit():
        return None
    rid = int(reference_id[len(LAB_PREFIX):])
    return db.get(GaitReference, rid) if rid < 2**31 else None


def reference_document(db: Session, reference_id: str) -> dict[str, Any]:
    ref = get_reference(db, reference_id)
    doc = ref.to_dict()
    row = _lab_row(db, reference_id)
    if row is not None:
        doc.update(version=row.version, trial_ids=list(row.trial_ids), created_at=row.created_at, notes=row.notes)
    return doc


def check_reference_id(db: Session, reference_id: str | None) -> None:
    if reference_id is None:
        return
    if _core().published_reference(reference_id) is None and _lab_row(db, reference_id) is None:
        raise Invalid(f"params.reference: unknown reference {reference_id!r} (GET /references lists them)",
                      fields=[(("params", "reference"), f"unknown reference {reference_id!r}")])


def reference_for(db: Session, trial: Trial, reference_id: str | None = None):
    """The reference a trial is read against: the named one without the trial's subject, else the
    published set of the trial's speed class."""
    if reference_id:
        return get_reference(db, reference_id, exclude_subject_id=trial.subject_id)
    subject = trial.subject if trial.subject is not None else db.get(Subject, trial.subject_id)
    return _core().default_reference(trial.speed_mps, leg_length_m(subject))


def _trial_bands(trial: Trial) -> dict[str, dict]:
    """A capture's bands, both sides pooled, in the references' display units (per kg where so shown)."""
    store = get_store()
    path = cycles_key(trial.store_prefix)
    if not store.exists(path):
        return {}
    cycles = json.loads(store.read_bytes(path))
    mass = trial.subject.mass_kg if trial.subject else None
    parts = []
    for q, sides in cycles.items():
        for side, b in sides.items():
            if not b.get("n"):
                continue
            units = b.get("units", "")
            mean, sd = b["mean"], b["sd"]
            if q in PER_KG:
                if not mass:
                    continue
                mean = [None if v is None else v / mass for v in mean]
                sd = [None if v is None else v / mass for v in sd]
                units = PER_KG[q]
            parts.append({q: {"mean": mean, "sd": sd, "n": int(b["n"]), "units": units}})
    pooled = _core().pool_bands(parts)
    return {q: b.to_dict() for q, b in pooled.items()}


def create_reference(db: Session, *, name: str, trial_ids: list[int], user_id: int | None,
                     population: str = "", notes: str = "") -> GaitReference:
    """Freeze a named reference from analysed captures; the next version when the name exists."""
    name = name.strip()
    if not name:
        raise Invalid("name: a reference needs a name", fields=[(("name",), "empty")])
    ids = list(dict.fromkeys(trial_ids))
    if not ids:
        raise Invalid("trial_ids: choose at least one capture", fields=[(("trial_ids",), "empty")])
    trials = {t.id: t for t in db.scalars(select(Trial).where(Trial.id.in_(ids)).options(selectinload(Trial.subject)))}
    problems = []
    contributions = []
    for tid in ids:
        t = trials.get(tid)
        if t is None:
            problems.append(f"trial {tid} does not exist")
        elif t.source != "capture":
            problems.append(f"trial {tid} is a {t.source} trial, not a capture")
        elif t.analysis is None:
            problems.append(f"trial {tid} has no analysis yet")
        else:
            bands = _trial_bands(t)
            if not bands:
                problems.append(f"trial {tid} has no gait-cycle bands")
            else:
                contributions.append({"trial_id": tid, "subject_id": t.subject_id, "bands": bands})
    if problems:
        raise Invalid("trial_ids: " + "; ".join(problems), fields=[(("trial_ids",), m) for m in problems])
    speeds = [trials[i].speed_mps for i in ids if trials[i].speed_mps is not None]
    speed = float(np.mean(speeds)) if speeds else None
    legs = [leg_length_m(trials[i].subject) for i in ids]
    leg = float(np.mean([x for x in legs if x])) if any(legs) else None
    gait = _core()
    cls = gait.speed_class(speed, leg) if speed is not None else None
    stance = [v for i in ids for v in ((trials[i].analysis.get("spatiotemporal") or {}).get("stance_percent") or {}).values()
              if v is not None]
    stp = {"stance_percent": [float(min(stance)), float(max(stance))]} if stance else {}
    version = (db.scalar(select(func.max(GaitReference.version)).where(GaitReference.name == name)) or 0) + 1
    row = GaitReference(name=name, version=version, population=population, speed_class=cls, speed_mps=speed,
                        trial_ids=ids, contributions=contributions, spatiotemporal=stp, notes=notes,
                        created_by=user_id)
    db.add(row)
    db.flush()
    return row
