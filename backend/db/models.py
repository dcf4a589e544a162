"""SQLAlchemy 2 models of DESIGN.md's data model.

Bulk time series live in the artifact store (one Parquet file per stream); rows hold metadata
and scalar results. Schema changes go through Alembic (``migrations/``).
"""

from __future__ import annotations

import datetime as dt
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    Date,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship
from sqlalchemy.types import TypeDecorator


def utcnow() -> dt.datetime:
    return dt.datetime.now(dt.timezone.utc)


class UTCDateTime(TypeDecorator):
    """Timezone-aware UTC datetimes on every backend (SQLite stores them naive)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_bind_param(self, value, dialect):
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=dt.timezone.utc)
        return value

    def process_result_value(self, value, dialect):
        if value is not None and value.tzinfo is None:
            value = value.replace(tzinfo=dt.timezone.utc)
        return value


class Base(DeclarativeBase):
    type_annotation_map = {dict[str, Any]: JSON, list[Any]: JSON, dt.datetime: UTCDateTime}


ROLES = ("viewer", "clinician", "researcher", "admin")


class User(Base):
    __tablename__ = "users"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    email: Mapped[str] = mapped_column(String(320), unique=True)
    role: Mapped[str] = mapped_column(String(20))
    password_hash: Mapped[str] = mapped_column(String(255))
    active: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)


class ApiToken(Base):
    __tablename__ = "api_tokens"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(200), default="")
    prefix: Mapped[str] = mapped_column(String(16))  # shown in lists so a user can tell tokens apart
    token_hash: Mapped[str] = mapped_column(String(64), unique=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)
    revoked_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)
    last_used_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)

    user: Mapped[User] = relationship()


class WebSession(Base):
    __tablename__ = "web_sessions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    session_hash: Mapped[str] = mapped_column(String(64), unique=True)
    csrf_token: Mapped[str] = mapped_column(String(64))
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    expires_at: Mapped[dt.datetime]

    user: Mapped[User] = relationship()


class AuditEvent(Base):
    __tablename__ = "audit_events"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    at: Mapped[dt.datetime] = mapped_column(default=utcnow, index=True)
    user_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    actor: Mapped[str] = mapped_column(String(320), default="")  # email at the time, or "system"
    action: Mapped[str] = mapped_column(String(64), index=True)  # login, login_failed, create, update, delete, export
    entity: Mapped[str] = mapped_column(String(32), default="")
    entity_id: Mapped[str] = mapped_column(String(64), default="")
    detail: Mapped[dict[str, Any]] = mapped_column(default=dict)
    ip: Mapped[str] = mapped_column(String(64), default="")


class Subject(Base):
    __tablename__ = "subjects"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    code: Mapped[str] = mapped_column(String(32), unique=True)
    group: Mapped[str] = mapped_column(String(20))
    amputation: Mapped[str] = mapped_column(String(40), default="none")
    amputated_side: Mapped[str | None] = mapped_column(String(5), nullable=True)
    sex: Mapped[str | None] = mapped_column(String(1), nullable=True)
    age_years: Mapped[int | None] = mapped_column(Integer, nullable=True)
    height_cm: Mapped[float | None] = mapped_column(Float, nullable=True)
    mass_kg: Mapped[float | None] = mapped_column(Float, nullable=True)
    consent: Mapped[dt.date | None] = mapped_column(Date, nullable=True)
    notes: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[dt.datetime] = mapped_column(default=utcnow, onupdate=utcnow)


class Prosthesis(Base):
    __tablename__ = "prostheses"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    slug: Mapped[str] = mapped_column(String(64), unique=True)
    name: Mapped[str] = mapped_column(String(120))
    component: Mapped[str] = mapped_column(String(20))
    weight_g: Mapped[float | None] = mapped_column(Float, nullable=True)
    motion_range_deg: Mapped[float | None] = mapped_column(Float, nullable=True)
    drive: Mapped[str | None] = mapped_column(String(40), nullable=True)
    mechanism: Mapped[str | None] = mapped_column(String(40), nullable=True)
    max_support_kg: Mapped[float | None] = mapped_column(Float, nullable=True)
    manufacturer: Mapped[str] = mapped_column(String(200), default="")
    source: Mapped[str] = mapped_column(Text, default="")
    sim: Mapped[dict[str, Any]] = mapped_column(default=dict)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    updated_at: Mapped[dt.datetime] = mapped_column(default=utcnow, onupdate=utcnow)


class Benchmark(Base):
    """An imported benchmark dataset (e.g. a Camargo tree)."""

    __tablename__ = "benchmarks"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    kind: Mapped[str] = mapped_column(String(32), default="camargo")
    source_path: Mapped[str] = mapped_column(Text, default="")
    summary: Mapped[dict[str, Any]] = mapped_column(default=dict)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)


class Trial(Base):
    __tablename__ = "trials"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    subject_id: Mapped[int] = mapped_column(ForeignKey("subjects.id", ondelete="RESTRICT"), index=True)
    prosthesis_id: Mapped[int | None] = mapped_column(ForeignKey("prostheses.id", ondelete="RESTRICT"), nullable=True)
    benchmark_id: Mapped[int | None] = mapped_column(ForeignKey("benchmarks.id", ondelete="CASCADE"), nullable=True, index=True)
    source: Mapped[str] = mapped_column(String(20))  # capture | simulated | benchmark
    store_prefix: Mapped[str] = mapped_column(String(200), default="")  # where its artifacts live
    speed_mps: Mapped[float | None] = mapped_column(Float, nullable=True)
    controller: Mapped[str | None] = mapped_column(String(20), nullable=True)
    notes: Mapped[str] = mapped_column(Text, default="")
    meta: Mapped[dict[str, Any]] = mapped_column(default=dict)
    analysis: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    analysis_job_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    produced_by_job_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)

    subject: Mapped[Subject] = relationship()
    prosthesis: Mapped[Prosthesis | None] = relationship()
    files: Mapped[list["TrialFile"]] = relationship(back_populates="trial", cascade="all, delete-orphan",
                                                     order_by="TrialFile.id")
    streams: Mapped[list["TrialStream"]] = relationship(back_populates="trial", cascade="all, delete-orphan",
                                                         order_by="TrialStream.id")


class TrialFile(Base):
    """An original file, kept byte-exact in the artifact store."""

    __tablename__ = "trial_files"
    __table_args__ = (UniqueConstraint("trial_id", "name"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    trial_id: Mapped[int] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(255))
    sha256: Mapped[str] = mapped_column(String(64))
    size: Mapped[int] = mapped_column(BigInteger)
    content_type: Mapped[str] = mapped_column(String(100), default="application/octet-stream")
    key: Mapped[str] = mapped_column(Text)

    trial: Mapped[Trial] = relationship(back_populates="files")


class TrialStream(Base):
    __tablename__ = "trial_streams"
    __table_args__ = (UniqueConstraint("trial_id", "name"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    trial_id: Mapped[int] = mapped_column(ForeignKey("trials.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(64))
    rate_hz: Mapped[float] = mapped_column(Float)
    units: Mapped[str] = mapped_column(String(32))
    frame: Mapped[str] = mapped_column(String(32))
    channels: Mapped[list[Any]] = mapped_column(default=list)
    n_samples: Mapped[int] = mapped_column(Integer)
    t0_s: Mapped[float] = mapped_column(Float, default=0.0)
    key: Mapped[str] = mapped_column(Text)

    trial: Mapped[Trial] = relationship(back_populates="streams")


class TrainedModel(Base):
    __tablename__ = "models"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(20))  # equilibrium | impedance
    name: Mapped[str] = mapped_column(String(200), default="")
    architecture: Mapped[dict[str, Any]] = mapped_column(default=dict)
    trainable_parameters: Mapped[int] = mapped_column(Integer, default=0)
    metrics: Mapped[dict[str, Any]] = mapped_column(default=dict)
    normalization: Mapped[dict[str, Any]] = mapped_column(default=dict)
    lineage: Mapped[dict[str, Any]] = mapped_column(default=dict)
    hyperparameters: Mapped[dict[str, Any]] = mapped_column(default=dict)
    code_version: Mapped[str] = mapped_column(String(64), default="")
    job_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)

    artifacts: Mapped[list["ModelArtifact"]] = relationship(back_populates="model", cascade="all, delete-orphan",
                                                             order_by="ModelArtifact.id")


class ModelArtifact(Base):
    __tablename__ = "model_artifacts"
    __table_args__ = (UniqueConstraint("model_id", "name"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    model_id: Mapped[int] = mapped_column(ForeignKey("models.id", ondelete="CASCADE"), index=True)
    name: Mapped[str] = mapped_column(String(255))
    sha256: Mapped[str] = mapped_column(String(64))
    size: Mapped[int] = mapped_column(BigInteger)
    key: Mapped[str] = mapped_column(Text)

    model: Mapped[TrainedModel] = relationship(back_populates="artifacts")


class ModelSubject(Base):
    """Which subjects' data trained which model (so a subject cannot be deleted silently)."""

    __tablename__ = "model_subjects"

    model_id: Mapped[int] = mapped_column(ForeignKey("models.id", ondelete="CASCADE"), primary_key=True)
    subject_id: Mapped[int] = mapped_column(ForeignKey("subjects.id", ondelete="RESTRICT"), primary_key=True)


