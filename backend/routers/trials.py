"""Trials: upload (multipart), list and filter, original files, streams, analysis and cycles."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, File, Form, Query, Request, UploadFile
from fastapi.responses import JSONResponse, Response, StreamingResponse

from backend.auth import Clinician, SessionDep, Viewer, client_ip
from backend.routers.common import IdPath, IdQuery, LimitQ, OffsetQ, ReleasingRoute
from backend.schemas import CyclesOut, Page, TrialOut
from backend.services import trials as trial_service
from backend.storage import get_store

router = APIRouter(route_class=ReleasingRoute, tags=["trials"])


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
    return trial_service.upload_and_analyse(db, subject_id=subject_id, parts=parts, speed_mps=speed_mps,
                                            prosthesis_slug=prosthesis or None, notes=notes, user=user,
                                            ip=client_ip(request))


@router.get("/trials", response_model=Page[TrialOut], summary="List trials, filtered")
def list_trials(db: SessionDep, _u: Viewer, limit: LimitQ = 50, offset: OffsetQ = 0,
                subject_id: IdQuery = None,
                prosthesis: Annotated[str | None, Query(max_length=64)] = None,
                source: Literal["capture", "simulated", "benchmark"] | None = None,
                controller: Annotated[str | None, Query(max_length=20)] = None,
                speed_mps: Annotated[float | None, Query(gt=0, le=5)] = None,
                benchmark_id: IdQuery = None):
    return trial_service.list_trials(db, limit, offset, subject_id=subject_id, prosthesis=prosthesis, source=source,
                                     controller=controller, speed_mps=speed_mps, benchmark_id=benchmark_id)


@router.get("/trials/{trial_id}", response_model=TrialOut, summary="One trial")
def read_trial(trial_id: IdPath, db: SessionDep, _u: Viewer):
    return trial_service.trial_document(db, trial_service.get_trial(db, trial_id))


@router.delete("/trials/{trial_id}", status_code=204, summary="Delete a trial with its files and streams")
def delete_trial(trial_id: IdPath, request: Request, db: SessionDep, user: Clinician):
    trial_service.delete_trial(db, trial_id, user, ip=client_ip(request))  # Forbidden → 403


@router.get("/trials/{trial_id}/files/{name}", summary="An original file, byte-exact",
            response_class=StreamingResponse, responses={200: {"content": {"application/octet-stream": {}}}})
def download_file(trial_id: IdPath, name: str, request: Request, db: SessionDep, user: Viewer):
    f = trial_service.file_for_export(db, trial_id, name, user, ip=client_ip(request))
    return StreamingResponse(get_store().iter_chunks(f.key), media_type="application/octet-stream",
                             headers={"Content-Disposition": f'attachment; filename="{f.name}"',
                                      "Content-Length": str(f.size), "X-Content-SHA256": f.sha256})


@router.get("/trials/{trial_id}/streams/{name}", summary="A stored stream as CSV, Parquet or JSON",
            responses={200: {"content": {"text/csv": {}, "application/json": {}, "application/vnd.apache.parquet": {}}}})
def read_stream(trial_id: IdPath, name: str, request: Request, db: SessionDep, user: Viewer,
                format: Literal["csv", "parquet", "json"] = "csv"):
    body, media = trial_service.export_trial_stream(db, trial_id, name, format, user, ip=client_ip(request))
    ext = {"csv": "csv", "parquet": "parquet", "json": "json"}[format]
    return Response(body, media_type=media,
                    headers={"Content-Disposition": f'attachment; filename="trial{trial_id}-{name}.{ext}"'})


@router.post("/trials/{trial_id}/analyze", status_code=202, summary="Run the trial's analysis again")
def reanalyze(trial_id: IdPath, db: SessionDep, user: Clinician,
              reference: Annotated[str | None, Query(min_length=1, max_length=64,
                                                      description="reference id (GET /references)")] = None):
    job = trial_service.reanalyse(db, trial_id, user.id, reference)
    return {"job_id": job.id if job else None}


def _pending(db, t) -> JSONResponse | None:
    """202 with the job while the analysis runs (409 or 422 when it did not or failed: domain errors)."""
    pending = trial_service.analysis_pending(db, t)
    return JSONResponse(pending, status_code=202) if pending is not None else None


@router.get("/trials/{trial_id}/analysis", summary="Gait events, cycles, spatiotemporal parameters, SI",
            responses={202: {"description": "the analysis is still running: {job_id}"},
                       422: {"description": "the analysis failed"}})
def read_analysis(trial_id: IdPath, db: SessionDep, _u: Viewer):
    t = trial_service.get_trial(db, trial_id)
    pending = _pending(db, t)
    return pending if pending is not None else t.analysis


@router.get("/trials/{trial_id}/cycles", response_model=CyclesOut,
            summary="Mean ± SD of a quantity over gait cycles, 0–100 %",
            responses={202: {"description": "the analysis is still running"}})
def read_cycles(trial_id: IdPath, db: SessionDep, _u: Viewer,
                stream: Annotated[str, Query(max_length=64, description="e.g. grf_vertical, hip_angle")] = "grf_vertical",
                side: Literal["left", "right"] = "left"):
    t = trial_service.get_trial(db, trial_id)
    pending = _pending(db, t)
    return pending if pending is not None else trial_service.cycle_band(t, stream, side)
