"""analyze: gait events, cycles, spatiotemporal parameters, symmetry and suitability of a trial.

Reads the trial's stored streams (so captures, benchmark and simulated trials are analysed the
same way), keeps the document on the trial row and the cycle bands in the artifact store.
"""

from __future__ import annotations

import json

from backend.services import job_data
from backend.services.streams import cycles_key, load_recording
from workers.runner import JobContext, JobFailed


def run(ctx: JobContext, p) -> dict:
    from backend.services.references import reference_for
    from gse.gait import analyze, compare_with_reference, implied_body_mass, plausibility_flags

    with job_data.session() as db:
        trial = job_data.trial(db, p.trial, streams=True, subject=True)
        if trial is None:
            raise JobFailed(f"trial {p.trial} does not exist")
        mass = trial.subject.mass_kg if trial.subject else None
        key = cycles_key(trial.store_prefix)
        reference = reference_for(db, trial, getattr(p, "reference", None))
    ctx.progress(0.1, "reading streams")
    recording = load_recording(ctx.store, trial)  # the session is closed: no transaction held over file reads
    ctx.check_cancel()
    ctx.progress(0.3, "detecting events and cycles")
    result = analyze(recording, subject_mass_kg=mass)
    doc = result.to_dict()
    bands = {q: {side: band.to_dict() for side, band in sides.items()} for q, sides in result.cycles.items()}
    doc["reference"] = reference.tag()
    doc["reference_comparison"] = compare_with_reference(bands, reference, mass, doc.get("spatiotemporal"))
    strides = [c for cs in result.gait_cycles.values() for c in cs]
    implied = implied_body_mass(recording, min(c.start_s for c in strides), max(c.end_s for c in strides)) \
        if strides else None
    doc["plausibility"] = {
        "implied_body_mass_kg": implied,
        "flags": plausibility_flags(
            stance_percent=(doc.get("spatiotemporal") or {}).get("stance_percent"),
            grf_peak_n_per_kg={side: g.get("peak_n_per_kg") for side, g in (doc.get("grf") or {}).items()},
            mass_kg=mass, implied_mass_kg=implied,
            stance_range=(reference.spatiotemporal or {}).get("stance_percent"), reference_name=reference.name)}
    ctx.check_cancel()
    ctx.track(key)
    ctx.store.put_bytes(key, json.dumps(bands, allow_nan=False).encode())
    # only the trial's current analysis job may write its document, and only with its success
    ctx.on_success(lambda db: job_data.set_trial_analysis(db, p.trial, ctx.job_id, doc))
    ctx.log(f"{sum(doc['cycles'].values())} cycles; suitable: {doc['suitable']}; reference: {reference.label()}")
    return doc
