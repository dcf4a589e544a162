"""The verdict box of a trial's, a run's and a study's page: the page's numbers handed to the core's
judgement (``gse.gait._verdict``), with display names; the box is ``templates/_verdict.html``."""

from __future__ import annotations

from typing import Any

from frontend import data
from frontend.data import Run, controller_name


def _run_numbers(run: Run, self_id: int | None) -> dict[str, Any]:
    m = run.metrics or {}
    rmse = ((m.get("tracking") or {}).get("position_rmse_m") or {}).get("x")
    stance = m.get("stance_percent")
    return {"label": f"{run.prosthesis_name}, {controller_name(run.controller)}",
            "stance_percent": stance if isinstance(stance, (int, float)) else None,
            "grf_peak_n_per_kg": (m.get("grf") or {}).get("peak_n_per_kg"),
            "position_rmse_mm": None if rmse is None else 1000.0 * float(rmse),
            "self": run.trial is not None and run.trial.id == self_id}


def trial_verdict(trial, siblings: list[Run] | None = None, bypass: dict | None = None) -> dict[str, Any]:
    """A capture's (or benchmark trial's) verdict from its analysis; a bypass test's from its RMSDs against
    the paper's; a simulated run's from its summary, compared with ``siblings``: the newest runs replaying
    the same capture (this one among them or not)."""
    from gse.gait import bypass_verdict, capture_verdict, run_verdict

    if bypass and bypass.get("rmsd_deg"):
        v = bypass_verdict(bypass.get("rmsd_deg"), bypass.get("paper_rmsd_deg"))
        return {"subject": "this bypass test", **v.to_dict()}
    if trial.source != "simulated":
        v = capture_verdict(trial.analysis if isinstance(trial.analysis, dict) else None, data.QUANTITY_LABELS)
        return {"subject": "this capture" if trial.source == "capture" else "this trial", **v.to_dict()}
    meta = trial.meta or {}
    others = [_run_numbers(r, trial.id) for r in siblings or []]
    if others and not any(o["self"] for o in others):  # an older run of a cell that has a newer one
        rmse = (((meta.get("summary") or {}).get("tracking") or {}).get("position_rmse_m") or {}).get("x")
        others.append({"self": True, "label": "this run", "position_rmse_mm": None if rmse is None else 1000 * rmse})
    pros = trial.prosthesis
    v = run_verdict(meta.get("summary") or {}, stance_range=(meta.get("reference") or {}).get("stance_percent"),
                    hip_prosthesis=pros is None or pros.component == "hip",
                    unsuitable_capture=bool(meta.get("unsuitable_capture")), others=others)
    return {"subject": "this simulated run", **v.to_dict()}


def study_verdict(reductions: list[dict], paper: dict, runs: list[Run], params: dict | None = None) -> dict[str, Any]:
    from gse.gait import study_verdict as judge

    nums = [_run_numbers(r, None) for r in runs]
    rig = (params or {}).get("rig") or "realistic"  # the study kind's default
    return {"subject": "this study", **judge(reductions, paper, runs=nums, rig=rig).to_dict()}
