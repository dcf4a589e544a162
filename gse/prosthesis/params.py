"""Typed simulation parameters of a prosthesis, per component (hip, knee, foot, knee–ankle).

Each parameter has a unit, a type, a physically possible range, and a default with its source (the
catalogue's reference product of that component; a parameter only some products have is optional:
absent, the model it feeds is off). ``check_sim`` validates a ``sim`` dict against its component's
schema and names every problem; ``complete_sim`` adds the parameters a row lacks (what a lab gets
when a new parameter is added to the model), never changing a value the lab set.

The unit and range of a parameter follow from its name's suffix (``_m``, ``_deg``, ``_nm_per_rad``,
…), which is how every parameter in the catalogue is named; the names themselves are the catalogue's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from gse.errors import GSEError

COMPONENTS = ("hip", "knee", "foot", "knee-ankle", "ankle")
SCHEMA_OF = {"ankle": "foot"}  # an ankle unit is simulated as a foot with its ankle joint
# the product whose values are a component's defaults
REFERENCE_PRODUCT = {"hip": "otto-7e7", "knee": "ottobock-3r60", "foot": "ottobock-1c10", "knee-ankle": "osl-knee-ankle"}


class ParameterError(GSEError, ValueError):
    """A ``sim`` dict that does not fit its component's schema; ``problems`` lists (key, message)."""

    def __init__(self, problems: list[tuple[str, str]]):
        self.problems = problems
        super().__init__("; ".join(f"{k}: {m}" for k, m in problems))


@dataclass(frozen=True)
class Param:
    key: str
    unit: str
    kind: str  # "float", "int", "bool" or "text"
    minimum: float | None = None
    maximum: float | None = None
    default: Any = None  # None: optional (absent, the model it feeds is off)
    default_source: str = ""

    def describe(self) -> dict[str, Any]:
        return {"key": self.key, "unit": self.unit, "type": self.kind, "minimum": self.minimum,
                "maximum": self.maximum, "default": self.default, "default_source": self.default_source,
                "required": self.default is not None}


# (suffix, unit, minimum, maximum): the first suffix a name ends with decides; ranges are what is
# physically possible for a lower-limb prosthesis, not what is typical
_UNITS: list[tuple[str, str, float | None, float | None]] = [
    ("_nms_per_rad", "N·m·s/rad", 0.0, 1e5),
    ("_nm_per_rad", "N·m/rad", 0.0, 1e6),
    ("_n_per_m1_5", "N/m^1.5", 0.0, 1e9),
    ("_n_per_m", "N/m", 0.0, 1e8),
    ("_ns_per_m", "N·s/m", 0.0, 1e6),
    ("_s_per_m", "s/m", 0.0, 100.0),
    ("_kg_m2", "kg·m²", 0.0, 10.0),
    ("_kg", "kg", 0.0, 30.0),
    ("_nm", "N·m", 0.0, 1000.0),
    ("_n", "N", 0.0, 5000.0),
    ("_x_m", "m", -0.5, 0.5),  # positions along the foot, forward of the ankle axis
    ("_m", "m", 0.0, 2.0),
    ("_deg", "deg", -180.0, 180.0),
    ("_fraction", "1", 0.0, 1.0),
    ("_ratio", "1", 0.0, 1000.0),
    ("_coefficient", "1", 0.0, 5.0),
    ("_coefficient_kinetic", "1", 0.0, 5.0),
    ("_points", "count", 0, 200),
]


def _spec(key: str, value: Any) -> tuple[str, str, float | None, float | None]:
    if isinstance(value, bool):
        return "bool", "", None, None
    if isinstance(value, str):
        return "text", "", None, None
    for suffix, unit, lo, hi in _UNITS:
        if key.endswith(suffix):
            return ("int" if suffix == "_points" else "float"), unit, lo, hi
    return "float", "1", None, None


def _value(entry: Any) -> Any:
    return entry["value"] if isinstance(entry, dict) and "value" in entry else entry


