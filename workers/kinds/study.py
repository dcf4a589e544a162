"""study: the paper's grid (prostheses × speeds × controllers) as child `simulate` jobs, then its
tables: tracking-error reductions (Figs. 6–7), interface force/torque (Table IV), SI (Fig. 10).

With ``ablation`` it adds, per prosthesis and speed, one `simulate_batch` child running the ANN with
each of its parts alone and in pairs (the error reductions they give: ``ablation``); with
``sensitivity`` it reruns the grid with the uncertain rig parameters drawn within their ranges, as
`simulate_batch` children of ``batch_size`` runs each (compact metrics, no trials), and ranks the
prostheses per measure with the fraction of draws that keep the order (``ranking``)."""

from __future__ import annotations

import itertools

from backend.services import job_data
from backend.services.streams import load_recording
from workers.runner import JobContext, succeeded_children

ALL_PARTS = ["network", "observer", "force_feedforward"]


def leg_for_study(ctx: JobContext, subject_code: str, duration_s: float) -> float | None:
    """One leg for every run: sized from the subject's capture nearest 1.0 m/s."""
    from gse.sim import PelvicTrajectory, default_leg_length_m

    with job_data.session() as db:
        capture = job_data.pick_capture(db, job_data.subject_by_code(db, subject_code), 1.0, None)
    recording = load_recording(ctx.store, capture, names=["pelvis_position", "pelvis_orientation",
                                                          "grf_left", "grf_right"])
    return default_leg_length_m(PelvicTrajectory.from_recording(recording), duration_s)


def _full_parts(parts) -> bool:
    return parts is None or sorted(parts) == sorted(ALL_PARTS)


def ablation_variants(p) -> list[dict]:
    """The ANN with each part alone and each pair (plus what the grid lacks to compare against)."""
    vs = [{"controller": "ann", "ann_parts": list(c)} for n in (1, 2) for c in itertools.combinations(ALL_PARTS, n)]
    if "position" not in p.controllers:
        vs.append({"controller": "position"})
    if "ann" not in p.controllers or not _full_parts(p.ann_parts):
        vs.append({"controller": "ann", "ann_parts": list(ALL_PARTS)})
    return vs


def _cell(p, slug, speed, leg, variants):
    return {"subject": p.subject, "prosthesis": slug, "speed_mps": speed, "duration_s": p.duration_s,
            "seed": p.seed, "rig": p.rig, "variants": variants,
            **({"leg_length_m": round(leg, 4)} if leg is not None else {})}


def child_specs(ctx: JobContext, p) -> list[tuple[str, dict]]:
    """The study's child jobs in submission order (deterministic for the parameters: the draws are seeded)."""
    from gse.sim import draw_rig_overrides

    leg = p.leg_length_m or leg_for_study(ctx, p.subject, p.duration_s)
    if leg is not None:
        ctx.log(f"one leg for every run: {leg:.3f} m from sensor face to sole")
    specs: list[tuple[str, dict]] = []
    # the arms: each prosthesis, then the OSL knee–ankle driven by each pair of trained models
    arms = [(slug, {}) for slug in p.prostheses] + [
        ("osl-knee-ankle", {"model_equilibrium": m.equilibrium, "model_impedance": m.impedance})
        for m in p.osl_models]
    grid = [(slug, models, speed, controller) for (slug, models), speed, controller
            in itertools.product(arms, p.speeds_mps, p.controllers)]
    for slug, models, speed, controller in grid:
        extra = {"ann_parts": list(p.ann_parts)} if controller == "ann" and p.ann_parts is not None else {}
        specs.append(("simulate", {"subject": p.subject, "prosthesis": slug, "speed_mps": speed,
                                   "controller": controller, "duration_s": p.duration_s, "seed": p.seed,
                                   "rig": p.rig, "allow_unsuitable": p.allow_unsuitable,
                                   **({"reference": p.reference} if p.reference else {}),
                                   **({"leg_length_m": round(leg, 4)} if leg is not None else {}), **models, **extra}))
    ctx.log(f"{len(grid)} simulate jobs" + (f" ({len(p.osl_models)} OSL arms driven by trained models)"
                                            if p.osl_models else ""))
    if p.ablation:
        vs = ablation_variants(p)
        for slug, speed in itertools.product(p.prostheses, p.speeds_mps):
            specs.append(("simulate_batch", _cell(p, slug, speed, leg, vs)))
        ctx.log(f"ablation: {len(vs)} runs per prosthesis and speed in {len(p.prostheses) * len(p.speeds_mps)} jobs")
    if p.sensitivity is not None:
        s = p.sensitivity
        seed = p.seed if s.seed is None else s.seed
        draws = draw_rig_overrides(s.samples, seed=seed, method=s.method, rig=p.rig)
        n_jobs = 0
        for slug, speed in itertools.product(p.prostheses, p.speeds_mps):
            variants = [{"controller": c, "rig_overrides": d, "draw": i,
                         **({"ann_parts": list(p.ann_parts)} if c == "ann" and p.ann_parts is not None else {})}
                        for i, d in enumerate(draws) for c in p.controllers]
            for k in range(0, len(variants), s.batch_size):
                specs.append(("simulate_batch", _cell(p, slug, speed, leg, variants[k:k + s.batch_size])))
                n_jobs += 1
        ctx.log(f"sensitivity: {s.samples} draws ({s.method}, seed {seed}) × {len(grid)} runs in {n_jobs} jobs "
                f"of ≤ {s.batch_size} runs")
    return specs


