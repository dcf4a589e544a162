"""Parameter schemas of the job kinds (INTERFACE.md "Job parameters and results")."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from workers.registry import JobKind, Params, register

MAX_ID = 2_147_483_647


def _problem(field: str, msg: str):
    from backend.services.errors import Invalid

    return Invalid(f"params.{field}: {msg}", fields=[(("params", field), msg)])


def _check_trial(db: Any, trial_id: int, field: str = "trial") -> None:
    from backend.services import job_data

    if job_data.trial(db, trial_id) is None:
        raise _problem(field, f"trial {trial_id} does not exist")


# --- noop: the trivial kind, for tests and for checking a deployment's worker ----------------

MAX_JOBS_PER_SUBMISSION = 200  # a noop and all its descendants: what one request may create
MAX_CHILD_DEPTH = 4


def _json_depth(value: Any, limit: int) -> int:
    """Nesting depth of a JSON value, counted without recursion and stopping past ``limit``."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        v, d = stack.pop()
        deepest = max(deepest, d)
        if deepest > limit:
            return deepest
        if isinstance(v, dict):
            stack.extend((x, d + 1) for x in v.values())
        elif isinstance(v, list):
            stack.extend((x, d + 1) for x in v)
    return deepest


class NoopParams(Params):
    message: str = Field(default="hello", max_length=1000, description="echoed in the result")
    steps: int = Field(default=1, ge=1, le=1000, description="progress steps to report")
    sleep_s: float = Field(default=0.0, ge=0.0, le=3600.0, description="time to spend, spread over the steps")
    fail: bool = Field(default=False, description="end failed, to exercise the failure path")
    children: list[dict[str, Any]] = Field(default_factory=list, max_length=100,
                                           description="noop parameters of child jobs to fan out and wait for "
                                                       f"(checked at submission; at most {MAX_JOBS_PER_SUBMISSION} "
                                                       f"jobs in all, {MAX_CHILD_DEPTH} levels deep)")

    @field_validator("children", mode="before")
    @classmethod
    def _bounded_children(cls, v: Any) -> Any:
        # Depth first, without recursion: a 900-deep document is refused before anything walks it.
        if isinstance(v, list) and _json_depth(v, 4 * MAX_CHILD_DEPTH + 8) > 4 * MAX_CHILD_DEPTH + 8:
            raise ValueError(f"nested too deeply (children may nest {MAX_CHILD_DEPTH} levels)")
        return v

    @model_validator(mode="after")
    def _children_valid(self):
        total = noop_job_count(self.model_dump(), 1)
        if total > MAX_JOBS_PER_SUBMISSION:
            raise ValueError(f"children: this submission would create {total} jobs; at most "
                             f"{MAX_JOBS_PER_SUBMISSION} are allowed")
        return self


def noop_job_count(params: dict[str, Any], depth: int) -> int:
    """Jobs a noop with these parameters creates (itself included); each child is validated as
    noop parameters here, at submission, naming the bad one."""
    from pydantic import ValidationError

    total = 1
    for i, child in enumerate(params.get("children") or []):
        if depth >= MAX_CHILD_DEPTH:
            raise ValueError(f"children nest more than {MAX_CHILD_DEPTH} levels deep")
        if not isinstance(child, dict):
            raise ValueError(f"children[{i}]: must be an object of noop parameters")
        try:
            kid = NoopParams.model_validate({k: v for k, v in child.items() if k != "children"}).model_dump()
        except ValidationError as exc:
            e = exc.errors()[0]
            where = ".".join(str(x) for x in e["loc"])
            raise ValueError(f"children[{i}].{where}: {e['msg']}") from None
        kid["children"] = child.get("children") or []
        if not isinstance(kid["children"], list):
            raise ValueError(f"children[{i}].children: must be a list")
        total += noop_job_count(kid, depth + 1)
        if total > MAX_JOBS_PER_SUBMISSION:
            return total
    return total


