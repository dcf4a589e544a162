"""A trained OSL-DNN model's page: metrics, loss curves, Pearson correlations beside the paper's,
gait-cycle bands of benchmark against network, and the artifacts to download."""

from __future__ import annotations

from typing import Any

from backend.services import dashboard
from frontend.figures import loss_figure, model_cycles_figure

PAPER_PEARSON = {"k_knee": 0.89, "k_ankle": 0.91, "b_knee": 0.78, "b_ankle": 0.63,
                 "theta_eq_knee": 0.98, "theta_eq_ankle": 0.89}
OUTPUT_LABELS = {"k_knee": "knee stiffness k", "k_ankle": "ankle stiffness k", "b_knee": "knee damping b",
                 "b_ankle": "ankle damping b", "theta_eq_knee": "knee equilibrium angle θeq",
                 "theta_eq_ankle": "ankle equilibrium angle θeq"}
ARTIFACT_LABELS = {"weights.pt": "PyTorch weights", "model.onnx": "ONNX model", "model.torchscript.pt": "TorchScript model",
                   "normalization.json": "normalisation (maps network units to physical units)"}


def model_view(db, m, doc: dict) -> dict[str, Any]:
    metrics = doc.get("metrics") or {}
    train_job = dashboard.job_row(db, m.job_id)
    loss = metrics.get("loss") or ((train_job.result or {}).get("loss") if train_job else None) or {}
    evaluation = dashboard.latest_evaluation(db, m)
    pearson = (evaluation or {}).get("pearson") or metrics.get("pearson") or {}
    outputs = []
    for group in pearson.values():
        for name in group:
            if name not in outputs:
                outputs.append(name)
    if not outputs:
        outputs = [k for k in PAPER_PEARSON if (m.kind == "impedance") == (not k.startswith("theta"))]
    table = [{"output": o, "label": OUTPUT_LABELS.get(o, o), "paper": PAPER_PEARSON.get(o),
              "train": (pearson.get("train") or {}).get(o), "holdout": (pearson.get("holdout") or {}).get(o)}
             for o in outputs]
    figures = []
    if loss.get("train") or loss.get("val"):
        figures.append(loss_figure("loss", loss, "Per-epoch mean squared error on the training and validation "
                                                 "windows (the paper's 7:3 split)."))
    cycles = (evaluation or {}).get("cycles") or metrics.get("cycles") or {}
    for group, by_output in cycles.items():
        if by_output:
            figures.append(model_cycles_figure(f"cycles-{group}", group, by_output,
                                               "Median over gait cycles with the 25–75 % band (paper Fig. 5)."))
    scalar_metrics = {k: v for k, v in metrics.items() if isinstance(v, (int, float, str)) and not isinstance(v, bool)}
    return {"figures": figures, "pearson_table": table, "evaluation": evaluation, "scalar_metrics": scalar_metrics,
            "train_job": train_job, "artifact_labels": ARTIFACT_LABELS, "rig_runs": dashboard.rig_runs(db, m)}


def paper_comparison(db, models: list) -> list[dict[str, Any]]:
    """The six outputs of the paper's two networks: the newest evaluated model of each kind beside the
    paper's Pearson correlations (the models page's summary)."""
    rows = []
    for kind in ("impedance", "equilibrium"):
        found = None
        for m in models:  # newest first
            if m.kind != kind:
                continue
            ev = dashboard.latest_evaluation(db, m)
            if ev and ev.get("pearson"):
                found = (m, ev)
                break
        outputs = [k for k in PAPER_PEARSON if (kind == "equilibrium") == k.startswith("theta")]
        for o in outputs:
            pearson = (found[1]["pearson"] if found else {}) or {}
            rows.append({"output": o, "label": OUTPUT_LABELS.get(o, o), "paper": PAPER_PEARSON[o], "kind": kind,
                         "model_id": found[0].id if found else None,
                         "train": (pearson.get("train") or {}).get(o), "holdout": (pearson.get("holdout") or {}).get(o)})
    return rows
