"""Trained models (the registry), their artifacts, and imported benchmarks."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload

from backend.db.models import Benchmark, ModelArtifact, TrainedModel
from backend.services.common import page
from backend.services.errors import Forbidden, NotFound
from backend.services.users import record
from backend.storage import get_store

__all__ = ["model_document", "get_model", "list_models", "artifact_for_export", "delete_model", "list_benchmarks",
           "get_benchmark"]


def model_document(m: TrainedModel) -> dict[str, Any]:
    """A model as the API shows it (its artifacts by name)."""
    return {"id": m.id, "kind": m.kind, "name": m.name, "architecture": m.architecture,
            "trainable_parameters": m.trainable_parameters, "metrics": m.metrics,
            "normalization": m.normalization, "lineage": m.lineage, "hyperparameters": m.hyperparameters,
            "code_version": m.code_version, "artifacts": [a.name for a in m.artifacts], "job_id": m.job_id,
            "created_at": m.created_at}


def get_model(db: Session, model_id: int) -> TrainedModel:
    """A model with its artifacts loaded; ``NotFound`` when there is none."""
    m = db.scalar(select(TrainedModel).where(TrainedModel.id == model_id).options(selectinload(TrainedModel.artifacts)))
    if m is None:
        raise NotFound("model", model_id)
    return m


def list_models(db: Session, limit: int, offset: int, kind: str | None = None) -> dict[str, Any]:
    """Models, newest first, as a page of documents."""
    stmt = select(TrainedModel).options(selectinload(TrainedModel.artifacts)).order_by(TrainedModel.id.desc())
    if kind:
        stmt = stmt.where(TrainedModel.kind == kind)
    return page(db, stmt, limit, offset, lambda items: [model_document(m) for m in items])


def artifact_for_export(db: Session, model_id: int, name: str, user, *, ip: str = "") -> ModelArtifact:
    """The artifact a user downloads (its ``key`` in the store), the export audited and committed;
    ``NotFound`` for no such model or artifact."""
    a = db.scalar(select(ModelArtifact).where(ModelArtifact.model_id == model_id, ModelArtifact.name == name))
    if a is None:
        get_model(db, model_id)
        raise NotFound("artifact", name)
    record(db, user, "export", "model_artifact", f"{model_id}/{name}", {}, ip)
    db.commit()
    return a


def delete_model(db: Session, model_id: int, user, *, ip: str = "") -> None:
    """Delete a model and its artifacts: its creator or an admin may (``Forbidden`` otherwise). The
    rows go first (audited, committed), then the files."""
    m = get_model(db, model_id)
    if user.role != "admin" and m.created_by not in (None, user.id):
        raise Forbidden("only the model's creator or an admin may delete it")
    keys = [a.key for a in m.artifacts]
    record(db, user, "delete", "model", m.id, {"kind": m.kind}, ip)
    db.delete(m)
    db.commit()
    store = get_store()
    for k in keys:
        store.delete(k)


def list_benchmarks(db: Session, limit: int, offset: int) -> dict[str, Any]:
    return page(db, select(Benchmark).order_by(Benchmark.id), limit, offset)


def get_benchmark(db: Session, benchmark_id: int) -> Benchmark:
    b = db.get(Benchmark, benchmark_id)
    if b is None:
        raise NotFound("benchmark", benchmark_id)
    return b