# Admin-only: it sleeps on a worker for as long as it is asked, so no one else may queue it.
register(JobKind("noop", "short", NoopParams, "workers.kinds.noop:run", min_role="admin",
                 description="Trivial job (admins, to check a worker): reports progress, sleeps, echoes its message."))


# --- analyze -----------------------------------------------------------------------------------

class AnalyzeParams(Params):
    trial: int = Field(ge=1, le=MAX_ID, description="trial id")
    reference: str | None = Field(default=None, min_length=1, max_length=64,
                                  description="normative reference id (GET /references); default: the published "
                                              "set of the trial's speed class")


def _check_analyze(db: Any, p: AnalyzeParams) -> None:
    from backend.services.references import check_reference_id

    check_reference_id(db, p.reference)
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
AnnPart = Literal["network", "observer", "force_feedforward"]
ANN_PART_NAMES = ("network", "observer", "force_feedforward")


def _unique_parts(parts):
    if parts is not None and len(set(parts)) != len(parts):
        raise ValueError(f"ann_parts must not repeat a part (got {parts})")
    return parts


def _finite_overrides(overrides: dict[str, float]) -> dict[str, float]:
    import math

    bad = [k for k, v in overrides.items() if not math.isfinite(v)]
    if bad:
        raise ValueError(f"rig_overrides must be finite numbers ({', '.join(bad)})")
    return overrides


class SimulateParams(Params):
    subject: str = Field(min_length=1, max_length=32, description="the subject whose capture is replayed")
    trial: int | None = Field(default=None, ge=1, le=MAX_ID, description="the capture replayed (default: the subject's capture "
                                                              "nearest the treadmill speed)")
    prosthesis: str = Field(default="otto-7e7", min_length=1, max_length=64,
                            description="the prosthesis tested: a hip, or a knee, knee-ankle or foot on the replayed thigh")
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
    allow_unsuitable: bool = Field(default=False, description="replay a capture that fails the paper's suitability "
                                                              "rule (hip |SI| < 20 %, knee |SI| <= 15 %); the run is "
                                                              "marked unsuitable_capture")
    reference: str | None = Field(default=None, min_length=1, max_length=64,
                                  description="normative reference id (GET /references) the run is read against; "
                                              "default: the published set of the speed's class")
    ann_parts: list[AnnPart] | None = Field(default=None, max_length=3,
                                            description="ANN parts switched on: network (RBF term), observer "
                                                        "(disturbance observer), force_feedforward (τ_HDP); "
                                                        "default all three")
    rig_overrides: dict[str, float] = Field(default_factory=dict, max_length=50,
                                            description="uncertain rig/leg parameters (gse.sim.uncertain_parameters) "
                                                        "set within their stated ranges")

    # issue 14: the OSL knee–ankle driven by two trained OSL-DNN models (registry ids)
    model_equilibrium: int | None = Field(default=None, ge=1, le=MAX_ID, description="equilibrium model (osl-knee-ankle)")
    model_impedance: int | None = Field(default=None, ge=1, le=MAX_ID, description="impedance model (osl-knee-ankle)")

    @model_validator(mode="after")
    def _parts(self):
        _unique_parts(self.ann_parts)
        _finite_overrides(self.rig_overrides)
        if self.ann_parts is not None and self.controller != "ann":
            raise ValueError("ann_parts applies to controller 'ann' only")
        return self


class BatchVariant(Params):
    controller: Literal["position", "ann"] = "ann"
    ann_parts: list[AnnPart] | None = Field(default=None, max_length=3)
    rig_overrides: dict[str, float] = Field(default_factory=dict, max_length=50)
    draw: int | None = Field(default=None, ge=0, le=1_000_000, description="sensitivity draw index (None: nominal)")

    @model_validator(mode="after")
    def _parts(self):
        _unique_parts(self.ann_parts)
        _finite_overrides(self.rig_overrides)
        return self


