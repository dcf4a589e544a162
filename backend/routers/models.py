"""Trained models (the registry) and imported benchmarks."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Request
from fastapi.responses import StreamingResponse

from backend.auth import Researcher, SessionDep, Viewer, client_ip
from backend.routers.common import IdPath, LimitQ, OffsetQ, ReleasingRoute
from backend.schemas import BenchmarkOut, ModelOut, Page
from backend.services import models as model_service
from backend.storage import get_store

router = APIRouter(route_class=ReleasingRoute, tags=["models"])


@router.get("/models", response_model=Page[ModelOut], summary="Trained models, newest first")
def list_models(db: SessionDep, _u: Viewer, limit: LimitQ = 50, offset: OffsetQ = 0,
                kind: Literal["equilibrium", "impedance"] | None = None):
    return model_service.list_models(db, limit, offset, kind)


@router.get("/models/{model_id}", response_model=ModelOut, summary="One model")
def read_model(model_id: IdPath, db: SessionDep, _u: Viewer):
    return model_service.model_document(model_service.get_model(db, model_id))


@router.get("/models/{model_id}/artifacts/{name}", summary="Download a model artifact",
            response_class=StreamingResponse, responses={200: {"content": {"application/octet-stream": {}}}})
def download_artifact(model_id: IdPath, name: str, request: Request, db: SessionDep, user: Viewer):
    a = model_service.artifact_for_export(db, model_id, name, user, ip=client_ip(request))
    media = "application/json" if name.endswith(".json") else "application/octet-stream"
    return StreamingResponse(get_store().iter_chunks(a.key), media_type=media,
                             headers={"Content-Disposition": f'attachment; filename="{a.name}"',
                                      "Content-Length": str(a.size), "X-Content-SHA256": a.sha256})


@router.delete("/models/{model_id}", status_code=204, summary="Delete a model and its artifacts")
def delete_model(model_id: IdPath, request: Request, db: SessionDep, user: Researcher):
    model_service.delete_model(db, model_id, user, ip=client_ip(request))  # Forbidden → 403


@router.get("/benchmarks", response_model=Page[BenchmarkOut], summary="Imported benchmark datasets")
def list_benchmarks(db: SessionDep, _u: Viewer, limit: LimitQ = 50, offset: OffsetQ = 0):
    return model_service.list_benchmarks(db, limit, offset)


@router.get("/benchmarks/{benchmark_id}", response_model=BenchmarkOut, summary="One benchmark")
def read_benchmark(benchmark_id: IdPath, db: SessionDep, _u: Viewer):
    return model_service.get_benchmark(db, benchmark_id)
