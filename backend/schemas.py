"""Request and response shapes of the REST API (INTERFACE.md)."""

from __future__ import annotations

import datetime as dt
from typing import Any, Generic, Literal, TypeVar

from pydantic import BaseModel, ConfigDict, EmailStr, Field

T = TypeVar("T")

Role = Literal["viewer", "clinician", "researcher", "admin"]
Group = Literal["able-bodied", "amputee"]
Amputation = Literal["none", "hip-disarticulation", "hemipelvectomy", "transfemoral", "knee-disarticulation",
                     "transtibial", "ankle-disarticulation", "other"]
Side = Literal["left", "right"]
Sex = Literal["F", "M", "X"]
Component = Literal["hip", "knee", "foot", "knee-ankle", "ankle"]
Drive = Literal["passive-spring", "passive-hydraulic", "passive-pneumatic", "passive-friction", "active-motor",
                "microprocessor-hydraulic", "other"]
Mechanism = Literal["single-axis", "polycentric", "other"]
Source = Literal["capture", "simulated", "benchmark"]


class Page(BaseModel, Generic[T]):
    items: list[T]
    total: int
    limit: int
    offset: int


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


# --- subjects ----------------------------------------------------------------------------------

class SubjectBase(Strict):
    group: Group
    amputation: Amputation = "none"
    amputated_side: Side | None = None
    sex: Sex | None = None
    age_years: int | None = Field(default=None, ge=0, le=120)
    height_cm: float | None = Field(default=None, gt=40, lt=260)
    mass_kg: float | None = Field(default=None, gt=10, lt=400)
    consent: dt.date | None = None
    notes: str = Field(default="", max_length=5000)


class SubjectCreate(SubjectBase):
    code: str = Field(min_length=1, max_length=32, pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$",
                      description="pseudonymous code; never a name")


class SubjectUpdate(Strict):
    group: Group | None = None
    amputation: Amputation | None = None
    amputated_side: Side | None = None
    sex: Sex | None = None
    age_years: int | None = Field(default=None, ge=0, le=120)
    height_cm: float | None = Field(default=None, gt=40, lt=260)
    mass_kg: float | None = Field(default=None, gt=10, lt=400)
    consent: dt.date | None = None
    notes: str | None = Field(default=None, max_length=5000)


class SubjectOut(SubjectBase):
    model_config = ConfigDict(from_attributes=True, extra="ignore")
    id: int
    code: str
    created_at: dt.datetime
    updated_at: dt.datetime
    trials: int = 0


# --- prostheses --------------------------------------------------------------------------------

class ProsthesisBase(Strict):
    name: str = Field(min_length=1, max_length=120)
    component: Component
    weight_g: float | None = Field(default=None, gt=0, lt=50000)
    motion_range_deg: float | None = Field(default=None, gt=0, le=360)
    drive: Drive | None = None
    mechanism: Mechanism | None = None
    max_support_kg: float | None = Field(default=None, gt=0, lt=1000)
    manufacturer: str = Field(default="", max_length=200)
    source: str = Field(default="", max_length=2000)
    sim: dict[str, Any] = Field(default_factory=dict, description="simulation parameters, each {value, source}; "
                                "checked against the component's schema (GET /prosthesis-parameters/{component})")


class ProsthesisCreate(ProsthesisBase):
    slug: str = Field(min_length=2, max_length=64, pattern=r"^[a-z0-9][a-z0-9-]*$")


class ProsthesisUpdate(Strict):
    name: str | None = Field(default=None, min_length=1, max_length=120)
    component: Component | None = None
    weight_g: float | None = Field(default=None, gt=0, lt=50000)
    motion_range_deg: float | None = Field(default=None, gt=0, le=360)
    drive: Drive | None = None
    mechanism: Mechanism | None = None
    max_support_kg: float | None = Field(default=None, gt=0, lt=1000)
    manufacturer: str | None = Field(default=None, max_length=200)
    source: str | None = Field(default=None, max_length=2000)
    sim: dict[str, Any] | None = None


class ProsthesisOut(ProsthesisBase):
    model_config = ConfigDict(from_attributes=True, extra="ignore")
    id: int
    slug: str


# --- trials ------------------------------------------------------------------------------------

class FileOut(BaseModel):
    name: str
    sha256: str
    size: int


