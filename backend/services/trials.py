"""Creating trials from uploaded files and describing them.

An upload is validated completely before anything is stored: each part is copied to a
temporary folder (hashed, size-limited), read with the core's readers, and only then does the
trial row appear together with its files and streams in one transaction. Any failure removes
what was written: no row, no file.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import shutil
import tempfile
import unicodedata
import uuid
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from sqlalchemy import inspect as sa_inspect
from sqlalchemy import select
from sqlalchemy.orm import Session, selectinload

from backend.db.models import Job, Prosthesis, Subject, Trial, TrialFile, TrialStream
from backend.services.common import page
from backend.services.errors import (
    Conflict,
    Forbidden,
    Invalid,
    NotFound,
    StorageFull,
    TooLarge,
    Unavailable,
    UnsupportedFormat,
)
from backend.services.streams import (
    cycles_key,
    export_stream,
    recording_meta,
    store_streams,
    stream_from_parquet,
)
from backend.services.users import record
from backend.settings import get_settings
from backend.storage import CHUNK, ArtifactStore, StorageError, get_store
from gse.errors import GaitDataError, UnsupportedFormatError
from gse.recording import Recording

_NAME_OK = re.compile(r"[^A-Za-z0-9._-]+")


def safe_filename(name: str | None) -> str:
    """A file name stripped of folders and odd characters (``../../etc/passwd`` → ``passwd``)."""
    name = unicodedata.normalize("NFKC", name or "")
    name = name.replace("\\", "/").split("/")[-1]
    name = _NAME_OK.sub("_", name).strip("._")
    if not name:
        raise Invalid("an uploaded file has no usable name", fields=[(("file",), "empty name")])
    return name[:200]


@dataclass
class StagedFile:
    name: str
    path: Path
    sha256: str
    size: int
    content_type: str


def stage_uploads(parts: Iterable[tuple[str | None, BinaryIO, str | None]], folder: Path, limit: int) -> list[StagedFile]:
    """Copy uploaded parts into ``folder`` (hash + size limit), refusing duplicate names."""
    staged: list[StagedFile] = []
    total = 0
    for raw_name, src, ctype in parts:
        name = safe_filename(raw_name)
        if any(s.name == name for s in staged):
            raise Invalid(f"two uploaded files are both named {name}", fields=[(("file",), f"duplicate file name {name}")])
        dest = folder / name
        digest = hashlib.sha256()
        size = 0
        with open(dest, "wb") as out:
            for chunk in iter(lambda: src.read(CHUNK), b""):
                size += len(chunk)
                total += len(chunk)
                if total > limit:
                    raise TooLarge(f"the upload is larger than the limit of {limit // (1024 * 1024)} MiB")
                digest.update(chunk)
                out.write(chunk)
        if size == 0:
            raise Invalid(f"{name}: the file is empty", fields=[(("file",), "empty file")])
        staged.append(StagedFile(name, dest, digest.hexdigest(), size, ctype or "application/octet-stream"))
    if not staged:
        raise Invalid("no file was uploaded: send one or more 'file' parts", fields=[(("file",), "field required")])
    return staged


def read_staged(staged: list[StagedFile]) -> Recording:
    from backend.services.reading import read_isolated

    try:
        return read_isolated([s.path for s in staged])
    except UnsupportedFormatError as exc:
        raise UnsupportedFormat(str(exc)) from None
    except GaitDataError as exc:
        raise Invalid(str(exc), fields=[(("file",), str(exc))]) from None


def resolve_prosthesis(db: Session, slug: str | None, field: str = "prosthesis") -> Prosthesis | None:
    if not slug:
        return None
    p = db.scalar(select(Prosthesis).where(Prosthesis.slug == slug))
    if p is None:
        raise Invalid(f"{field}: unknown prosthesis {slug!r}", fields=[((field,), "unknown slug")])
    return p


@dataclass
class TrialDraft:
    """A trial whose artifacts are already in the store and whose rows are not yet in the database.

    Writing artifacts first keeps database transactions short (SQLite has one writer at a time);
    ``insert`` then adds the rows in the caller's transaction, ``discard`` removes the artifacts.
    """

    prefix: str
    fields: dict[str, Any]
    files: list[dict[str, Any]]
    streams: list[dict[str, Any]]

    def insert(self, db: Session) -> Trial:
        trial = Trial(store_prefix=self.prefix, **self.fields)
        db.add(trial)
        db.flush()
        for f in self.files:
            db.add(TrialFile(trial_id=trial.id, **f))
        for st in self.streams:
            db.add(TrialStream(trial_id=trial.id, **st))
        db.flush()
        return trial

    def discard(self, store: ArtifactStore) -> None:
        store.delete_prefix(self.prefix)


def file_speed(value: Any) -> float | None:
    """A walking speed read from a file's metadata, checked like the upload form's (0 < v ≤ 5 m/s):
    a value the form would refuse is refused from a file too, naming it."""
    if value is None:
        return None
    bad = isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
        or not 0 < value <= 5
    if bad:
        shown = repr(value)[:60]
        raise Invalid(f"speed_mps: the file's metadata gives the walking speed as {shown}; it must be a number "
                      "of m/s above 0 and at most 5 (give speed_mps in the form to override it)",
                      fields=[(("file", "meta", "speed_mps"), "must be a number in (0, 5] m/s")])
    return float(value)


def draft_trial(store: ArtifactStore, *, subject_id: int | None, recording: Recording, source: str,
                files: list[StagedFile] = (), speed_mps: float | None = None, prosthesis: Prosthesis | None = None,
                controller: str | None = None, notes: str = "", user_id: int | None = None,
                benchmark_id: int | None = None, produced_by_job_id: int | None = None,
                extra_meta: dict[str, Any] | None = None, track=None, prefix: str | None = None) -> TrialDraft:
    """Store a trial's original files and streams; on any failure nothing remains.

    ``track(key)`` (optional) is told every artifact key before it is written, so a job can
    remove them if it fails later. ``subject_id`` may be None when the subject row is created in
    the same transaction as the trial (set ``fields["subject_id"]`` before ``insert``). ``prefix``
    (optional) is the store folder to use; a job gives its attempt's own (see ``JobContext.new_folder``).
    """
    if speed_mps is None:
        speed_mps = file_speed(recording.meta.get("speed_mps"))
    meta = recording_meta(recording)
    if extra_meta:
        meta.update(extra_meta)
    prefix = prefix or f"trials/{uuid.uuid4().hex}"
    fields = dict(subject_id=subject_id, prosthesis_id=prosthesis.id if prosthesis else None, source=source,
                  speed_mps=speed_mps, controller=controller, notes=notes, meta=meta, created_by=user_id,
                  benchmark_id=benchmark_id, produced_by_job_id=produced_by_job_id)
    if track is not None:
        track(prefix)
    try:
        file_rows = []
        for f in files:
            key = f"{prefix}/files/{f.name}"
            stored = store.put_file(key, f.path)
            if stored.sha256 != f.sha256:
                raise StorageError(f"{f.name}: the stored copy does not match the upload's SHA-256")
            file_rows.append({"name": f.name, "sha256": f.sha256, "size": f.size, "content_type": f.content_type,
                              "key": key})
        stream_rows = store_streams(store, prefix, recording)
    except StorageError as exc:
        store.delete_prefix(prefix)
        raise (StorageFull if exc.no_space else Unavailable)(f"the artifact store failed: {exc}") from exc
    except BaseException:
        store.delete_prefix(prefix)
        raise
    return TrialDraft(prefix, fields, file_rows, stream_rows)


def create_trial(db: Session, store: ArtifactStore, **kw) -> Trial:
    """``draft_trial`` then ``insert``: artifacts first, then the rows (the caller commits)."""
    draft = draft_trial(store, **kw)
    try:
        return draft.insert(db)
    except BaseException:
        draft.discard(store)
        raise


def upload_trial(db: Session, store: ArtifactStore, *, subject_id: int, parts, speed_mps: float | None,
                 prosthesis_slug: str | None, notes: str, user_id: int | None, limit: int) -> Trial:
    subject = db.get(Subject, subject_id)
    if subject is None:
        raise Invalid(f"subject_id: subject {subject_id} does not exist", fields=[(("subject_id",), "unknown subject")])
    prosthesis = resolve_prosthesis(db, prosthesis_slug)
    tmp = Path(tempfile.mkdtemp(prefix="gse-upload-"))
    try:
        staged = stage_uploads(parts, tmp, limit)
        recording = read_staged(staged)
        trial = create_trial(db, store, subject_id=subject.id, recording=recording, source="capture", files=staged,
                             speed_mps=speed_mps, prosthesis=prosthesis, notes=notes, user_id=user_id)
        return trial
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def delete_trial_artifacts(store: ArtifactStore, prefix: str) -> None:
    if prefix:
        store.delete_prefix(prefix)


# --- describing trials ------------------------------------------------------------------------------

_DOCUMENT_RELATIONS = ("files", "streams", "subject", "prosthesis")


def _with_relations():
    return (selectinload(Trial.files), selectinload(Trial.streams), selectinload(Trial.subject),
            selectinload(Trial.prosthesis))


def _load_relations(db: Session, trials: list[Trial]) -> None:
    """Load what a document shows of the trials and was not loaded yet, one query per relation for
    them all (instead of one per trial)."""
    need = [t.id for t in trials if t.id is not None
            and any(r in sa_inspect(t).unloaded for r in _DOCUMENT_RELATIONS)]
    if need:
        db.scalars(select(Trial).where(Trial.id.in_(need)).options(*_with_relations())).all()


def trial_documents(db: Session, trials: Iterable[Trial]) -> list[dict[str, Any]]:
    """Each trial as the API shows it; their analyses' states and whatever relations were not loaded
    are looked up once for all of them."""
    trials = list(trials)
    _load_relations(db, trials)
    job_ids = {t.analysis_job_id for t in trials if t.analysis_job_id is not None}
    statuses = dict(db.execute(select(Job.id, Job.status).where(Job.id.in_(job_ids))).all()) if job_ids else {}
    return [_document(t, statuses.get(t.analysis_job_id)) for t in trials]


def trial_document(db: Session, trial: Trial) -> dict[str, Any]:
    return trial_documents(db, [trial])[0]


def _document(trial: Trial, status: str | None) -> dict[str, Any]:
    return {
        "id": trial.id,
        "subject_id": trial.subject_id,
        "subject_code": trial.subject.code if trial.subject else None,
        "source": trial.source,
        "speed_mps": trial.speed_mps,
        "prosthesis": trial.prosthesis.slug if trial.prosthesis else None,
        "controller": trial.controller,
        "notes": trial.notes,
        "files": [{"name": f.name, "sha256": f.sha256, "size": f.size} for f in trial.files],
        "streams": [{"name": s.name, "rate_hz": s.rate_hz, "units": s.units, "frame": s.frame,
                     "channels": s.channels, "n_samples": s.n_samples} for s in trial.streams],
        "analysis_job_id": trial.analysis_job_id,
        "analysis_status": status,
        "produced_by_job_id": trial.produced_by_job_id,
        "benchmark_id": trial.benchmark_id,
        "meta": {k: v for k, v in (trial.meta or {}).items() if k != "events"},
        # INTERFACE.md (real files): how the file's axes became the lab's, and the file's own events
        "lab_frame": (trial.meta or {}).get("lab_frame"),
        "file_events": [{"label": e.get("label"), "side": e.get("side"), "time_s": e.get("time_s")}
                        for e in (trial.meta or {}).get("file_events") or []],
        "created_at": trial.created_at,
    }


# --- the API's trials: reading, uploading, exporting, deleting, analysing -----------------------------

def get_trial(db: Session, trial_id: int) -> Trial:
    """A trial with what its document shows loaded; ``NotFound`` when there is none."""
    t = db.scalar(select(Trial).where(Trial.id == trial_id).options(*_with_relations()))
    if t is None:
        raise NotFound("trial", trial_id)
    return t


def list_trials(db: Session, limit: int, offset: int, *, subject_id: int | None = None, prosthesis: str | None = None,
                source: str | None = None, controller: str | None = None, speed_mps: float | None = None,
                benchmark_id: int | None = None) -> dict[str, Any]:
    """Trials, newest first, filtered, as a page of documents."""
    stmt = select(Trial).options(*_with_relations()).order_by(Trial.id.desc())
    if subject_id is not None:
        stmt = stmt.where(Trial.subject_id == subject_id)
    if prosthesis:
        stmt = stmt.join(Prosthesis, Prosthesis.id == Trial.prosthesis_id).where(Prosthesis.slug == prosthesis)
    if source:
        stmt = stmt.where(Trial.source == source)
    if controller:
        stmt = stmt.where(Trial.controller == controller)
    if speed_mps is not None:
        stmt = stmt.where(Trial.speed_mps.between(speed_mps - 1e-6, speed_mps + 1e-6))
    if benchmark_id is not None:
        stmt = stmt.where(Trial.benchmark_id == benchmark_id)
    return page(db, stmt, limit, offset, lambda items: trial_documents(db, items))


def start_analysis(db: Session, trial: Trial, user_id: int | None, reference: str | None = None) -> Job | None:
    """Queue the trial's analysis (its earlier result is cleared); a broker failure is recorded on
    the job, not raised. Committed."""
    from backend.services import jobs as job_service

    params = {"trial": trial.id, **({"reference": reference} if reference else {})}
    try:
        job, _ = job_service.submit(db, "analyze", params, user_id=user_id)
    except Unavailable as exc:  # the broker was down: the job was made, and failed saying so
        job = db.get(Job, exc.job_id) if exc.job_id else None
    if job is not None:
        trial.analysis_job_id = job.id
        trial.analysis = None
        db.commit()
    return job


def upload_and_analyse(db: Session, *, subject_id: int, parts, speed_mps: float | None, prosthesis_slug: str | None,
                       notes: str, user, ip: str = "", store: ArtifactStore | None = None) -> dict[str, Any]:
    """A user's upload (``upload_trial``, within the lab's upload limit), audited and committed, its
    analysis queued: the new trial's document."""
    trial = upload_trial(db, store or get_store(), subject_id=subject_id, parts=parts, speed_mps=speed_mps,
                         prosthesis_slug=prosthesis_slug, notes=notes, user_id=user.id,
                         limit=get_settings().upload_limit_bytes)
    record(db, user, "create", "trial", trial.id, {"subject_id": subject_id, "files": [f.name for f in trial.files]},
           ip)
    db.commit()
    start_analysis(db, trial, user.id)
    db.refresh(trial)
    return trial_document(db, trial)


