"""Prostheses: a catalogue row as the science core's entry (the one conversion of a row to a dict)."""

from __future__ import annotations

from typing import Any

from backend.db.models import Prosthesis

ENTRY_FIELDS = ("slug", "name", "component", "weight_g", "motion_range_deg", "drive", "mechanism", "max_support_kg",
                "manufacturer", "source")


def prosthesis_entry(p: Prosthesis) -> dict[str, Any]:
    """A prosthesis row as the core's catalogue dict (``gse.catalogue``'s shape), with the lab's own
    ``sim`` values: what ``gse.sim`` and ``gse.prosthesis`` take."""
    return {**{k: getattr(p, k) for k in ENTRY_FIELDS}, "sim": dict(p.sim or {})}