@lru_cache(maxsize=None)
def schema(component: str) -> dict[str, Param]:
    """The parameters a prosthesis of ``component`` may have, by name."""
    from gse import catalogue

    if component not in COMPONENTS:
        raise ParameterError([("component", f"unknown component {component!r} (one of {', '.join(COMPONENTS)})")])
    component = SCHEMA_OF.get(component, component)
    products = [p for p in catalogue.prostheses() if p["component"] == component]
    reference = next(p for p in products if p["slug"] == REFERENCE_PRODUCT[component])
    ref_sim = reference.get("sim") or {}
    out: dict[str, Param] = {}
    for p in [reference] + [q for q in products if q is not reference]:
        for key, entry in (p.get("sim") or {}).items():
            if key in out:
                continue
            kind, unit, lo, hi = _spec(key, _value(entry))
            if key in ref_sim:
                default, source = _value(ref_sim[key]), (ref_sim[key].get("source", "") if isinstance(ref_sim[key], dict) else "")
                source = f"{reference['name']}: {source}" if source else reference["name"]
            else:
                default, source = None, f"optional (as {p['name']} has it)"
            out[key] = Param(key, unit, kind, lo, hi, default, source)
    return out


def _check_value(param: Param, value: Any) -> str | None:
    if param.kind == "bool":
        return None if isinstance(value, bool) else f"must be true or false, not {value!r}"[:200]
    if param.kind == "text":
        return None if isinstance(value, str) and len(value) <= 500 else "must be text of at most 500 characters"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"must be a number ({param.unit}), not {value!r}"[:200]
    if not math.isfinite(float(value)):
        return "must be a finite number"
    if param.kind == "int" and float(value) != int(value):
        return f"must be a whole number, not {value!r}"
    if param.minimum is not None and value < param.minimum or param.maximum is not None and value > param.maximum:
        return f"{value!r} {param.unit} is outside the possible range {param.minimum:g} to {param.maximum:g} {param.unit}"
    return None


def check_sim(component: str, sim: dict[str, Any]) -> dict[str, Any]:
    """``sim`` validated against its component's schema, each entry as ``{"value", "source"}``
    (a bare value gets an empty source). ParameterError names every unknown key and bad value."""
    params = schema(component)
    problems: list[tuple[str, str]] = []
    out: dict[str, Any] = {}
    for key, entry in (sim or {}).items():
        if key not in params:
            close = sorted(k for k in params if k.split("_")[0] == key.split("_")[0])[:6] or sorted(params)[:6]
            problems.append((key, f"not a parameter of a {component} prosthesis (known ones include "
                                  f"{', '.join(close)}; GET its schema for all)"))
            continue
        if isinstance(entry, dict):
            extra = set(entry) - {"value", "source"}
            if "value" not in entry or extra:
                problems.append((key, "give {\"value\": …, \"source\": \"…\"} or a bare value"))
                continue
            value, source = entry["value"], entry.get("source", "")
        else:
            value, source = entry, ""
        bad = _check_value(params[key], value)
        if bad is not None:
            problems.append((key, bad))
            continue
        if not isinstance(source, str):
            problems.append((key, f"source must be text (a paper, a table, or 'assumed: …'), not {type(source).__name__}"))
            continue
        if len(source) > 2000:
            problems.append((key, "source has more than 2000 characters"))
            continue
        out[key] = {"value": int(value) if params[key].kind == "int" else value, "source": source}
    if problems:
        raise ParameterError(problems)
    return out


def complete_sim(component: str, sim: dict[str, Any] | None, product: dict[str, Any] | None = None) -> tuple[dict[str, Any], list[str]]:
    """``sim`` with the required parameters it lacks added: from ``product`` (the row's own catalogue
    entry) where it has them, else the component's defaults. Values already there are kept as they
    are. Returns (the completed dict, the keys added)."""
    out = dict(sim or {})
    added = []
    own = (product or {}).get("sim") or {}
    for key, param in schema(component).items():
        if key in out:
            continue
        if key in own:
            out[key] = dict(own[key]) if isinstance(own[key], dict) else {"value": own[key], "source": ""}
        elif param.default is not None:
            out[key] = {"value": param.default, "source": f"default of the component ({param.default_source})"}
        else:
            continue
        added.append(key)
    return out, added


__all__ = ["COMPONENTS", "Param", "ParameterError", "check_sim", "complete_sim", "schema"]
