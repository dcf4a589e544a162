"""OSL-DNN jobs: train, evaluate, bypass, export. Models live in the registry (`models` rows)
with their artifacts in the store; a failed or cancelled job leaves no half-made model."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

from backend.services import job_data
from backend.services.streams import load_recording
from backend.services.trials import draft_trial
from workers.runner import JobCancelled, JobContext, JobFailed

OSL_STREAMS = ["ik", "joint_angles", "grf_right", "emg"]


def _recordings(ctx: JobContext, trials: list, lo: float, hi: float) -> list:
    out = []
    for i, t in enumerate(trials):
        ctx.check_cancel()
        ctx.progress(lo + (hi - lo) * i / max(1, len(trials)), f"reading trial {t.id}")
        rec = load_recording(ctx.store, t, names=OSL_STREAMS)
        rec.meta.setdefault("subject", t.subject.code)
        rec.meta.setdefault("subject_mass_kg", t.subject.mass_kg)
        rec.meta["trial_id"] = t.id
        out.append(rec)
    return out


def _store_files(ctx: JobContext, folder_key: str, names: dict[str, Path]) -> list[dict]:
    """Put a model's files in the store (tracked: removed unless the job succeeds); the artifact rows
    to write for them with the job's success."""
    rows = []
    for path in names.values():
        key = ctx.track(f"{folder_key}/{path.name}")
        obj = ctx.store.put_file(key, path)
        rows.append({"name": path.name, "sha256": obj.sha256, "size": obj.size, "key": key})
    return rows


def _load(ctx: JobContext, model_id: int, kind: str | None = None):
    from gse.osl import load_model

    with job_data.session() as db:
        m = job_data.model(db, model_id, artifacts=True)
        if m is None:
            raise JobFailed(f"model {model_id} does not exist")
        if kind is not None and m.kind != kind:
            raise JobFailed(f"model {model_id} is an {m.kind} model, not {kind}")
        keys = {a.name: a.key for a in m.artifacts}
        lineage = dict(m.lineage or {})
    folder = Path(tempfile.mkdtemp(prefix="gse-model-"))
    try:
        for name in ("weights.pt", "normalization.json", "model.json"):
            if name not in keys:
                raise JobFailed(f"model {model_id} lacks its {name} artifact")
            ctx.store.download_to(keys[name], folder / name)
        return load_model(folder), lineage
    finally:
        shutil.rmtree(folder, ignore_errors=True)


# --- train ---------------------------------------------------------------------------------------

def train(ctx: JobContext, p) -> dict:
    from gse.osl import Cancelled, EquilibriumModel, ImpedanceModel

    with job_data.session() as db:
        bench = job_data.benchmark(db, p.benchmark)
        if bench is None:
            raise JobFailed("no benchmark has been imported")
        trials = job_data.benchmark_trials(db, bench.id)
        if not trials:
            raise JobFailed(f"benchmark {bench.id} has no trials")
        codes = sorted({t.subject.code for t in trials})
        holdout = p.holdout_subjects if p.holdout_subjects is not None else (codes[-2:] if len(codes) >= 4 else [])
        unknown = sorted(set(holdout) - set(codes)) + sorted(set(p.subjects or []) - set(codes))
        if unknown:
            raise JobFailed(f"subjects {', '.join(unknown)} are not in benchmark {bench.id} ({', '.join(codes)})")
        train_codes = p.subjects or [c for c in codes if c not in holdout]
        keep = set(train_codes) | set(holdout)
        trials = [t for t in trials if t.subject.code in keep]
        bench_id, trial_ids = bench.id, [t.id for t in trials]
    recordings = _recordings(ctx, trials, 0.0, 0.1)  # after the session: no transaction held over file reads
    cls = EquilibriumModel if p.network == "equilibrium" else ImpedanceModel
    model = cls(epochs=p.epochs, batch_size=p.batch_size, learning_rate=p.learning_rate, max_windows=p.max_windows,
                early_stopping_patience=p.early_stopping_patience, seed=p.seed)
    ctx.log(f"training the {p.network} network on {', '.join(train_codes)}; held out: {', '.join(holdout) or 'none'}")

    def progress(epoch, n_epochs, train_loss, val_loss):
        ctx.progress(0.1 + 0.85 * epoch / n_epochs, f"epoch {epoch}/{n_epochs}: train {train_loss:.5f}, val {val_loss:.5f}")
        ctx.log(f"epoch {epoch}/{n_epochs} train_loss={train_loss:.6f} val_loss={val_loss:.6f}")

    try:
        model.fit(recordings, subjects=train_codes, holdout_subjects=holdout, progress=progress,
                  should_stop=ctx.should_stop)
    except Cancelled:
        raise JobCancelled("cancelled during training") from None
    record = model.describe()
    folder = Path(tempfile.mkdtemp(prefix="gse-train-"))
    try:
        paths = model.save(folder)
        normalization = json.loads(paths["normalization"].read_text())
        # the files under this job's own folder; the model's rows only with the job's success
        artifacts = _store_files(ctx, ctx.new_folder("model"), paths)
    finally:
        shutil.rmtree(folder, ignore_errors=True)

    def write(db) -> dict:
        m = job_data.add_model(db, artifacts, record["lineage"]["subjects"], kind=p.network, name=f"{p.network} on benchmark {bench_id}",
                         architecture={"network": record["architecture"], "inputs": record["inputs"],
                                       "outputs": record["outputs"], "window": 50},
                         trainable_parameters=record["trainable_parameters"],
                         metrics={"loss": record["loss"], "epochs_run": record["epochs_run"],
                                  "best_epoch": record["best_epoch"], "n_windows": record["n_windows"],
                                  "windows_per_s": record["windows_per_s"],
                                  "training_time_s": record["training_time_s"]},
                         normalization=normalization,
                         lineage={"benchmark": bench_id, "subjects": record["lineage"]["subjects"],
                                  "holdout_subjects": record["lineage"]["holdout_subjects"],
                                  "trials": trial_ids, "trial_names": record["lineage"]["trials"]},
                         hyperparameters=record["hyperparameters"], code_version=record["code_version"],
                         job_id=ctx.job_id, created_by=ctx.user_id)
        return {"model_id": m.id}

    ctx.on_success(write, "stored model {model_id}")
    return {"epochs_run": record["epochs_run"],
            "loss": {"train": record["loss"]["train"], "val": record["loss"]["val"],
                     **({"holdout": record["loss"]["holdout"]} if "holdout" in record["loss"] else {})},
            "trainable_parameters": record["trainable_parameters"], "windows_per_s": record["windows_per_s"]}