class SimulateBatchParams(Params):
    subject: str = Field(min_length=1, max_length=32)
    prosthesis: str = Field(default="otto-7e7", min_length=1, max_length=64)
    speed_mps: float = Field(default=1.0, ge=0.1, le=2.5)
    duration_s: float = Field(default=25.0, ge=5.0, le=600.0)
    seed: int = Field(default=0, ge=0, le=2**31 - 1)
    leg_length_m: float | None = Field(default=None, gt=0.5, lt=1.3)
    rig: Literal["ideal", "realistic"] = Field(default="realistic", description="the rig every run simulates")
    variants: list[BatchVariant] = Field(min_length=1, max_length=1000,
                                         description="runs of this prosthesis and speed: controller, ANN parts, "
                                                     "rig overrides")


SOCKET_COMPONENTS = ("knee", "knee-ankle", "foot")


def _check_subject_prosthesis(db: Any, subject: str, prostheses: list[str], field: str,
                              components: tuple = ("hip",)) -> None:
    from backend.services import job_data

    s = job_data.subject_by_code(db, subject)
    if s is None:
        raise _problem("subject", f"unknown subject {subject!r}")
    for slug in prostheses:
        p = job_data.prosthesis_by_slug(db, slug)
        if p is None:
            raise _problem(field, f"unknown prosthesis {slug!r}")
        if p.component not in components:
            raise _problem(field, f"{slug} is a {p.component}, not a {' or '.join(components)} prosthesis")
        if s.mass_kg is not None and p.max_support_kg is not None and s.mass_kg > p.max_support_kg:
            raise _problem(field, f"subject {subject} ({s.mass_kg:g} kg) is heavier than the {p.max_support_kg:g} kg "
                                  f"{p.name} supports")


def _check_simulate(db: Any, p: SimulateParams) -> None:
    from backend.services.references import check_reference_id

    _check_subject_prosthesis(db, p.subject, [p.prosthesis], "prosthesis", ("hip",) + SOCKET_COMPONENTS)
    check_reference_id(db, p.reference)
    if (p.model_equilibrium is None) != (p.model_impedance is None):
        missing = "model_impedance" if p.model_impedance is None else "model_equilibrium"
        raise _problem(missing, "model_equilibrium and model_impedance go together: give both or neither")
    if p.model_equilibrium is not None:
        from backend.services import job_data

        comp = job_data.prosthesis_component(db, p.prosthesis)
        if comp != "knee-ankle":
            raise _problem("model_equilibrium", f"models drive the OSL knee–ankle only; {p.prosthesis} is a {comp}")
        _check_model(db, p.model_equilibrium, "model_equilibrium", "equilibrium")
        _check_model(db, p.model_impedance, "model_impedance", "impedance")
    if p.trial is not None:
        from backend.services import job_data

        t = job_data.trial(db, p.trial, subject=True)
        if t is None:
            raise _problem("trial", f"trial {p.trial} does not exist")
        if t.source != "capture" or t.subject is None or t.subject.code != p.subject:
            raise _problem("trial", f"trial {p.trial} is not a capture of subject {p.subject}")
    captures = _replayed_captures(db, p.subject, [(p.speed_mps, p.trial)])
    if not p.allow_unsuitable:
        _check_suitable(captures)
    _check_socket_capture(db, p.prosthesis, captures)
    _check_duration(p.duration_s, captures)


def _replayed_captures(db: Any, subject_code: str, picks: list[tuple[float, int | None]]) -> list[tuple]:
    """(speed, trial id asked for, the capture a run at that speed replays), looked up once for the
    checks below; a speed without a capture to replay is left out (the job fails with that message)."""
    from backend.services import job_data
    from backend.services.errors import Invalid

    subject = job_data.subject_by_code(db, subject_code)
    out = []
    for speed, trial_id in picks:
        try:
            out.append((speed, trial_id, job_data.pick_capture(db, subject, speed, trial_id)))
        except Invalid:
            continue
    return out


