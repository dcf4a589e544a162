"""What GSE Lab will make of a file, before it is uploaded (``gse check``, INTERFACE.md).

:func:`check_file` reads a file exactly as an upload does (:func:`gse.io.read`) and analyses it as
the analysis job would; a file that cannot be read gets the same reason the upload's 422 gives.
"""

from __future__ import annotations

from pathlib import Path

from gse.errors import GaitDataError, UnsupportedFormatError

from ._read import EXTENSIONS, read


def refusal_reason(exc: GaitDataError) -> str:
    """The error's message without the file name in front (the upload's 422 says the same)."""
    text = str(exc)
    prefix = f"{exc.source}: " if exc.source else ""
    return text[len(prefix):] if prefix and text.startswith(prefix) else text


def files_to_check(paths) -> list[Path]:
    """Files named, and the gait files (known extensions) inside folders named, in order."""
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            out += sorted(f for f in p.rglob("*") if f.is_file() and f.suffix.lower() in EXTENSIONS)
        else:
            out.append(p)
    return out


def check_file(path: str | Path) -> dict:
    """``{"file", "ok", "format", "duration_s", "rates_hz", "markers", "plates", "plates_loaded",
    "file_events", "lab_frame", "cycles", "events_by_source", "no_cycle_reason", "notes"}`` for a
    file that reads, ``{"file", "ok": False, "status", "reason"}`` for one that does not."""
    from gse.gait import analyze

    path = Path(path)
    try:
        rec = read(path)
    except UnsupportedFormatError as exc:
        return {"file": str(path), "ok": False, "status": 415, "reason": refusal_reason(exc)}
    except GaitDataError as exc:
        return {"file": str(path), "ok": False, "status": 422, "reason": refusal_reason(exc)}
    plates = rec.meta.get("force_plates") or []
    ends = [s.t0_s + s.n_samples / s.rate_hz for s in rec.streams.values()]
    fmt = rec.meta.get("format")
    verdict = {
        "file": str(path), "ok": True, "format": fmt if isinstance(fmt, str) else "+".join(fmt or []),
        "duration_s": round(max(ends), 3) if ends else 0.0,
        "rates_hz": {name: s.rate_hz for name, s in rec.streams.items()
                     if name in ("markers", "analogs", "emg") or name.startswith("grf_")
                     and not name.startswith("grf_moment")},
        "markers": len(rec.marker_labels()),
        "plates": len(plates),
        "plates_loaded": sum(1 for p in plates if p.get("loaded")) if all("loaded" in p for p in plates) else None,
        "file_events": [{k: e.get(k) for k in ("label", "side", "time_s")} for e in rec.meta.get("file_events", [])],
        "lab_frame": rec.meta.get("lab_frame"),
    }
    result = analyze(rec).to_dict()
    verdict["cycles"] = result["cycles"]
    by_source: dict[str, int] = {}
    for e in result["events"]:
        by_source[e["source"] or "unknown"] = by_source.get(e["source"] or "unknown", 0) + 1
    verdict["events_by_source"] = by_source
    verdict["no_cycle_reason"] = result.get("no_cycle_reason")
    verdict["plate_contacts"] = result.get("plate_contacts", [])
    verdict["notes"] = list(rec.notes) + list(result.get("notes", []))
    return verdict


def verdict_line(v: dict) -> str:
    """One line a lab engineer reads."""
    name = Path(v["file"]).name
    if not v["ok"]:
        return f"{name}: REFUSED ({v['status']}) — {v['reason']}"
    lf = v.get("lab_frame") or {}
    sides = {}
    for e in v["file_events"]:
        sides[e["side"] or "?"] = sides.get(e["side"] or "?", 0) + 1
    parts = [v["format"], f"{v['duration_s']:g} s",
             ", ".join(f"{k} {r:g} Hz" for k, r in v["rates_hz"].items() if k in ("markers", "analogs")) or None,
             f"{v['markers']} markers", (f"plates {v['plates_loaded']}/{v['plates']} loaded" if v["plates_loaded"] is not None
              else f"plates {v['plates']}"),
             f"file events {len(v['file_events'])}" + (f" ({', '.join(f'{k} {n}' for k, n in sides.items())})"
                                                      if sides else ""),
             f"up {lf.get('vertical')}, forward {lf.get('forward')}" if lf else None,
             f"cycles right {v['cycles']['right']} left {v['cycles']['left']}",
             ("events " + ", ".join(f"{k} {n}" for k, n in v["events_by_source"].items()))
             if v["events_by_source"] else None]
    line = f"{name}: reads — " + "; ".join(p for p in parts if p)
    if v.get("no_cycle_reason"):
        line += f" — {v['no_cycle_reason']}"
    return line