# --- evaluate --------------------------------------------------------------------------------------

def evaluate(ctx: JobContext, p) -> dict:
    from gse.osl import evaluate as evaluate_model

    model, lineage = _load(ctx, p.model)
    with job_data.session() as db:
        trials = job_data.benchmark_trials(db, lineage["benchmark"])
    recordings = _recordings(ctx, trials, 0.05, 0.4)
    ctx.progress(0.45, "predicting")
    result = evaluate_model(model, recordings).to_dict()
    ctx.check_cancel()
    key = ctx.track(f"{ctx.new_folder('evaluation')}/evaluation.json")
    body = json.dumps(result, allow_nan=False).encode()
    obj = ctx.store.put_bytes(key, body)

    def write(db) -> None:  # the model's new figures and their file, with the job's success
        replaced.extend(job_data.replace_evaluation(
            db, p.model, ctx.job_id, {"pearson": result["pearson"], "paper_pearson": result["paper_pearson"]},
            {"sha256": obj.sha256, "size": obj.size, "key": key}))

    replaced: list[str] = []
    ctx.on_success(write, after=lambda _r: [ctx.store.delete(k) for k in replaced if k != key])
    return {"model_id": p.model, "pearson": result["pearson"], "paper_pearson": result["paper_pearson"],
            "subjects": result.get("subjects")}


# --- bypass ------------------------------------------------------------------------------------------

def bypass(ctx: JobContext, p) -> dict:
    from gse.osl import Cancelled
    from gse.osl import bypass as run_bypass

    eq, eq_lineage = _load(ctx, p.model_equilibrium, "equilibrium")
    imp, _ = _load(ctx, p.model_impedance, "impedance")
    with job_data.session() as db:
        if p.trial is not None:
            trial = job_data.trial(db, p.trial, streams=True, subject=True)
        else:
            trials = job_data.benchmark_trials(db, eq_lineage["benchmark"])
            held = set(eq_lineage.get("holdout_subjects") or [])
            pool = [t for t in trials if t.subject.code in held] or trials
            if not pool:
                raise JobFailed("the models' benchmark has no trials to follow")
            trial = min(pool, key=lambda t: (abs((t.speed_mps or 1.0) - 1.0), t.id))
        trial_id, subject_id, speed = trial.id, trial.subject_id, trial.speed_mps
    (rec,) = _recordings(ctx, [trial], 0.1, 0.15)
    ctx.log(f"bypass test on trial {trial_id}, {p.step} steps")

    def progress(done_s, total_s):
        ctx.progress(0.15 + 0.75 * done_s / max(total_s, 1e-9), f"{done_s:.1f} of {total_s:.1f} s simulated")

    try:
        result = run_bypass(eq, imp, rec, step=p.step, duration_s=p.duration_s, seed=p.seed, progress=progress,
                            should_stop=ctx.should_stop)
    except Cancelled:
        raise JobCancelled("cancelled during the bypass simulation") from None
    doc = result.to_dict()
    with job_data.session() as db:
        subject = job_data.subject(db, subject_id)
        leg = job_data.prosthesis_by_slug(db, "osl-knee-ankle")
    draft = draft_trial(ctx.store, subject_id=subject.id, recording=result.recording, source="simulated",
                        speed_mps=speed, prosthesis=leg, controller="impedance", user_id=ctx.user_id,
                        produced_by_job_id=ctx.job_id, track=ctx.track, prefix=ctx.new_folder("trial"),
                        notes=f"OSL bypass ({p.step} steps) following benchmark trial {trial_id}",
                        extra_meta={"benchmark_trial_id": trial_id, "step": p.step,
                                    "models": [p.model_equilibrium, p.model_impedance], "rmsd_deg": doc["rmsd_deg"]})
    ctx.on_success(lambda db: {"trial_id": draft.insert(db).id}, "stored simulated trial {trial_id}")
    return {"benchmark_trial_id": trial_id, **doc}


# --- export ------------------------------------------------------------------------------------------

def export(ctx: JobContext, p) -> dict[str, Any]:
    from gse.osl import export as export_model

    model, _ = _load(ctx, p.model)
    folder = Path(tempfile.mkdtemp(prefix="gse-export-"))
    try:
        paths = export_model(model, folder)
        ctx.progress(0.8, "storing artifacts")
        with job_data.session() as db:
            names = job_data.artifact_names(db, p.model)
        fresh = {k: v for k, v in paths.items() if v.name not in names}
        artifacts = _store_files(ctx, ctx.new_folder("export"), fresh)
    finally:
        shutil.rmtree(folder, ignore_errors=True)

    # the new files' rows with the job's success; a name made meanwhile is kept
    ctx.on_success(lambda db: job_data.add_artifacts(db, p.model, artifacts))
    base = f"/api/v1/models/{p.model}/artifacts"
    return {"model_id": p.model, "artifacts": {k: f"{base}/{v.name}" for k, v in paths.items()}}