def _check_duration(duration_s: float, captures: list[tuple]) -> None:
    """A run's metrics need three complete strides after the warm-up: a duration that cannot hold them
    at the capture's own stride time is refused before queueing (the run would fail saying so)."""
    from gse.sim._assumptions import value

    warm = float(value("warmup_s"))
    for speed, _, capture in captures:
        stride = ((capture.analysis or {}).get("spatiotemporal") or {}).get("stride_time_s")
        if not isinstance(stride, (int, float)) or not stride > 0:
            continue
        need = warm + 3.0 * float(stride)
        if duration_s < need:
            raise _problem("duration_s", f"{duration_s:g} s cannot hold the 3 complete strides a run's metrics need "
                                         f"after its {warm:g} s warm-up: trial {capture.id} (for {speed:g} m/s) "
                                         f"strides every {stride:.2f} s, so give at least {need:.1f} s "
                                         f"(≥ {warm + 10.0 * float(stride):.0f} s for the paired statistics)")


def _check_socket_capture(db: Any, slug: str, captures: list[tuple]) -> None:
    """A knee or foot prosthesis replays the residual thigh (or shank) from the capture's hip (and knee)
    angle on the prosthetic side: a capture whose analysis found none is refused before queueing."""
    from backend.services import job_data

    comp = job_data.prosthesis_component(db, slug)
    if comp not in SOCKET_COMPONENTS:
        return
    need = ["hip_flexion"] + (["knee_flexion"] if comp == "foot" else [])
    side = "left"  # the rig's prosthetic side for knee, foot and knee–ankle runs
    for speed, trial_id, capture in captures:
        have = ((capture.analysis or {}).get("joint_angles") or {}).get(side)
        if have is None:
            continue  # analysed before the analysis listed its angles: the run says so if they are missing
        missing = [n for n in need if n not in have]
        if missing:
            what = " and ".join(n.replace("_", " ") for n in missing)
            field = "trial" if trial_id is not None else "prosthesis"
            raise _problem(field, f"{slug} is a {comp} prosthesis: the robot replays the residual "
                                  f"{'thigh' if comp != 'foot' else 'shank'} from the capture's {side} {what}, and "
                                  f"trial {capture.id} (for {speed:g} m/s) has none (no joint_angles stream with it "
                                  f"and no thigh, knee and ankle markers to compute it)")


def _check_suitable(captures: list[tuple]) -> None:
    """GSE paper III-A: a capture failing the suitability rule does not drive the robot unless asked.

    A capture not yet analysed (or whose SI cannot be formed) is not refused here: its run records
    ``suitable: null``."""
    from backend.services.errors import Unsuitable
    from gse.gait import HIP_SI_LIMIT_PERCENT, KNEE_SI_LIMIT_PERCENT

    bad = []
    for speed, _, capture in captures:
        a = capture.analysis or {}
        if a.get("suitable") is False:
            s = a.get("suitability") or {}
            bad.append({"trial": capture.id, "speed_mps": speed,
                        "hip_angle_si_percent": s.get("hip_angle_si_percent"),
                        "knee_angle_si_percent": s.get("knee_angle_si_percent")})
    if bad:
        fmt = lambda v: "n/a" if v is None else f"{v:.1f} %"  # noqa: E731
        what = "; ".join(f"trial {b['trial']} (for {b['speed_mps']:g} m/s): hip-angle |SI| "
                         f"{fmt(b['hip_angle_si_percent'])}, knee-angle |SI| {fmt(b['knee_angle_si_percent'])}"
                         for b in bad)
        msg = (f"params.allow_unsuitable: the capture is not suitable for the robot ({what}); the GSE paper's rule "
               f"needs a hip-angle |SI| below {HIP_SI_LIMIT_PERCENT:g} % and a knee-angle |SI| of at most "
               f"{KNEE_SI_LIMIT_PERCENT:g} %. Pass allow_unsuitable=true to replay it anyway (the run is marked).")
        limits = {"hip_angle_si_percent_below": HIP_SI_LIMIT_PERCENT,
                  "knee_angle_si_percent_at_most": KNEE_SI_LIMIT_PERCENT}
        raise Unsuitable(msg, fields=[(("params", "allow_unsuitable"), msg, {**b, "limits": limits}) for b in bad])


