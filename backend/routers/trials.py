"""Trials: upload (multipart), list and filter, original files, streams, analysis and cycles."""

from __future__ import annotations

import json
from typing import Annotated, Literal

from fastapi import APIRouter, File, Form, Query, Request, UploadFile
from fastapi.responses import JSONResponse, Response, StreamingResponse
from sqlalchemy import select
from sqlalchemy.orm import selectinload

from backend.auth import Clinician, SessionDep, Viewer, audit
from backend.db.models import Job, Prosthesis, Trial, TrialFile, TrialStream
from backend.services.errors import Unavailable
from backend.errors import Problem, not_found
from backend.routers.common import IdPath, IdQuery, LimitQ, OffsetQ, ReleasingRoute, paginate
from backend.schemas import CyclesOut, Page, TrialOut
from backend.services import jobs as job_service
from backend.services.streams import export_stream, stream_from_parquet
from backend.services.trials import delete_trial_artifacts, trial_document, upload_trial
from backend.settings import get_settings
from backend.storage import get_store

router = APIRouter(route_class=ReleasingRoute, tags=["trials"])


def get_trial(db, trial_id: int) -> Trial:
    t = db.scalar(select(Trial).where(Trial.id == trial_id)
                  .options(selectinload(Trial.files), selectinload(Trial.streams)))
    if t is None:
        raise not_found("trial", trial_id)
    return t


def start_analysis(db, trial: Trial, user_id: int | None, reference: str | None = None) -> Job | None:
    """Queue the trial's analysis; a broker failure is recorded on the job, not raised."""
    params = {"trial": trial.id, **({"reference": reference} if reference else {})}
    try:
        job, _ = job_service.submit(db, "analyze", params, user_id=user_id)
    except Unavailable as exc:  # the broker was down: the job was made, and failed saying so
        job = db.get(Job, exc.job_id) if exc.job_id else None
    if job is not None:
        trial.analysis_job_id = job.id
        trial.analysis = None
        db.commit()
    return job


@router.post("/trials", response_model=TrialOut, status_code=201,
             summary="Upload a trial: one or more files (C3D, TRC with its MOT files, CSV)",
             responses={413: {"description": "over the upload limit"}, 415: {"description": "unknown format"},
                        422: {"description": "unreadable file or bad field"}})
def create_trial(request: Request, db: SessionDep, user: Clinician,
                 file: Annotated[list[UploadFile], File(description="one or more files")],
                 subject_id: Annotated[int, Form(ge=1)],
                 speed_mps: Annotated[float | None, Form(gt=0, le=5)] = None,
                 prosthesis: Annotated[str | None, Form(max_length=64)] = None,
                 notes: Annotated[str, Form(max_length=5000)] = ""):
    parts = [(f.filename, f.file, f.content_type) for f in file]
    trial = upload_trial(db, get_store(), subject_id=subject_id, parts=parts, speed_mps=speed_mps,
                         prosthesis_slug=prosthesis or None, notes=notes, user_id=user.id,
                         limit=get_settings().upload_limit_bytes)
    audit(db, user, "create", "trial", trial.id, {"subject_id": subject_id, "files": [f.name for f in trial.files]},
          request)
    db.commit()
    start_analysis(db, trial, user.id)
    db.refresh(trial)
    return trial_document(db, trial)


@router.get("/trials", response_model=Page[TrialOut], summary="List trials, filtered")
def list_trials(db: SessionDep, _u: Viewer, limit: LimitQ = 50, offset: OffsetQ = 0,
                subject_id: IdQuery = None,
                prosthesis: Annotated[str | None, Query(max_length=64)] = None,
                source: Literal["capture", "simulated", "benchmark"] | None = None,
                controller: Annotated[str | None, Query(max_length=20)] = None,
                speed_mps: Annotated[float | None, Query(gt=0, le=5)] = None,
                benchmark_id: IdQuery = None):
    stmt = (select(Trial).options(selectinload(Trial.files), selectinload(Trial.streams))
            .order_by(Trial.id.desc()))
    if subject_id is not None:
        stmt = stmt.where(Trial.subject_id == subject_id)
    if prosthesis:
        stmt = stmt.join(Prosthesis, Prosthesis.id == Trial.prosthesis_id).where(Prosthesis.slug == prosthesis)
    if source:
        stmt = stmt.where(Trial.source == source)
    if controller:
        stmt = stmt.where(Trial.controller == controller)
    if speed_mps is not None:
        stmt = stmt.where(Trial.speed_mps.between(speed_mps - 1e-6, speed_mps + 1e-6))
    if benchmark_id is not None:
        stmt = stmt.where(Trial.benchmark_id == benchmark_id)
    items, total = paginate(db, stmt, limit, offset)
    return {"items": [trial_document(db, t) for t in items], "total": total, "limit": limit, "offset": offset}


@router.get("/trials/{trial_id}", response_model=TrialOut, summary="One trial")
def read_trial(trial_id: IdPath, db: SessionDep, _u: Viewer):
    return trial_document(db, get_trial(db, trial_id))


