"""Parameter schemas of the job kinds (INTERFACE.md "Job parameters and results")."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from workers.registry import JobKind, Params, register

MAX_ID = 2_147_483_647


def _problem(field: str, msg: str):
    from backend.errors import Problem

    return Problem(422, f"params.{field}: {msg}", errors=[{"loc": ["body", "params", field], "msg": msg}])


def _check_trial(db: Any, trial_id: int, field: str = "trial") -> None:
    from backend.db.models import Trial

    if db.get(Trial, trial_id) is None:
        raise _problem(field, f"trial {trial_id} does not exist")


# --- noop: the trivial kind, for tests and for checking a deployment's worker ----------------

class NoopParams(Params):
    message: str = Field(default="hello", max_length=1000, description="echoed in the result")
    steps: int = Field(default=1, ge=1, le=1000, description="progress steps to report")
    sleep_s: float = Field(default=0.0, ge=0.0, le=3600.0, description="time to spend, spread over the steps")
    fail: bool = Field(default=False, description="end failed, to exercise the failure path")
    children: list[dict[str, Any]] = Field(default_factory=list, max_length=100,
                                           description="noop parameters of child jobs to fan out and wait for")


register(JobKind("noop", "short", NoopParams, "workers.kinds.noop:run", min_role="viewer",
                 description="Trivial job: reports progress, sleeps, echoes its message."))


# --- analyze -----------------------------------------------------------------------------------

class AnalyzeParams(Params):
    trial: int = Field(ge=1, le=MAX_ID, description="trial id")


def _check_analyze(db: Any, p: AnalyzeParams) -> None:
    _check_trial(db, p.trial)


register(JobKind("analyze", "short", AnalyzeParams, "workers.kinds.analyze:run", min_role="clinician",
                 description="Gait events, cycles, symmetry index and suitability of a trial.",
                 check=_check_analyze))


# --- import ----------------------------------------------------------------------------------

class ImportParams(Params):
    kind: Literal["camargo", "demo"] = Field(description="camargo: a benchmark tree at `path` on the workers' "
                                                         "filesystem; demo: generate the demo content")
    path: str | None = Field(default=None, max_length=4096, description="folder to import (camargo)")
    name: str | None = Field(default=None, max_length=200, description="benchmark name (default: the folder name)")
    seed: int = Field(default=7, ge=0, le=2**31 - 1, description="seed of the generated demo content")
    analyze: bool = Field(default=False, description="queue an analysis for every imported trial")

    @model_validator(mode="after")
    def _path_for_camargo(self):
        if self.kind == "camargo" and not self.path:
            raise ValueError("path is required to import a camargo tree")
        return self


register(JobKind("import", "short", ImportParams, "workers.kinds.importer:run", min_role="researcher",
                 description="Import a Camargo benchmark tree (or generate the demo content) as trials."))


# --- simulate and study ----------------------------------------------------------------------

HDPS = ["otto-7e7", "helix-3d", "rcm-hdp"]


class SimulateParams(Params):
    subject: str = Field(min_length=1, max_length=32, description="subject code whose capture is replayed")
    trial: int | None = Field(default=None, ge=1, le=MAX_ID, description="capture trial id (default: the subject's capture "
                                                              "nearest speed_mps)")
    prosthesis: str = Field(default="otto-7e7", min_length=1, max_length=64,
                            description="prosthesis slug: a hip, or a knee, knee-ankle or foot on the replayed thigh")
    speed_mps: float = Field(default=1.0, ge=0.1, le=2.5, description="treadmill speed")
    controller: Literal["position", "ann"] = Field(default="ann")
    duration_s: float = Field(default=25.0, ge=5.0, le=600.0, description="simulated time")
    seed: int = Field(default=0, ge=0, le=2**31 - 1)
    knee_free: bool = Field(default=False, description="free 3R60 knee instead of the tests' fixed knee")
    leg_length_m: float | None = Field(default=None, gt=0.5, lt=1.3,
                                       description="sensor face to sole (default: sized from the replayed capture)")
    rig: Literal["ideal", "realistic"] = Field(default="realistic",
                                               description="realistic: drive compliance, loop latency, sensor noise, "
                                                           "the leg's and treadmill's compliance (gse.sim RIG_PARTS); "
                                                           "ideal: without them")
    # issue 14: the OSL knee–ankle driven by two trained OSL-DNN models (registry ids)
    model_equilibrium: int | None = Field(default=None, ge=1, le=MAX_ID, description="equilibrium model (osl-knee-ankle)")
    model_impedance: int | None = Field(default=None, ge=1, le=MAX_ID, description="impedance model (osl-knee-ankle)")


SOCKET_COMPONENTS = ("knee", "knee-ankle", "foot")


def _check_subject_prosthesis(db: Any, subject: str, prostheses: list[str], field: str,
                              components: tuple = ("hip",)) -> None:
    from sqlalchemy import select

    from backend.db.models import Prosthesis, Subject

    s = db.scalar(select(Subject).where(Subject.code == subject))
    if s is None:
        raise _problem("subject", f"unknown subject {subject!r}")
    for slug in prostheses:
        p = db.scalar(select(Prosthesis).where(Prosthesis.slug == slug))
        if p is None:
            raise _problem(field, f"unknown prosthesis {slug!r}")
        if p.component not in components:
            raise _problem(field, f"{slug} is a {p.component}, not a {' or '.join(components)} prosthesis")
        if s.mass_kg is not None and p.max_support_kg is not None and s.mass_kg > p.max_support_kg:
            raise _problem(field, f"subject {subject} ({s.mass_kg:g} kg) is heavier than the {p.max_support_kg:g} kg "
                                  f"{p.name} supports")


def _check_simulate(db: Any, p: SimulateParams) -> None:
    _check_subject_prosthesis(db, p.subject, [p.prosthesis], "prosthesis", ("hip",) + SOCKET_COMPONENTS)
    if (p.model_equilibrium is None) != (p.model_impedance is None):
        missing = "model_impedance" if p.model_impedance is None else "model_equilibrium"
        raise _problem(missing, "model_equilibrium and model_impedance go together: give both or neither")
    if p.model_equilibrium is not None:
        from sqlalchemy import select

        from backend.db.models import Prosthesis

        comp = db.scalar(select(Prosthesis.component).where(Prosthesis.slug == p.prosthesis))
        if comp != "knee-ankle":
            raise _problem("model_equilibrium", f"models drive the OSL knee–ankle only; {p.prosthesis} is a {comp}")
        _check_model(db, p.model_equilibrium, "model_equilibrium", "equilibrium")
        _check_model(db, p.model_impedance, "model_impedance", "impedance")
    if p.trial is not None:
        from backend.db.models import Subject, Trial

        t = db.get(Trial, p.trial)
        if t is None:
            raise _problem("trial", f"trial {p.trial} does not exist")
        if t.source != "capture" or db.get(Subject, t.subject_id).code != p.subject:
            raise _problem("trial", f"trial {p.trial} is not a capture of subject {p.subject}")


register(JobKind("simulate", "long", SimulateParams, "workers.kinds.simulate:run", min_role="clinician",
                 description="The PTSR replays a subject's pelvic trajectory dragging a hip prosthesis on a treadmill.",
                 check=_check_simulate))


class StudyParams(Params):
    subject: str = Field(min_length=1, max_length=32)
    prostheses: list[str] = Field(default_factory=lambda: list(HDPS), min_length=1, max_length=10)
    speeds_mps: list[float] = Field(default_factory=lambda: [0.5, 1.0, 1.2], min_length=1, max_length=10)
    controllers: list[Literal["position", "ann"]] = Field(default_factory=lambda: ["position", "ann"], min_length=1)
    duration_s: float = Field(default=25.0, ge=5.0, le=600.0)
    seed: int = Field(default=0, ge=0, le=2**31 - 1)
    leg_length_m: float | None = Field(default=None, gt=0.5, lt=1.3,
                                       description="one leg for every run (default: sized from the 1.0 m/s capture)")
    rig: Literal["ideal", "realistic"] = Field(default="realistic", description="the rig every run simulates")

    @model_validator(mode="after")
    def _ranges(self):
        bad = [v for v in self.speeds_mps if not 0.1 <= v <= 2.5]
        if bad:
            raise ValueError(f"speeds_mps must lie in 0.1–2.5 m/s (got {bad})")
        if len(set(self.prostheses)) != len(self.prostheses) or len(set(self.speeds_mps)) != len(self.speeds_mps):
            raise ValueError("prostheses and speeds_mps must not repeat")
        return self


def _check_study(db: Any, p: StudyParams) -> None:
    _check_subject_prosthesis(db, p.subject, p.prostheses, "prostheses")


register(JobKind("study", "long", StudyParams, "workers.kinds.study:run", min_role="clinician",
                 description="The paper's grid: prostheses × speeds × controllers, with its tables.",
                 check=_check_study))


# --- OSL-DNN: train, evaluate, bypass, export -------------------------------------------------

class TrainParams(Params):
    network: Literal["equilibrium", "impedance"]
    benchmark: int | None = Field(default=None, ge=1, le=MAX_ID, description="imported benchmark id (default: the newest)")
    subjects: list[str] | None = Field(default=None, max_length=200,
                                       description="training subjects (default: all but the hold-out)")
    holdout_subjects: list[str] | None = Field(default=None, max_length=200,
                                               description="held-out subjects (default: the last two codes)")
    epochs: int = Field(default=50, ge=1, le=1000)
    batch_size: int = Field(default=256, ge=1, le=65536)
    learning_rate: float = Field(default=1e-3, gt=0, le=1.0)
    max_windows: int | None = Field(default=None, ge=100, le=100_000_000, description="cap on training windows (quick runs)")
    early_stopping_patience: int | None = Field(default=None, ge=1, le=1000)
    seed: int = Field(default=0, ge=0, le=2**31 - 1)


def _check_benchmark(db: Any, p: TrainParams) -> None:
    from sqlalchemy import select

    from backend.db.models import Benchmark

    if p.benchmark is not None:
        if db.get(Benchmark, p.benchmark) is None:
            raise _problem("benchmark", f"benchmark {p.benchmark} does not exist")
    elif db.scalar(select(Benchmark.id).limit(1)) is None:
        raise _problem("benchmark", "no benchmark has been imported yet (gse import camargo PATH)")
    if p.subjects and p.holdout_subjects and set(p.subjects) & set(p.holdout_subjects):
        raise _problem("holdout_subjects", "a subject cannot be both trained on and held out")


register(JobKind("train", "long", TrainParams, "workers.kinds.osl:train", min_role="researcher",
                 description="Train the equilibrium-angle or impedance LSTM on a benchmark.", check=_check_benchmark))


def _check_model(db: Any, model_id: int, field: str, kind: str | None = None) -> None:
    from backend.db.models import TrainedModel

    m = db.get(TrainedModel, model_id)
    if m is None:
        raise _problem(field, f"model {model_id} does not exist")
    if kind is not None and m.kind != kind:
        raise _problem(field, f"model {model_id} is an {m.kind} model; {field} needs an {kind} model")


class EvaluateParams(Params):
    model: int = Field(ge=1, le=MAX_ID, description="model id")


register(JobKind("evaluate", "long", EvaluateParams, "workers.kinds.osl:evaluate", min_role="researcher",
                 description="Pearson correlation per output on training and held-out subjects, gait-cycle bands.",
                 check=lambda db, p: _check_model(db, p.model, "model")))


class BypassParams(Params):
    model_equilibrium: int = Field(ge=1, le=MAX_ID)
    model_impedance: int = Field(ge=1, le=MAX_ID)
    step: Literal["self", "long", "short"] = "self"
    trial: int | None = Field(default=None, ge=1, le=MAX_ID, description="benchmark trial whose thigh is followed "
                                                              "(default: a held-out subject's, nearest 1 m/s)")
    duration_s: float = Field(default=20.0, ge=3.0, le=600.0)
    seed: int = Field(default=0, ge=0, le=2**31 - 1)


def _check_bypass(db: Any, p: BypassParams) -> None:
    _check_model(db, p.model_equilibrium, "model_equilibrium", "equilibrium")
    _check_model(db, p.model_impedance, "model_impedance", "impedance")
    if p.trial is not None:
        from backend.db.models import Trial

        t = db.get(Trial, p.trial)
        if t is None or t.source != "benchmark":
            raise _problem("trial", f"trial {p.trial} is not a benchmark trial")


register(JobKind("bypass", "long", BypassParams, "workers.kinds.osl:bypass", min_role="researcher",
                 description="Impedance control of a simulated knee–ankle leg following a benchmark thigh trajectory.",
                 check=_check_bypass))


class ExportParams(Params):
    model: int = Field(ge=1, le=MAX_ID)


register(JobKind("export", "short", ExportParams, "workers.kinds.osl:export", min_role="researcher",
                 description="TorchScript and ONNX files plus normalization.json, downloadable.",
                 check=lambda db, p: _check_model(db, p.model, "model")))
