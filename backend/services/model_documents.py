"""A trained model as the API and the dashboard show it."""

from __future__ import annotations

from backend.db.models import TrainedModel


def model_document(m: TrainedModel) -> dict:
    return {"id": m.id, "kind": m.kind, "name": m.name, "architecture": m.architecture,
            "trainable_parameters": m.trainable_parameters, "metrics": m.metrics,
            "normalization": m.normalization, "lineage": m.lineage, "hyperparameters": m.hyperparameters,
            "code_version": m.code_version, "artifacts": [a.name for a in m.artifacts], "job_id": m.job_id,
            "created_at": m.created_at}