@router.delete("/trials/{trial_id}", status_code=204, summary="Delete a trial with its files and streams")
def delete_trial(trial_id: IdPath, request: Request, db: SessionDep, user: Clinician):
    t = get_trial(db, trial_id)
    if user.role != "admin" and t.created_by != user.id:
        raise Problem(403, "only the trial's uploader or an admin may delete it")
    audit(db, user, "delete", "trial", t.id, {"subject_id": t.subject_id}, request)
    prefix = t.store_prefix
    db.delete(t)
    db.commit()
    delete_trial_artifacts(get_store(), prefix)


@router.get("/trials/{trial_id}/files/{name}", summary="An original file, byte-exact",
            response_class=StreamingResponse, responses={200: {"content": {"application/octet-stream": {}}}})
def download_file(trial_id: IdPath, name: str, request: Request, db: SessionDep, user: Viewer):
    f = db.scalar(select(TrialFile).where(TrialFile.trial_id == trial_id, TrialFile.name == name))
    if f is None:
        get_trial(db, trial_id)
        raise not_found("file", name)
    audit(db, user, "export", "trial_file", f"{trial_id}/{name}", {"sha256": f.sha256}, request)
    db.commit()
    store = get_store()
    return StreamingResponse(store.iter_chunks(f.key), media_type="application/octet-stream",
                             headers={"Content-Disposition": f'attachment; filename="{f.name}"',
                                      "Content-Length": str(f.size), "X-Content-SHA256": f.sha256})


@router.get("/trials/{trial_id}/streams/{name}", summary="A stored stream as CSV, Parquet or JSON",
            responses={200: {"content": {"text/csv": {}, "application/json": {}, "application/vnd.apache.parquet": {}}}})
def read_stream(trial_id: IdPath, name: str, request: Request, db: SessionDep, user: Viewer,
                format: Literal["csv", "parquet", "json"] = "csv"):
    row = db.scalar(select(TrialStream).where(TrialStream.trial_id == trial_id, TrialStream.name == name))
    if row is None:
        get_trial(db, trial_id)
        raise not_found("stream", name)
    stream = stream_from_parquet(get_store().read_bytes(row.key))
    body, media = export_stream(stream, format)
    audit(db, user, "export", "trial_stream", f"{trial_id}/{name}", {"format": format}, request)
    db.commit()
    ext = {"csv": "csv", "parquet": "parquet", "json": "json"}[format]
    return Response(body, media_type=media,
                    headers={"Content-Disposition": f'attachment; filename="trial{trial_id}-{name}.{ext}"'})


@router.post("/trials/{trial_id}/analyze", status_code=202, summary="Run the trial's analysis again")
def reanalyze(trial_id: IdPath, db: SessionDep, user: Clinician,
              reference: Annotated[str | None, Query(min_length=1, max_length=64,
                                                      description="reference id (GET /references)")] = None):
    t = get_trial(db, trial_id)
    if reference:
        from backend.services.references import check_reference_id

        check_reference_id(db, reference)
    job = start_analysis(db, t, user.id, reference)
    return {"job_id": job.id if job else None}


def _analysis_state(db, t: Trial):
    if t.analysis is not None:
        return None
    if t.analysis_job_id is None:
        raise Problem(409, f"trial {t.id} has not been analysed; POST /api/v1/trials/{t.id}/analyze")
    job = db.get(Job, t.analysis_job_id)
    if job is None or job.status == "cancelled":
        raise Problem(409, f"trial {t.id}'s analysis did not run; POST /api/v1/trials/{t.id}/analyze")
    if job.status == "failed":
        raise Problem(422, f"the analysis of trial {t.id} failed: {job.error_reason}",
                      title="Analysis Failed")
    return JSONResponse({"job_id": job.id, "status": job.status}, status_code=202)


@router.get("/trials/{trial_id}/analysis", summary="Gait events, cycles, spatiotemporal parameters, SI",
            responses={202: {"description": "the analysis is still running: {job_id}"},
                       422: {"description": "the analysis failed"}})
def read_analysis(trial_id: IdPath, db: SessionDep, _u: Viewer):
    t = get_trial(db, trial_id)
    pending = _analysis_state(db, t)
    if pending is not None:
        return pending
    return t.analysis


@router.get("/trials/{trial_id}/cycles", response_model=CyclesOut,
            summary="Mean ± SD of a quantity over gait cycles, 0–100 %",
            responses={202: {"description": "the analysis is still running"}})
def read_cycles(trial_id: IdPath, db: SessionDep, _u: Viewer,
                stream: Annotated[str, Query(max_length=64, description="e.g. grf_vertical, hip_angle")] = "grf_vertical",
                side: Literal["left", "right"] = "left"):
    t = get_trial(db, trial_id)
    pending = _analysis_state(db, t)
    if pending is not None:
        return pending
    key = f"{t.store_prefix}/cycles.json"
    store = get_store()
    if not store.exists(key):
        raise Problem(404, f"trial {t.id} has no cycle curves")
    bands = json.loads(store.read_bytes(key))
    band = bands.get(stream, {}).get(side)
    if band is None:
        have = ", ".join(f"{q}/{s}" for q, sides in bands.items() for s in sides) or "none"
        raise Problem(404, f"trial {t.id} has no {stream} cycles for the {side} side (has: {have})")
    return {"stream": stream, "side": side, **band}
