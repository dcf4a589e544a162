"""Trained models (the registry) and imported benchmarks."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Request
from fastapi.responses import StreamingResponse
from sqlalchemy import select
from sqlalchemy.orm import selectinload

from backend.auth import Researcher, SessionDep, Viewer, audit
from backend.db.models import Benchmark, ModelArtifact, TrainedModel
from backend.errors import Problem, not_found
from backend.routers.common import IdPath, LimitQ, OffsetQ, ReleasingRoute, paginate
from backend.schemas import BenchmarkOut, ModelOut, Page
from backend.services.model_documents import model_document
from backend.storage import get_store

router = APIRouter(route_class=ReleasingRoute, tags=["models"])


def _get_model(db, model_id: int) -> TrainedModel:
    m = db.scalar(select(TrainedModel).where(TrainedModel.id == model_id).options(selectinload(TrainedModel.artifacts)))
    if m is None:
        raise not_found("model", model_id)
    return m


@router.get("/models", response_model=Page[ModelOut], summary="Trained models, newest first")
def list_models(db: SessionDep, _u: Viewer, limit: LimitQ = 50, offset: OffsetQ = 0,
                kind: Literal["equilibrium", "impedance"] | None = None):
    stmt = select(TrainedModel).options(selectinload(TrainedModel.artifacts)).order_by(TrainedModel.id.desc())
    if kind:
        stmt = stmt.where(TrainedModel.kind == kind)
    items, total = paginate(db, stmt, limit, offset)
    return {"items": [model_document(m) for m in items], "total": total, "limit": limit, "offset": offset}


@router.get("/models/{model_id}", response_model=ModelOut, summary="One model")
def read_model(model_id: IdPath, db: SessionDep, _u: Viewer):
    return model_document(_get_model(db, model_id))


@router.get("/models/{model_id}/artifacts/{name}", summary="Download a model artifact",
            response_class=StreamingResponse, responses={200: {"content": {"application/octet-stream": {}}}})
def download_artifact(model_id: IdPath, name: str, request: Request, db: SessionDep, user: Viewer):
    a = db.scalar(select(ModelArtifact).where(ModelArtifact.model_id == model_id, ModelArtifact.name == name))
    if a is None:
        _get_model(db, model_id)
        raise not_found("artifact", name)
    audit(db, user, "export", "model_artifact", f"{model_id}/{name}", {}, request)
    db.commit()
    media = "application/json" if name.endswith(".json") else "application/octet-stream"
    return StreamingResponse(get_store().iter_chunks(a.key), media_type=media,
                             headers={"Content-Disposition": f'attachment; filename="{a.name}"',
                                      "Content-Length": str(a.size), "X-Content-SHA256": a.sha256})


@router.delete("/models/{model_id}", status_code=204, summary="Delete a model and its artifacts")
def delete_model(model_id: IdPath, request: Request, db: SessionDep, user: Researcher):
    m = _get_model(db, model_id)
    if user.role != "admin" and m.created_by not in (None, user.id):
        raise Problem(403, "only the model's creator or an admin may delete it")
    keys = [a.key for a in m.artifacts]
    audit(db, user, "delete", "model", m.id, {"kind": m.kind}, request)
    db.delete(m)
    db.commit()
    store = get_store()
    for k in keys:
        store.delete(k)


@router.get("/benchmarks", response_model=Page[BenchmarkOut], summary="Imported benchmark datasets")
def list_benchmarks(db: SessionDep, _u: Viewer, limit: LimitQ = 50, offset: OffsetQ = 0):
    items, total = paginate(db, select(Benchmark).order_by(Benchmark.id), limit, offset)
    return {"items": items, "total": total, "limit": limit, "offset": offset}


@router.get("/benchmarks/{benchmark_id}", response_model=BenchmarkOut, summary="One benchmark")
def read_benchmark(benchmark_id: IdPath, db: SessionDep, _u: Viewer):
    b = db.get(Benchmark, benchmark_id)
    if b is None:
        raise not_found("benchmark", benchmark_id)
    return b