JOB_STATUSES = ("queued", "running", "succeeded", "failed", "cancelled")
TERMINAL = JOB_STATUSES[2:]  # a job in one of these has ended


class Job(Base):
    __tablename__ = "jobs"
    __table_args__ = (
        UniqueConstraint("submitted_by", "idempotency_key"),
        UniqueConstraint("parent_id", "child_key", name="uq_jobs_parent_child_key"),
        Index("ix_jobs_status_heartbeat", "status", "heartbeat_at"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(32), index=True)
    queue: Mapped[str] = mapped_column(String(32), default="short")
    params: Mapped[dict[str, Any]] = mapped_column(default=dict)
    status: Mapped[str] = mapped_column(String(16), default="queued", index=True)
    progress_fraction: Mapped[float] = mapped_column(Float, default=0.0)
    progress_message: Mapped[str] = mapped_column(Text, default="")
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer, default=3)
    attempt_token: Mapped[str | None] = mapped_column(String(64), nullable=True)
    worker: Mapped[str] = mapped_column(String(200), default="")
    heartbeat_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)
    cancel_requested: Mapped[bool] = mapped_column(Boolean, default=False)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow, index=True)
    enqueued_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)
    started_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)
    finished_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)
    error_reason: Mapped[str | None] = mapped_column(Text, nullable=True)
    error_detail: Mapped[str | None] = mapped_column(Text, nullable=True)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    parent_id: Mapped[int | None] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), nullable=True, index=True)
    submitted_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    idempotency_key: Mapped[str | None] = mapped_column(String(200), nullable=True)
    log_lines: Mapped[int] = mapped_column(Integer, default=0)
    # "" while a worker runs it; "waiting" while a parent waits for its children (no worker holds
    # it then); "collect" when it is re-queued to gather their results.
    phase: Mapped[str] = mapped_column(String(16), default="")
    reserved_by: Mapped[str | None] = mapped_column(String(200), nullable=True)  # worker holding the message
    not_before: Mapped[dt.datetime | None] = mapped_column(nullable=True)  # a retry's back-off
    # a child's place in its parent's fan-out (its grid cell): two attempts of the parent, or a stale
    # one beside the live one, can never submit the same cell twice
    child_key: Mapped[str | None] = mapped_column(String(64), nullable=True)

    children: Mapped[list["Job"]] = relationship(order_by="Job.id", viewonly=True)