class StreamOut(BaseModel):
    name: str
    rate_hz: float
    units: str
    frame: str
    channels: list[str] = []
    n_samples: int = 0


class TrialOut(BaseModel):
    id: int
    subject_id: int
    subject_code: str | None = None
    source: Source
    speed_mps: float | None
    prosthesis: str | None
    controller: str | None
    notes: str = ""
    files: list[FileOut]
    streams: list[StreamOut]
    analysis_job_id: int | None
    analysis_status: str | None = None
    produced_by_job_id: int | None = None
    benchmark_id: int | None = None
    meta: dict[str, Any] = {}
    lab_frame: dict[str, Any] | None = None
    file_events: list[dict[str, Any]] = []
    created_at: dt.datetime


# --- models ------------------------------------------------------------------------------------

class ModelOut(BaseModel):
    id: int
    kind: str
    name: str = ""
    architecture: dict[str, Any] = {}
    trainable_parameters: int
    metrics: dict[str, Any]
    normalization: dict[str, Any]
    lineage: dict[str, Any]
    hyperparameters: dict[str, Any]
    code_version: str
    artifacts: list[str]
    job_id: int | None = None
    created_at: dt.datetime


# --- jobs --------------------------------------------------------------------------------------

class JobSubmit(Strict):
    kind: str = Field(min_length=1, max_length=32)
    params: dict[str, Any] = Field(default_factory=dict)


class Progress(BaseModel):
    fraction: float
    message: str


class JobError(BaseModel):
    reason: str
    detail: str = ""


class JobOut(BaseModel):
    id: int
    kind: str
    queue: str
    params: dict[str, Any]
    status: Literal["queued", "running", "succeeded", "failed", "cancelled"]
    progress: Progress
    attempts: int
    created_at: dt.datetime
    started_at: dt.datetime | None
    finished_at: dt.datetime | None
    error: JobError | None
    result: dict[str, Any] | None
    parent_id: int | None
    children: list[int]
    submitted_by: int | None = None
    cancel_requested: bool = False
    worker: str | None = None


class JobKindOut(BaseModel):
    kind: str
    queue: str
    min_role: str
    description: str
    params_schema: dict[str, Any]


class LogOut(BaseModel):
    job_id: int
    since: int
    next: int
    lines: list[dict[str, Any]]


# --- users, tokens, auth ------------------------------------------------------------------------

class LoginIn(Strict):
    email: str = Field(min_length=3, max_length=320)
    password: str = Field(min_length=1, max_length=1000)


class UserOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    email: str
    role: Role
    active: bool
    created_at: dt.datetime


class LoginOut(BaseModel):
    user: UserOut
    csrf_token: str


class UserCreate(Strict):
    email: EmailStr
    role: Role
    password: str = Field(min_length=8, max_length=1000)


class UserUpdate(Strict):
    role: Role | None = None
    active: bool | None = None
    password: str | None = Field(default=None, min_length=8, max_length=1000)


class PasswordChange(Strict):
    current_password: str = Field(min_length=1, max_length=1000)
    new_password: str = Field(min_length=8, max_length=1000)


class TokenCreate(Strict):
    name: str = Field(default="", max_length=200)
    expires_days: float | None = Field(default=None, gt=0, le=3650)


class TokenExchange(Strict):
    """Password for a token, for scripts that start from a login."""

    email: str = Field(min_length=3, max_length=320)
    password: str = Field(min_length=1, max_length=1000)
    name: str = Field(default="", max_length=200)
    expires_days: float | None = Field(default=None, gt=0, le=3650)


class TokenOut(BaseModel):
    id: int
    user_id: int
    user_email: str | None = None
    name: str
    prefix: str
    created_at: dt.datetime
    expires_at: dt.datetime | None
    revoked_at: dt.datetime | None
    last_used_at: dt.datetime | None
    state: Literal["active", "expired", "revoked"]


class TokenCreated(TokenOut):
    token: str = Field(description="the token itself: shown once, store it now")


class AuditOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    at: dt.datetime
    actor: str
    action: str
    entity: str
    entity_id: str
    detail: dict[str, Any]
    ip: str


class BenchmarkOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)
    id: int
    name: str
    kind: str
    source_path: str
    summary: dict[str, Any]
    created_at: dt.datetime


class CyclesOut(BaseModel):
    stream: str
    side: str
    percent: list[float]
    mean: list[float | None]
    sd: list[float | None]
    n: int
    units: str