register(JobKind("simulate", "long", SimulateParams, "workers.kinds.simulate:run", min_role="clinician",
                 description="The PTSR replays a subject's pelvic trajectory dragging a hip prosthesis on a treadmill.",
                 check=_check_simulate))

register(JobKind("simulate_batch", "long", SimulateBatchParams, "workers.kinds.simulate:run_batch",
                 min_role="clinician",
                 description="Several runs of one prosthesis and speed (a study's ablation or sensitivity draws); "
                             "compact metrics only, no trials stored.",
                 check=lambda db, p: _check_subject_prosthesis(db, p.subject, [p.prosthesis], "prosthesis")))


class SensitivityOption(Params):
    samples: int = Field(ge=1, le=2000, description="draws of the uncertain rig parameters")
    method: Literal["lhs", "sobol"] = Field(default="lhs", description="Latin hypercube or scrambled Sobol")
    seed: int | None = Field(default=None, ge=0, le=2**31 - 1, description="seed of the draws (default: the study's)")
    batch_size: int = Field(default=25, ge=1, le=1000, description="runs per child job")


class OslModels(Params):
    equilibrium: int = Field(ge=1, le=MAX_ID, description="equilibrium model id")
    impedance: int = Field(ge=1, le=MAX_ID, description="impedance model id")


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
    allow_unsuitable: bool = Field(default=False, description="replay captures that fail the paper's suitability rule "
                                                              "(each run is marked unsuitable_capture)")
    reference: str | None = Field(default=None, min_length=1, max_length=64,
                                  description="normative reference every run is read against (default: the published one of each speed's class)")
    ann_parts: list[AnnPart] | None = Field(default=None, max_length=3,
                                            description="ANN parts of the grid's ANN runs (default all three)")
    ablation: bool = Field(default=False, description="add ANN runs with each part alone and in pairs (network, "
                                                      "observer, force_feedforward) and their error reductions")
    sensitivity: SensitivityOption | None = Field(default=None, description='rerun the grid with the uncertain rig '
                                                  'parameters drawn within their ranges, e.g. {"samples": 200}, '
                                                  'and rank the prostheses')
    osl_models: list[OslModels] = Field(default_factory=list, max_length=5,
                                        description='OSL knee–ankle arms driven by trained models, e.g. '
                                                    '[{"equilibrium": 3, "impedance": 4}]: each pair adds runs at '
                                                    'every speed and controller beside the prostheses')

    @model_validator(mode="after")
    def _ranges(self):
        _unique_parts(self.ann_parts)
        pairs = [(m.equilibrium, m.impedance) for m in self.osl_models]
        if len(set(pairs)) != len(pairs):
            raise ValueError("osl_models must not repeat a pair")
        bad = [v for v in self.speeds_mps if not 0.1 <= v <= 2.5]
        if bad:
            raise ValueError(f"speeds_mps must lie in 0.1–2.5 m/s (got {bad})")
        if len(set(self.prostheses)) != len(self.prostheses) or len(set(self.speeds_mps)) != len(self.speeds_mps):
            raise ValueError("prostheses and speeds_mps must not repeat")
        return self


