"""The one place where file units become SI units.

Files state units in many spellings (``mm``, ``N.mm``, ``Nmm``, ``N*m``, ``deg``, ``µV``…).
:func:`parse_unit` turns a spelling into (quantity, factor to SI, SI name).
"""

from __future__ import annotations

import math

from gse.errors import GaitDataError

# quantity -> SI name as recordings spell it
SI = {"length": "m", "force": "N", "moment": "N·m", "angle": "rad", "voltage": "V", "time": "s",
      "mass": "kg", "speed": "m/s", "none": "1", "raw": "ADC"}

_FACTORS: dict[str, tuple[str, float]] = {
    "m": ("length", 1.0), "metre": ("length", 1.0), "meter": ("length", 1.0), "metres": ("length", 1.0),
    "meters": ("length", 1.0), "mm": ("length", 1e-3), "cm": ("length", 1e-2),
    "n": ("force", 1.0), "nt": ("force", 1.0), "newton": ("force", 1.0), "newtons": ("force", 1.0), "kn": ("force", 1e3),
    "nm": ("moment", 1.0), "ntm": ("moment", 1.0), "nmm": ("moment", 1e-3), "ntmm": ("moment", 1e-3), "knm": ("moment", 1e3),
    "rad": ("angle", 1.0), "radian": ("angle", 1.0), "radians": ("angle", 1.0),
    "deg": ("angle", math.pi / 180.0), "degree": ("angle", math.pi / 180.0),
    "degrees": ("angle", math.pi / 180.0), "°": ("angle", math.pi / 180.0),
    "v": ("voltage", 1.0), "volt": ("voltage", 1.0), "volts": ("voltage", 1.0), "mv": ("voltage", 1e-3),
    "uv": ("voltage", 1e-6),
    "s": ("time", 1.0), "sec": ("time", 1.0), "ms": ("time", 1e-3),
    "kg": ("mass", 1.0),
    "m/s": ("speed", 1.0), "mps": ("speed", 1.0),
    # C3D writers: "mete" (METERS cut to four characters), "d.u." (dimensionless units), raw counts
    "mete": ("length", 1.0), "du": ("none", 1.0), "adc": ("raw", 1.0), "count": ("raw", 1.0),
    "1": ("none", 1.0), "-": ("none", 1.0), "": ("none", 1.0),
}

# canonical stream -> the quantity its values must have (gse/recording.py)
CANONICAL_QUANTITY = {
    "markers": "length", "grf_right": "force", "grf_left": "force", "cop_right": "length",
    "cop_left": "length", "grf_moment_right": "moment", "grf_moment_left": "moment",
    "joint_angles": "angle", "model_angles": "angle", "joint_moments": "moment", "pelvis_position": "length",
    "pelvis_orientation": "angle", "emg": "voltage",
}


def _normalise(text: str) -> str:
    t = text.strip().lower().replace("µ", "u").replace("μ", "u")
    for sep in ("·", "*", ".", " ", "_", "-"):
        t = t.replace(sep, "")
    return t.replace("newtonmetre", "nm").replace("newtonmeter", "nm")


def parse_unit(text: str, source: str | None = None, what: str = "") -> tuple[str, float, str]:
    """``(quantity, factor, si_name)`` such that ``value_si = value * factor``."""
    key = _normalise(text)
    if key not in _FACTORS and key.endswith("s") and key[:-1] in _FACTORS and len(key) > 2:
        key = key[:-1]
    try:
        quantity, factor = _FACTORS[key]
    except KeyError:
        where = f" for {what}" if what else ""
        raise GaitDataError(f"unknown unit {text!r}{where}", source) from None
    return quantity, factor, SI[quantity]


def length_factor(text: str, source: str | None = None, what: str = "positions") -> float:
    quantity, factor, _ = parse_unit(text, source, what)
    if quantity != "length":
        raise GaitDataError(f"{what} must be a length, but the unit is {text!r}", source)
    return factor