class JobLog(Base):
    __tablename__ = "job_logs"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    job_id: Mapped[int] = mapped_column(ForeignKey("jobs.id", ondelete="CASCADE"), index=True)
    seq: Mapped[int] = mapped_column(Integer)
    at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    line: Mapped[str] = mapped_column(Text)

    __table_args__ = (UniqueConstraint("job_id", "seq"),)


class WorkerNode(Base):
    """A live (or lately live) worker process: its heartbeat lets the reaper tell lost jobs."""

    __tablename__ = "workers"

    name: Mapped[str] = mapped_column(String(200), primary_key=True)
    hostname: Mapped[str] = mapped_column(String(200), default="")
    pid: Mapped[int] = mapped_column(Integer, default=0)
    queues: Mapped[str] = mapped_column(String(200), default="")
    concurrency: Mapped[int] = mapped_column(Integer, default=1)
    started_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    last_seen_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
    stopped_at: Mapped[dt.datetime | None] = mapped_column(nullable=True)


class GaitReference(Base):
    """A lab's frozen normative reference: a named, versioned set built once from chosen captures.

    ``contributions`` holds each capture's own bands (display units, per kg where shown so), so the
    set never changes after it is made and a subject's own cycles can be left out when that subject is
    the one under analysis."""

    __tablename__ = "gait_references"
    __table_args__ = (UniqueConstraint("name", "version"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200))
    version: Mapped[int] = mapped_column(Integer, default=1)
    population: Mapped[str] = mapped_column(Text, default="")
    speed_class: Mapped[str | None] = mapped_column(String(32), nullable=True)
    speed_mps: Mapped[float | None] = mapped_column(Float, nullable=True)  # mean speed of its captures
    trial_ids: Mapped[list[Any]] = mapped_column(default=list)
    contributions: Mapped[list[Any]] = mapped_column(default=list)  # [{"trial_id", "subject_id", "bands": {q: band}}]
    spatiotemporal: Mapped[dict[str, Any]] = mapped_column(default=dict)
    notes: Mapped[str] = mapped_column(Text, default="")
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[dt.datetime] = mapped_column(default=utcnow)
