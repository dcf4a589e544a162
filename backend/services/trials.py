"""Creating trials from uploaded files and describing them.

An upload is validated completely before anything is stored: each part is copied to a
temporary folder (hashed, size-limited), read with the core's readers, and only then does the
trial row appear together with its files and streams in one transaction. Any failure removes
what was written: no row, no file.
"""

from __future__ import annotations

import hashlib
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

from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import Job, Prosthesis, Subject, Trial, TrialFile, TrialStream
from backend.services.errors import Invalid, StorageFull, TooLarge, Unavailable, UnsupportedFormat
from backend.services.streams import recording_meta, store_streams
from backend.storage import CHUNK, ArtifactStore, StorageError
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
                extra_meta: dict[str, Any] | None = None, track=None) -> TrialDraft:
    """Store a trial's original files and streams; on any failure nothing remains.

    ``track(key)`` (optional) is told every artifact key before it is written, so a job can
    remove them if it fails later. ``subject_id`` may be None when the subject row is created in
    the same transaction as the trial (set ``fields["subject_id"]`` before ``insert``).
    """
    if speed_mps is None:
        speed_mps = file_speed(recording.meta.get("speed_mps"))
    meta = recording_meta(recording)
    if extra_meta:
        meta.update(extra_meta)
    prefix = f"trials/{uuid.uuid4().hex}"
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


_LOOK_UP = object()


def trial_document(db: Session, trial: Trial, *, analysis_status: Any = _LOOK_UP) -> dict[str, Any]:
    """The trial as the API shows it; ``analysis_status``: its analysis job's status where the caller
    has looked it up already (:func:`trial_documents`), else it is looked up here."""
    status = None if analysis_status is _LOOK_UP else analysis_status
    if analysis_status is _LOOK_UP and trial.analysis_job_id is not None:
        status = db.scalar(select(Job.status).where(Job.id == trial.analysis_job_id))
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


def trial_documents(db: Session, trials: Iterable[Trial]) -> list[dict[str, Any]]:
    """:func:`trial_document` of each trial, their analyses' statuses read in one query (not one each)."""
    trials = list(trials)
    ids = sorted({t.analysis_job_id for t in trials if t.analysis_job_id is not None})
    status = dict(db.execute(select(Job.id, Job.status).where(Job.id.in_(ids))).all()) if ids else {}
    return [trial_document(db, t, analysis_status=status.get(t.analysis_job_id)) for t in trials]