def _check_study(db: Any, p: StudyParams) -> None:
    from backend.services import job_data
    from backend.services.references import check_reference_id

    _check_subject_prosthesis(db, p.subject, p.prostheses, "prostheses", ("hip",) + SOCKET_COMPONENTS)
    if p.ablation or p.sensitivity is not None:
        legs = [s for s in p.prostheses if job_data.prosthesis_component(db, s) != "hip"] \
            + (["osl-knee-ankle (osl_models)"] if p.osl_models else [])
        if legs:
            what = "ablation" if p.ablation else "sensitivity"
            raise _problem(what, f"{what} studies the ANN's parts and the rig's uncertainty on hip prostheses; "
                                 f"{', '.join(legs)} {'is' if len(legs) == 1 else 'are'} not a hip prosthesis")
    captures = _replayed_captures(db, p.subject, [(v, None) for v in p.speeds_mps])
    for slug in dict.fromkeys(p.prostheses + (["osl-knee-ankle"] if p.osl_models else [])):
        _check_socket_capture(db, slug, captures)
    if p.osl_models:
        _check_subject_prosthesis(db, p.subject, ["osl-knee-ankle"], "osl_models", ("knee-ankle",))
        for i, m in enumerate(p.osl_models):
            _check_model(db, m.equilibrium, f"osl_models.{i}.equilibrium", "equilibrium")
            _check_model(db, m.impedance, f"osl_models.{i}.impedance", "impedance")
    check_reference_id(db, p.reference)
    if not p.allow_unsuitable:
        _check_suitable(captures)
    _check_duration(p.duration_s, captures)


register(JobKind("study", "long", StudyParams, "workers.kinds.study:run", min_role="clinician",
                 description="The paper's grid: prostheses × speeds × controllers, with its tables.",
                 check=_check_study))


# --- OSL-DNN: train, evaluate, bypass, export -------------------------------------------------

class TrainParams(Params):
    network: Literal["equilibrium", "impedance"]
    benchmark: int | None = Field(default=None, ge=1, le=MAX_ID, description="the imported benchmark (default: the newest)")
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
    from backend.services import job_data

    if p.benchmark is not None:
        if job_data.benchmark(db, p.benchmark) is None:
            raise _problem("benchmark", f"benchmark {p.benchmark} does not exist")
    elif not job_data.any_benchmark(db):
        raise _problem("benchmark", "no benchmark has been imported yet (gse import camargo PATH)")
    if p.subjects and p.holdout_subjects and set(p.subjects) & set(p.holdout_subjects):
        raise _problem("holdout_subjects", "a subject cannot be both trained on and held out")


register(JobKind("train", "long", TrainParams, "workers.kinds.osl:train", min_role="researcher",
                 description="Train the equilibrium-angle or impedance LSTM on a benchmark.", check=_check_benchmark))


def _check_model(db: Any, model_id: int, field: str, kind: str | None = None) -> None:
    from backend.services import job_data

    m = job_data.model(db, model_id)
    if m is None:
        raise _problem(field, f"model {model_id} does not exist")
    if kind is not None and m.kind != kind:
        raise _problem(field, f"model {model_id} is an {m.kind} model; {field} needs an {kind} model")
    if kind is not None:
        _check_model_channels(m, field)


def _check_model_channels(m: Any, field: str) -> None:
    """A model drives the OSL only on the channels its network reads (eq. 6 inputs, Table I outputs):
    one trained or restored with other channels is refused, naming them."""
    from gse.osl.conversion import NETWORK_CHANNELS, WINDOW

    want_in, want_out = NETWORK_CHANNELS[m.kind]
    arch = m.architecture or {}
    ins, outs = list(arch.get("inputs") or []), list(arch.get("outputs") or [])
    if ins and ins != list(want_in):
        extra = [c for c in ins if c not in want_in]
        raise _problem(field, f"model {m.id} was trained on the channels {', '.join(ins)}; an {m.kind} model on the "
                              f"OSL reads {', '.join(want_in)}"
                              + (f" (the rig's OSL has no {', '.join(extra)} sensor)" if extra else ""))
    if outs and outs != list(want_out):
        raise _problem(field, f"model {m.id} predicts {', '.join(outs)}; an {m.kind} model on the OSL must predict "
                              f"{', '.join(want_out)}")
    if arch.get("window") not in (None, WINDOW):
        raise _problem(field, f"model {m.id} reads windows of {arch['window']} samples; the OSL's predictor streams "
                              f"windows of {WINDOW}")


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
        from backend.services import job_data

        t = job_data.trial(db, p.trial)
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