def delete_trial(db: Session, trial_id: int, user, *, ip: str = "") -> None:
    """Delete a trial with its files and streams: its uploader or an admin may (``Forbidden``
    otherwise). Audited; the rows go first (committed), then the files."""
    t = get_trial(db, trial_id)
    if user.role != "admin" and t.created_by != user.id:
        raise Forbidden("only the trial's uploader or an admin may delete it")
    record(db, user, "delete", "trial", t.id, {"subject_id": t.subject_id}, ip)
    prefix = t.store_prefix
    db.delete(t)
    db.commit()
    delete_trial_artifacts(get_store(), prefix)


def file_for_export(db: Session, trial_id: int, name: str, user, *, ip: str = "") -> TrialFile:
    """The original file a user downloads (its ``key`` in the store), the export audited and
    committed; ``NotFound`` for no such trial or file."""
    f = db.scalar(select(TrialFile).where(TrialFile.trial_id == trial_id, TrialFile.name == name))
    if f is None:
        get_trial(db, trial_id)
        raise NotFound("file", name)
    record(db, user, "export", "trial_file", f"{trial_id}/{name}", {"sha256": f.sha256}, ip)
    db.commit()
    return f


def export_trial_stream(db: Session, trial_id: int, name: str, fmt: str, user, *,
                        ip: str = "") -> tuple[bytes, str]:
    """A stored stream as ``fmt`` (csv, parquet, json): (body, media type); the export audited and
    committed; ``NotFound`` for no such trial or stream."""
    row = db.scalar(select(TrialStream).where(TrialStream.trial_id == trial_id, TrialStream.name == name))
    if row is None:
        get_trial(db, trial_id)
        raise NotFound("stream", name)
    stream = stream_from_parquet(get_store().read_bytes(row.key))
    body, media = export_stream(stream, fmt)
    record(db, user, "export", "trial_stream", f"{trial_id}/{name}", {"format": fmt}, ip)
    db.commit()
    return body, media


