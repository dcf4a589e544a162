"""The study's Fig. 8/9/10 evaluations (gse.sim.study_evaluation) from its runs' results and stored
streams; called by the study kind once its runs are collected."""

from __future__ import annotations

from typing import Any

from backend.services import job_data
from backend.services.streams import load_recording

STREAMS = ["joint_angles", "joint_velocities", "grf_left", "grf_right"]


def evaluate_study(ctx, results: list[dict[str, Any]]) -> dict[str, Any]:
    from gse.errors import GSEError
    from gse.sim import stride_curves, study_evaluation

    curves = []
    for res in results:
        c = None
        stride = res.get("per_stride") or {}
        window = res.get("evaluation_window_s")
        if res.get("trial_id") and stride.get("start_s") and window:
            with job_data.session() as db:
                trial = job_data.trial(db, res["trial_id"], streams=True)
            if trial is not None:
                names = [s.name for s in trial.streams if s.name in STREAMS]
                side = (trial.meta or {}).get("prosthetic_side") or "left"
                rec = load_recording(ctx.store, trial, names=names)
                try:
                    c = stride_curves(rec, stride["start_s"], window[1], side=side)
                except (GSEError, ValueError, KeyError, IndexError) as exc:
                    ctx.log(f"no stride curves for trial {res['trial_id']}: {exc}")
        curves.append(c)
    stance = next(((r.get("reference") or {}).get("stance_percent") for r in results
                   if (r.get("reference") or {}).get("stance_percent")), None)
    if stance is None:
        from gse.gait import spatiotemporal_ranges

        speeds = sorted({float(r["speed_mps"]) for r in results})
        stance = spatiotemporal_ranges(speeds[len(speeds) // 2] if speeds else None)["stance_percent"]
    return study_evaluation(results, curves, reference_stance=stance)
