"""Trial streams in the artifact store: one Parquet file per stream, metadata in the row."""

from __future__ import annotations

import io
import json
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from backend.db.models import Trial
from backend.storage import ArtifactStore
from gse.recording import GaitEvent, Recording, Stream


def stream_key(prefix: str, name: str) -> str:
    return f"{prefix}/streams/{name}.parquet"


def stream_to_parquet(stream: Stream) -> bytes:
    cols = {c: pa.array(stream.data[:, i]) for i, c in enumerate(stream.channels)}
    table = pa.table(cols)
    meta = {"gse.stream": json.dumps({"name": stream.name, "rate_hz": stream.rate_hz, "units": stream.units,
                                       "frame": stream.frame, "t0_s": stream.t0_s})}
    table = table.replace_schema_metadata({**(table.schema.metadata or {}), **meta})
    buf = io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue()


def stream_from_parquet(data: bytes) -> Stream:
    table = pq.read_table(io.BytesIO(data))
    meta = json.loads(table.schema.metadata[b"gse.stream"])
    channels = list(table.column_names)
    arr = np.column_stack([table.column(c).to_numpy() for c in channels]) if channels else np.zeros((0, 0))
    return Stream(name=meta["name"], data=arr, channels=channels, rate_hz=meta["rate_hz"], units=meta["units"],
                  frame=meta["frame"], t0_s=meta.get("t0_s", 0.0))


def store_streams(store: ArtifactStore, prefix: str, recording: Recording, track=None) -> list[dict[str, Any]]:
    """Write every stream of ``recording`` under ``prefix``; returns the rows' fields.

    ``track(key)`` is told each key before it is written.
    """
    rows = []
    for stream in recording.streams.values():
        key = stream_key(prefix, stream.name)
        if track is not None:
            track(key)
        store.put_bytes(key, stream_to_parquet(stream))
        rows.append({"name": stream.name, "rate_hz": float(stream.rate_hz), "units": stream.units,
                     "frame": stream.frame, "channels": list(stream.channels), "n_samples": stream.n_samples,
                     "t0_s": float(stream.t0_s), "key": key})
    return rows


def events_to_json(events: list[GaitEvent] | None) -> list[dict[str, Any]] | None:
    if events is None:
        return None
    return [{"side": e.side, "heel_strike_s": e.heel_strike_s, "toe_off_s": e.toe_off_s} for e in events]


def recording_meta(recording: Recording) -> dict[str, Any]:
    meta = {k: v for k, v in recording.meta.items() if _jsonable(v)}
    meta["notes"] = list(recording.notes)
    ev = events_to_json(recording.events)
    if ev is not None:
        meta["events"] = ev
    return meta


def load_recording(store: ArtifactStore, trial: Trial, names: list[str] | None = None) -> Recording:
    rec = Recording(meta=dict(trial.meta or {}))
    for row in trial.streams:
        if names is not None and row.name not in names:
            continue
        rec.add(stream_from_parquet(store.read_bytes(row.key)))
    ev = (trial.meta or {}).get("events")
    if ev is not None:
        rec.events = [GaitEvent(e.get("side"), e.get("heel_strike_s"), e.get("toe_off_s")) for e in ev]
    if trial.speed_mps is not None:
        rec.meta.setdefault("speed_mps", trial.speed_mps)
    return rec


def export_stream(stream: Stream, fmt: str) -> tuple[bytes, str]:
    """The stream as csv, parquet or json bytes, with its media type."""
    if fmt == "parquet":
        return stream_to_parquet(stream), "application/vnd.apache.parquet"
    if fmt == "json":
        doc = {"name": stream.name, "rate_hz": stream.rate_hz, "units": stream.units, "frame": stream.frame,
               "t0_s": stream.t0_s, "channels": stream.channels, "time_s": _clean(stream.time),
               "data": {c: _clean(stream.data[:, i]) for i, c in enumerate(stream.channels)}}
        return json.dumps(doc, allow_nan=False).encode(), "application/json"
    if fmt == "csv":
        out = io.StringIO()
        out.write(f"# stream={stream.name} rate_hz={stream.rate_hz} units={stream.units} frame={stream.frame}\n")
        out.write(",".join(["time_s", *stream.channels]) + "\n")
        t = stream.time
        block = np.column_stack([t, stream.data])
        np.savetxt(out, block, delimiter=",", fmt="%.9g")
        return out.getvalue().encode(), "text/csv"
    raise ValueError(f"unknown format {fmt!r}: use csv, parquet or json")


def _clean(arr: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(x) else float(x) for x in arr]


def _jsonable(v: Any) -> bool:
    try:
        json.dumps(v, allow_nan=False)
        return True
    except (TypeError, ValueError):
        return False


def cycles_key(prefix: str) -> str:
    """Where a trial's analysis stores its cycle bands (``{quantity: {side: band}}``), under the trial's
    store prefix (``workers/kinds/analyze.py`` writes it; the dashboard and the API read it)."""
    return f"{prefix}/cycles.json"