def reanalyse(db: Session, trial_id: int, user_id: int | None, reference: str | None = None) -> Job | None:
    """Run a trial's analysis again, against ``reference`` when given (``Invalid`` when unknown)."""
    t = get_trial(db, trial_id)
    if reference:
        from backend.services.references import check_reference_id

        check_reference_id(db, reference)
    return start_analysis(db, t, user_id, reference)


def analysis_pending(db: Session, t: Trial) -> dict[str, Any] | None:
    """None when the trial's analysis is there; ``{"job_id", "status"}`` while it is queued or running.
    ``Conflict`` when it was never run or did not run, ``Invalid`` ("Analysis Failed") when it failed."""
    if t.analysis is not None:
        return None
    if t.analysis_job_id is None:
        raise Conflict(f"trial {t.id} has not been analysed; POST /api/v1/trials/{t.id}/analyze")
    job = db.get(Job, t.analysis_job_id)
    if job is None or job.status == "cancelled":
        raise Conflict(f"trial {t.id}'s analysis did not run; POST /api/v1/trials/{t.id}/analyze")
    if job.status == "failed":
        raise Invalid(f"the analysis of trial {t.id} failed: {job.error_reason}", title="Analysis Failed")
    return {"job_id": job.id, "status": job.status}


def cycle_band(t: Trial, stream: str, side: str) -> dict[str, Any]:
    """The mean ± SD band of ``stream`` over the trial's gait cycles on ``side`` (``NotFound`` when the
    trial has no curves, or none of that quantity and side)."""
    key = cycles_key(t.store_prefix)
    store = get_store()
    if not store.exists(key):
        raise NotFound(f"trial {t.id} has no cycle curves")
    bands = json.loads(store.read_bytes(key))
    band = bands.get(stream, {}).get(side)
    if band is None:
        have = ", ".join(f"{q}/{s}" for q, sides in bands.items() for s in sides) or "none"
        raise NotFound(f"trial {t.id} has no {stream} cycles for the {side} side (has: {have})")
    return {"stream": stream, "side": side, **band}
