"""import: a Camargo benchmark tree becomes a benchmark with its subjects and trials (originals
kept), or the demo content is generated (HD, H1, H2 captures and a small synthetic benchmark).

All-or-nothing: rows are committed in one transaction at the end; artifacts written by a failed
or cancelled import are removed.
"""

from __future__ import annotations

import hashlib
import shutil
import tempfile
from pathlib import Path
from typing import Any

from backend.services import job_data
from backend.services.trials import StagedFile, draft_trial
from backend.settings import get_settings
from workers.runner import JobContext, JobFailed


def _staged(path: Path, name: str) -> StagedFile:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            digest.update(chunk)
    return StagedFile(name=name, path=path, sha256=digest.hexdigest(), size=path.stat().st_size,
                      content_type="application/octet-stream")


def camargo_drafts(ctx: JobContext, root: Path, fraction: tuple[float, float]):
    """Read every trial of a benchmark tree and store its artifacts (no database writes yet)."""
    from gse.io import scan_camargo_tree

    index = scan_camargo_tree(root)
    lo, hi = fraction
    drafts = []
    for i, t in enumerate(index.trials):
        ctx.check_cancel()
        ctx.progress(lo + (hi - lo) * i / max(1, len(index.trials)), f"reading {t.subject} {t.trial}")
        rec = index.read(t)
        files = [_staged(path, f"{sensor}-{path.name}") for sensor, path in sorted(t.files.items())]
        drafts.append((t, draft_trial(ctx.store, subject_id=None, recording=rec, source="benchmark",
                                      files=files, speed_mps=t.speed_mps, user_id=ctx.user_id,
                                      produced_by_job_id=ctx.job_id, track=ctx.track, prefix=ctx.new_folder("trial"),
                                      extra_meta={"benchmark_trial": t.trial, "date": t.date})))
    return index, drafts


def insert_camargo(db, index, drafts, name: str, root: Path, job_id: int) -> tuple[int, list[int]]:
    bench = job_data.add_benchmark(db, name=name, kind="camargo", source_path=str(root),
                                   summary={"subjects": sorted(index.subjects), "trials": len(index.trials),
                                            "speeds_mps": sorted({t.speed_mps for t in index.trials}),
                                            "job_id": job_id})
    subjects = {code: job_data.subject_for_benchmark(db, code, info.weight_kg, info.height_m, f"from benchmark {name}")
                for code, info in index.subjects.items()}
    ids = []
    for t, draft in drafts:
        draft.fields.update(subject_id=subjects[t.subject].id, benchmark_id=bench.id)
        ids.append(draft.insert(db).id)
    return bench.id, ids


def import_camargo(ctx: JobContext, root: Path, name: str, analyze: bool) -> dict[str, Any]:
    index, drafts = camargo_drafts(ctx, root, (0.0, 0.95))
    ctx.progress(0.96, "recording the trials")

    def write(db) -> dict:  # with the job's success, in its transaction: everything or nothing
        bench_id, trial_ids = insert_camargo(db, index, drafts, name, root, ctx.job_id)
        return {"benchmark": bench_id, "trial_ids": trial_ids}

    ctx.on_success(write, "stored benchmark {benchmark}",
                   after=(lambda r: _queue_analyses(r["trial_ids"], ctx.user_id)) if analyze else None)
    return {"subjects": sorted(index.subjects), "trials": len(drafts)}


def import_demo(ctx: JobContext, seed: int) -> dict[str, Any]:
    from gse.io import read
    from gse.synth import write_benchmark, write_demo_captures

    work = Path(tempfile.mkdtemp(prefix="gse-demo-", dir=get_settings().data_dir))
    try:
        ctx.progress(0.02, "generating HD, H1, H2 captures")
        captures = write_demo_captures(work / "captures", seed=seed)
        ctx.check_cancel()
        ctx.progress(0.1, "generating the demo benchmark")
        write_benchmark(work / "benchmark", seed=seed)
        with job_data.session() as db:
            demo_subjects = job_data.subjects_by_codes(db, {c["subject"] for c in captures})
        missing = {c["subject"] for c in captures} - set(demo_subjects)
        if missing:
            raise JobFailed(f"demo subjects {', '.join(sorted(missing))} are missing: run `gse db seed` first")
        capture_drafts = []
        for i, c in enumerate(captures):
            ctx.check_cancel()
            ctx.progress(0.2 + 0.2 * i / len(captures), f"storing {Path(c['path']).name}")
            path = Path(c["path"])
            capture_drafts.append(draft_trial(
                ctx.store, subject_id=demo_subjects[c["subject"]].id, recording=read(path), source="capture",
                files=[_staged(path, path.name)], speed_mps=c["speed_mps"], user_id=ctx.user_id,
                produced_by_job_id=ctx.job_id, track=ctx.track, prefix=ctx.new_folder("trial"),
                notes="synthetic demo capture (gse.synth)",
                extra_meta={"synthetic": True, "seed": seed}))
        index, bench_drafts = camargo_drafts(ctx, work / "benchmark", (0.4, 0.95))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    ctx.progress(0.96, "recording the trials")

    def write(db) -> dict:  # with the job's success, in its transaction: everything or nothing
        capture_ids = [d.insert(db).id for d in capture_drafts]
        bench_id, trial_ids = insert_camargo(db, index, bench_drafts, "demo benchmark (synthetic)",
                                             work / "benchmark", ctx.job_id)
        return {"benchmark": bench_id, "trial_ids": trial_ids, "captures": capture_ids}

    ctx.on_success(write, "stored benchmark {benchmark} and {trials} demo captures".replace(
        "{trials}", str(len(capture_drafts))), after=lambda r: _queue_analyses(r["captures"], ctx.user_id))
    return {"subjects": sorted(index.subjects), "trials": len(bench_drafts)}


def _queue_analyses(trial_ids: list[int], user_id: int | None) -> None:
    from backend.services.jobs import create_job
    from workers.runner import enqueue

    for tid in trial_ids:
        with job_data.session() as db:
            job = create_job(db, "analyze", {"trial": tid}, user_id=user_id)
            job_data.set_analysis_job(db, tid, job.id)
            job_id = job.id
        enqueue(job_id)


def run(ctx: JobContext, p) -> dict:
    if p.kind == "demo":
        return import_demo(ctx, p.seed)
    root = Path(p.path).expanduser()
    return import_camargo(ctx, root, p.name or root.name, p.analyze)