def cell_key(i: int, kind: str, params: dict) -> str:
    """A child's key: its place in the grid and what it runs (the grid is deterministic for the
    study's parameters), so a re-run of the submit phase finds the cells already made."""
    import hashlib
    import json

    digest = hashlib.sha256(json.dumps([kind, params], sort_keys=True).encode()).hexdigest()[:20]
    return f"{i:05d}-{digest}"


def expected_cost(kind: str, params: dict) -> float:
    """A child's relative run time, for the submission order only: a batch of runs costs its runs,
    the ANN more than position control (the network and observer every step), an arm driven by
    trained models more again."""
    if kind == "simulate_batch":
        return float(len(params.get("variants") or [])) or 1.0
    cost = 1.2 if params.get("controller") == "ann" else 1.0
    return cost * (1.5 if params.get("model_equilibrium") else 1.0)


def submit(ctx: JobContext, p) -> None:
    """Submit the study's children, each keyed by its cell: cells an earlier (or a concurrent, stale)
    attempt of this job made are not made again. The longest are sent first (so that with several
    worker processes none is left running the last long one alone); each keeps its grid index in its
    key, and the collect phase reads them in grid order (``job_engine.child_order``)."""
    specs = child_specs(ctx, p)
    made = 0
    order = sorted(range(len(specs)), key=lambda i: -expected_cost(*specs[i]))  # stable: grid order among equals
    for i in order:
        kind, params = specs[i]
        ctx.check_cancel()
        if ctx.submit_child(kind, params, key=cell_key(i, kind, params)) is not None:
            made += 1
    if made < len(specs):
        ctx.log(f"{len(specs) - made} of {len(specs)} child jobs were submitted by an earlier attempt")
    ctx.log(f"submitted {made} child jobs")


def run(ctx: JobContext, p) -> dict:
    if ctx.phase != "collect":
        submit(ctx, p)
        ctx.wait_for_children()

    from gse.sim import study_tables
    from gse.sim._study import ablation_table, compact_metrics, ranking_table
    from gse.sim._uncertainty import uncertainty_document

    kids = succeeded_children(ctx.job_id, lambda k: f"run {k['id']} ({k['params'].get('prosthesis')}"
                                                    + (f" with models {k['params']['model_equilibrium']} and "
                                                       f"{k['params']['model_impedance']}"
                                                       if k["params"].get("model_equilibrium") else "") + ", "
                                                    f"{k['params'].get('speed_mps')} m/s, "
                                                    f"{k['params'].get('controller', 'batch')})")
    ctx.progress(0.95, "tabulating")
    grid_kids = [k for k in kids if k["kind"] == "simulate"]
    batches = [k for k in kids if k["kind"] == "simulate_batch"]
    metrics = [k["result"] for k in grid_kids]
    tables = study_tables(metrics)
    runs = [{"prosthesis": k["params"]["prosthesis"], "speed_mps": k["params"]["speed_mps"],
             "controller": k["params"]["controller"], "job_id": k["id"], "trial_id": k["result"]["trial_id"],
             **({"models": k["result"]["models"]} if k["result"].get("models") else {})}
            for k in grid_kids]
    from workers.study_evaluation import evaluate_study  # Figs. 8–10 with paired statistics (issue 13)

    # Figs. 8–10 read the prosthetic hip; knee, foot and knee–ankle arms are compared in the leg table
    evaluation = evaluate_study(ctx, [m for m in metrics if m.get("leg_layout") in (None, "hip")])
    out = {"subject": p.subject, "rig": p.rig, "runs": runs, **tables, **evaluation,
           "paper": {"position_reduction_percent_1mps": {"x": 45.2, "y": 37.1, "z": 39.3},
                     "velocity_reduction_percent_1mps": {"x": 38.9, "y": 27.6, "z": 40.5},
                     "position_reduction_percent_mean": {"0.5": 34.9, "1.2": 41.6},
                     "velocity_reduction_percent_mean": {"0.5": 29.3, "1.2": 38.2}}}
    if tables.get("leg_table"):
        from gse.osl.conversion import PAPER_BYPASS_RMSD_DEG as PAPER_RMSD_DEG

        # the OSL-DNN paper's bypass test (its Table II, per subject AB1–AB3), beside the rig's figures
        out["paper"]["osl_bypass_rmsd_deg"] = {j: list(v) for j, v in PAPER_RMSD_DEG.items()}
    nominal = [{"prosthesis": k["params"]["prosthesis"], "speed_mps": float(k["params"]["speed_mps"]),
                "controller": k["params"]["controller"], "ann_parts": k["result"].get("ann_parts"),
                **compact_metrics(k["result"])} for k in grid_kids]
    batch_runs = [{"prosthesis": b["result"]["prosthesis"], "speed_mps": float(b["result"]["speed_mps"]), **r}
                  for b in batches for r in b["result"]["runs"]]
    if p.ablation:
        key = lambda r: (r["prosthesis"], r["speed_mps"])  # noqa: E731
        abl = [r for r in batch_runs if r.get("draw") is None]
        base = {key(r): r for r in nominal + abl if r["controller"] == "position" and "error" not in r}
        full = {key(r): r for r in nominal + abl if r["controller"] == "ann" and _full_parts(r.get("ann_parts"))
                and "error" not in r}
        parts = [r for r in abl if r["controller"] == "ann" and not _full_parts(r.get("ann_parts"))]
        out["ablation"] = ablation_table(base, full, parts)
        out["ablation_failed"] = [{k: r[k] for k in ("prosthesis", "speed_mps", "ann_parts", "error")}
                                  for r in abl if "error" in r]
    if p.sensitivity is not None:
        s = p.sensitivity
        draws = [r for r in batch_runs if r.get("draw") is not None]
        controller = "ann" if "ann" in p.controllers else p.controllers[0]
        out["ranking"] = ranking_table(nominal, draws, controller)
        failed = sorted({r["draw"] for r in draws if "error" in r})
        out["sensitivity"] = {"samples": s.samples, "method": s.method, "seed": p.seed if s.seed is None else s.seed,
                              "batch_size": s.batch_size, "runs": len(draws), "jobs": sum(
                                  1 for b in batches if any(r.get("draw") is not None for r in b["result"]["runs"])),
                              "failed_draws": failed[:100], "failed_runs": sum(1 for r in draws if "error" in r),
                              "first_error": next((r["error"] for r in draws if "error" in r), None),
                              "parameters": uncertainty_document(p.rig), "controller": controller}
    return out
