"""The dashboard pages (server-rendered Jinja2; the pages' JavaScript calls ``/api/v1`` for
everything that changes something, with the session's CSRF token).

What a role may not do is not offered: forms and buttons are rendered only for roles the API
would accept them from.
"""

from __future__ import annotations

import datetime as dt
import functools
import json
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Form, Query, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response
from fastapi.templating import Jinja2Templates
from sqlalchemy import func, select
from sqlalchemy.orm import selectinload

from backend.auth import SESSION_COOKIE, SessionDep, audit, check_login, clear_session_cookies, end_session, \
    set_session_cookies, start_session
from backend.db.models import Benchmark, Job, Prosthesis, Subject, TrainedModel, Trial, User
from backend.errors import Problem
from backend.routers.common import IdPath, ReleasingRoute
from backend.routers.models import model_document
from backend.services import jobs as job_service
from backend.services.trials import trial_document
from frontend import data, panels, safety
from frontend.session import PageViewer, safe_next

HERE = Path(__file__).resolve().parent
templates = Jinja2Templates(directory=HERE / "templates")
router = APIRouter(route_class=ReleasingRoute, include_in_schema=False)

# Job kinds the dashboard offers forms for, in this order (noop only to admins, to check a worker).
DASHBOARD_KINDS = ("simulate", "study", "train", "evaluate", "bypass", "export", "analyze", "import")
KIND_TITLES = {"simulate": "Simulate a test run", "study": "Study (prostheses × speeds × controllers)",
               "train": "Train an OSL-DNN network", "evaluate": "Evaluate a model", "bypass": "Bypass test (OSL leg)",
               "export": "Export a model (ONNX, TorchScript)", "analyze": "Analyse a trial", "import": "Import data",
               "noop": "No-op (checks that a worker runs)"}
THREE_D_STREAMS = ("pelvis_position", "markers", "robot_joint_positions", "cop_left", "cop_right")
STATUS_LABEL = {"queued": "queued", "running": "running", "succeeded": "succeeded", "failed": "failed",
                "cancelled": "cancelled"}


# --- template helpers ---------------------------------------------------------------------------

def _num(v: Any, digits: int = 1, unit: str = "") -> str:
    if v is None or v == "":
        return "–"
    if isinstance(v, int) and not isinstance(v, bool) and digits > 2:  # counts stay counts
        return f"{v} {unit}".strip()
    try:
        s = f"{float(v):.{digits}f}"
    except (TypeError, ValueError):
        return str(v)
    return f"{s} {unit}".strip()


def _when(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, str):
        try:
            v = dt.datetime.fromisoformat(v)
        except ValueError:
            return v
    return v.strftime("%Y-%m-%d %H:%M")


def _pval(v: Any) -> str:
    if v is None:
        return "–"
    try:
        v = float(v)
    except (TypeError, ValueError):
        return str(v)
    return "< 0.0001" if v < 1e-4 else f"{v:.4f}"


PARAM_LABELS = {"speed_mps": "Speed (m/s)", "speeds_mps": "Speeds (m/s)", "duration_s": "Duration (s)",
                "controller": "Controller", "controllers": "Controllers", "prosthesis": "Prosthesis",
                "prostheses": "Prostheses", "subject": "Subject", "trial": "Trial", "seed": "Seed",
                "knee_free": "Free knee (3R60)", "model": "Model", "epochs": "Epochs", "max_windows": "Max windows",
                "holdout_subjects": "Held-out subjects", "benchmark": "Benchmark"}


def _param_value(v: Any, names: dict[str, str] | None = None) -> str:
    names = names or {}
    if v is None:
        return "default"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (list, tuple)):
        return ", ".join(_param_value(x, names) for x in v)
    if isinstance(v, str):
        return names.get(v) or data.CONTROLLER_LABELS.get(v) or v
    if isinstance(v, dict):
        return json.dumps(v)
    return f"{v:g}" if isinstance(v, float) else str(v)


templates.env.filters["num"] = _num
templates.env.filters["pval"] = _pval
templates.env.filters["param_value"] = _param_value
templates.env.globals["param_label"] = lambda k: PARAM_LABELS.get(k, k.replace("_", " ").capitalize())
templates.env.globals["kind_title"] = lambda k: KIND_TITLES.get(k, k)


@functools.lru_cache(maxsize=1)
def _catalogue_names() -> dict[str, str]:
    from gse.catalogue import prostheses

    return {p["slug"]: p["name"] for p in prostheses()}


def job_what(j: dict) -> str:
    """What a job does, in a clinician's words: a simulation by its grid cell ("Helix3D · 1.0 m/s · ANN
    control"), a study by its grid, a training by its network; other kinds by their title."""
    names = _catalogue_names()
    p, kind = j.get("params") or {}, j.get("kind")
    name = lambda slug: names.get(slug, slug)  # noqa: E731
    try:
        if kind == "simulate":
            parts = [name(p.get("prosthesis", "otto-7e7")), _num(float(p.get("speed_mps", 1.0)), 1, "m/s"),
                     data.controller_name(p.get("controller", "position"))]
            if p.get("model_equilibrium"):
                parts.append(f"models {p['model_equilibrium']} & {p.get('model_impedance')}")
            if p.get("ann_parts") is not None:
                parts.append("ANN parts: " + (", ".join(p["ann_parts"]) or "none"))
            return "Test run: " + " · ".join(parts) + (f" · subject {p['subject']}" if p.get("subject") else "")
        if kind == "simulate_batch":
            return (f"Batch of {len(p.get('variants') or [])} runs: {name(p.get('prosthesis', 'otto-7e7'))} · "
                    f"{_num(float(p.get('speed_mps', 1.0)), 1, 'm/s')}")
        if kind == "study":
            pros = p.get("prostheses") or ["otto-7e7", "helix-3d", "rcm-hdp"]
            arms = len(pros) + len(p.get("osl_models") or [])
            return (f"Study of {p.get('subject', '?')}: {arms} prosthes{'is' if arms == 1 else 'es'} × "
                    f"{len(p.get('speeds_mps') or [0.5, 1.0, 1.2])} speeds × {len(p.get('controllers') or [1, 2])} "
                    f"controllers")
        if kind == "train":
            return f"Train the {p.get('network', '?')} network"
    except (TypeError, ValueError):
        pass
    return KIND_TITLES.get(kind, kind)


templates.env.globals["job_what"] = job_what
templates.env.filters["when"] = _when
templates.env.filters["json_script"] = safety.json_script  # the only way to put JSON in a <script>
templates.env.filters["tojson"] = safety.json_text  # a plain string: autoescaped in attributes and text
templates.env.globals["csp_nonce"] = safety.template_nonce
templates.env.globals["controller_name"] = data.controller_name
templates.env.globals["parameter_label"] = lambda p: data.PARAMETER_LABELS.get(p, p)


def render(request: Request, name: str, viewer, status_code: int = 200, **ctx) -> HTMLResponse:
    return templates.TemplateResponse(request, name, {"viewer": viewer, **ctx}, status_code=status_code)


def _trial(db, trial_id: int) -> Trial:
    t = db.get(Trial, trial_id, options=[selectinload(Trial.files), selectinload(Trial.streams),
                                         selectinload(Trial.subject), selectinload(Trial.prosthesis)])
    if t is None:
        raise Problem(404, f"trial {trial_id} does not exist")
    return t


# --- login / logout -----------------------------------------------------------------------------

LOGIN_CSRF_COOKIE = "gse_login_csrf"


def _login_form(request: Request, status_code: int = 200, headers=None, **ctx) -> HTMLResponse:
    """The login page with a fresh login-CSRF token, in the form and in a SameSite=Strict cookie
    (double submit): another site cannot log a browser in to an account of its choosing."""
    import secrets

    token = secrets.token_urlsafe(24)
    resp = templates.TemplateResponse(request, "login.html", {"viewer": None, "error": None, "login_csrf": token, **ctx},
                                      status_code=status_code, headers=headers)
    resp.set_cookie(LOGIN_CSRF_COOKIE, token, httponly=True, samesite="strict", path="/login", max_age=3600,
                    secure=request.url.scheme == "https")
    return resp


@router.get("/login")
def login_page(request: Request, next: str = ""):
    return _login_form(request, next=safe_next(next))


@router.post("/login")
def login_submit(request: Request, db: SessionDep, email: Annotated[str, Form(max_length=320)],
                 password: Annotated[str, Form(max_length=1000)], next: Annotated[str, Form(max_length=2000)] = "/",
                 login_csrf: Annotated[str, Form(max_length=200)] = ""):
    import hmac

    cookie = request.cookies.get(LOGIN_CSRF_COOKIE, "")
    if not login_csrf or not cookie or not hmac.compare_digest(login_csrf, cookie):
        return _login_form(request, status_code=403, next=safe_next(next), email=email.strip().lower(),
                           error="The login form had expired or came from another site; please log in again.")
    from backend.auth import client_ip, refused
    from backend.services.users import NotAuthenticated, log_in

    try:  # the API's login (backend.services.users.log_in), answered with the form
        done = log_in(db, email, password, ip=client_ip(request), via="dashboard")
    except NotAuthenticated as exc:
        p = refused(exc)
        text = "Wrong e-mail or password." if p.status == 401 else f"Too many failed logins: {p.detail}."
        return _login_form(request, status_code=p.status, headers=p.headers, next=safe_next(next), error=text,
                           email=email.strip().lower())
    resp = RedirectResponse(safe_next(next), status_code=303)
    set_session_cookies(resp, done.cookie, done.csrf)
    return resp


@router.post("/logout")
def logout(request: Request, db: SessionDep, viewer: PageViewer, csrf_token: Annotated[str, Form(max_length=200)] = ""):
    import hmac

    if not hmac.compare_digest(csrf_token, viewer.csrf):
        raise Problem(403, "missing or wrong CSRF token")
    raw = request.cookies.get(SESSION_COOKIE)
    if raw:
        end_session(db, raw)
    audit(db, viewer.user, "logout", "user", viewer.user.id, {"via": "dashboard"}, request)
    db.commit()
    resp = RedirectResponse("/login", status_code=303)
    clear_session_cookies(resp)
    return resp


# --- home -------------------------------------------------------------------------------------------

def _captures_by_subject(db) -> list[dict]:
    """The lab's subjects that have captures, each with its captures by speed (the way in to a trial)."""
    rows: dict[int, dict] = {}
    for t in db.scalars(select(Trial).where(Trial.source == "capture").options(selectinload(Trial.subject))
                        .order_by(Trial.speed_mps, Trial.id)):
        entry = rows.setdefault(t.subject_id, {"subject": t.subject, "captures": []})
        entry["captures"].append(t)
    return sorted(rows.values(), key=lambda e: (e["subject"].group != "amputee", e["subject"].code))


def _latest_study(db) -> Job | None:
    return db.scalar(select(Job).where(Job.kind == "study", Job.status == "succeeded").order_by(Job.id.desc()).limit(1))


@router.get("/")
def home(request: Request, db: SessionDep, viewer: PageViewer):
    trials = [trial_document(db, t) for t in db.scalars(
        select(Trial).where(Trial.source != "benchmark")
        .options(selectinload(Trial.files), selectinload(Trial.streams), selectinload(Trial.subject),
                 selectinload(Trial.prosthesis)).order_by(Trial.id.desc()).limit(10))]
    jobs = [job_service.job_document(db, j, with_result=False)
            for j in db.scalars(select(Job).where(Job.parent_id.is_(None)).order_by(Job.id.desc()).limit(10))]
    running = [job_service.job_document(db, j, with_result=False)
               for j in db.scalars(select(Job).where(Job.status.in_(("queued", "running")))
                                   .order_by(Job.id.desc()).limit(20))]
    counts = {"subjects": db.scalar(select(func.count()).select_from(Subject)),
              "trials": db.scalar(select(func.count()).select_from(Trial).where(Trial.source != "benchmark")),
              "simulated": db.scalar(select(func.count()).select_from(Trial).where(Trial.source == "simulated")),
              "models": db.scalar(select(func.count()).select_from(TrainedModel))}
    study = _latest_study(db)
    return render(request, "home.html", viewer, trials=trials, jobs=jobs, running=running, counts=counts,
                  names=_prosthesis_names(db), by_subject=_captures_by_subject(db), study=study,
                  study_doc=job_service.job_document(db, study, with_result=False) if study else None)


def _prosthesis_names(db) -> dict[str, str]:
    return {p.slug: p.name for p in db.scalars(select(Prosthesis))}


# --- subjects ----------------------------------------------------------------------------------------

@router.get("/subjects")
def subjects_page(request: Request, db: SessionDep, viewer: PageViewer):
    counts = dict(db.execute(select(Trial.subject_id, func.count(Trial.id)).group_by(Trial.subject_id)).all())
    captured = set(db.scalars(select(Trial.subject_id).where(Trial.source == "capture").distinct()))
    rows, benchmark_rows = [], []
    for s in db.scalars(select(Subject).order_by(Subject.code)):
        row = {"subject": s, "trials": counts.get(s.id, 0), "symmetry": data.subject_symmetry(db, s)}
        (rows if s.id in captured or not counts.get(s.id) else benchmark_rows).append(row)
    rows.sort(key=lambda r: (r["subject"].group != "amputee", r["subject"].code))
    return render(request, "subjects.html", viewer, rows=rows, benchmark_rows=benchmark_rows)


def simulated_grid(runs: list[data.Run]) -> dict[str, Any]:
    """Rows: speeds; columns: prostheses; cells: the newest run of each controller."""
    names: list[str] = []
    for r in runs:
        if r.prosthesis_name not in names:
            names.append(r.prosthesis_name)
    cells: dict[tuple, list] = {}
    for r in runs:
        if r.trial is not None:
            cells.setdefault((round(r.speed_mps, 2), r.prosthesis_name), []).append(r)
    for v in cells.values():
        v.sort(key=lambda r: r.controller != "ann")
    return {"speeds": data.speeds(runs), "prostheses": names, "cells": cells}


@router.get("/subjects/{subject_id}")
def subject_page(subject_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    from frontend.figures import si_figure

    s = db.get(Subject, subject_id)
    if s is None:
        raise Problem(404, f"subject {subject_id} does not exist")
    stmt = (select(Trial).where(Trial.subject_id == s.id, Trial.source != "simulated")
            .options(selectinload(Trial.files), selectinload(Trial.streams), selectinload(Trial.subject),
                     selectinload(Trial.prosthesis)).order_by(Trial.source, Trial.speed_mps, Trial.id))
    trials = [trial_document(db, t) for t in db.scalars(stmt)]
    hips = [h.slug for h in _prostheses(db, "hip")]
    runs = data.latest_runs(db, hips, None, s.code)
    n_simulated = db.scalar(select(func.count()).select_from(Trial).where(Trial.subject_id == s.id,
                                                                           Trial.source == "simulated")) or 0
    sym = data.subject_symmetry(db, s)
    figs = []
    if sym["rows"]:
        figs.append(si_figure("subject-si", f"Symmetry index of {s.code}'s captures (Fig. 10)",
                              [(f"{s.code}, mean over {sym['n_trials']} capture(s)", sym["rows"])]))
    return render(request, "subject.html", viewer, subject=s, trials=trials, symmetry=sym, figures=figs,
                  prostheses=_prostheses(db), names=_prosthesis_names(db), grid=simulated_grid(runs),
                  n_simulated=n_simulated)


def _prostheses(db, component: str | None = None) -> list[Prosthesis]:
    stmt = select(Prosthesis).order_by(Prosthesis.id)
    if component:
        stmt = stmt.where(Prosthesis.component == component)
    return list(db.scalars(stmt))


def _upload_subjects(db) -> list[Subject]:
    """Subjects for the upload form: those with captures (the lab's own) first, benchmark subjects last."""
    captured = set(db.scalars(select(Trial.subject_id).where(Trial.source == "capture").distinct()))
    only_benchmark = set(db.scalars(select(Trial.subject_id).where(Trial.source == "benchmark").distinct())) - captured
    return sorted(db.scalars(select(Subject)), key=lambda s: (s.id in only_benchmark, s.id not in captured, s.code))


# --- prostheses -----------------------------------------------------------------------------------

@router.get("/prostheses")
def prostheses_page(request: Request, db: SessionDep, viewer: PageViewer):
    items = _prostheses(db)
    simulated = dict(db.execute(select(Prosthesis.slug, func.count(Trial.id)).join(Trial, Trial.prosthesis_id == Prosthesis.id)
                                .where(Trial.source == "simulated").group_by(Prosthesis.slug)).all())
    speeds = sorted({round(v, 2) for v in db.scalars(select(Trial.speed_mps).where(Trial.source == "simulated")
                                                      .distinct()) if v is not None})
    return render(request, "prostheses.html", viewer, items=items, simulated=simulated, speeds=speeds)


@router.get("/prostheses/compare")
def compare_page(request: Request, db: SessionDep, viewer: PageViewer,
                 p: Annotated[list[str], Query(max_length=10)] = [],
                 controller: Annotated[str, Query(max_length=20)] = "ann",
                 subject: Annotated[str, Query(max_length=32)] = "",
                 speed: Annotated[str, Query(max_length=12)] = ""):
    from frontend import cache

    version = cache.data_version(db)
    hips = _prostheses(db, "hip")
    chosen = [s for s in p if any(h.slug == s for h in hips)] or [h.slug for h in hips]
    chosen = [h.slug for h in hips if h.slug in chosen]  # catalogue order
    all_runs = data.latest_runs(db, chosen, None, subject or None)
    all_speeds = data.speeds(all_runs)
    try:
        sp = round(float(speed), 2) if speed else None
    except ValueError:
        sp = None
    if sp is not None and sp not in all_speeds:
        sp = None
    runs = [r for r in all_runs if sp is None or round(r.speed_mps, 2) == sp]
    ctrl = controller if controller in ("ann", "position") else "ann"
    figs = []
    if runs:
        key = ("compare", tuple(r.trial.id for r in runs if r.trial), ctrl)
        figs = cache.figures(version, key, lambda: panels.grid_figures(db, runs, ctrl))
    subjects = list(db.scalars(select(Subject.code).where(Subject.id.in_(
        select(Trial.subject_id).where(Trial.source == "simulated"))).order_by(Subject.code)))
    legs = panels.leg_rows(data.latest_leg_runs(db, subject or None, sp), _prosthesis_names(db))
    return render(request, "compare.html", viewer, hips=hips, chosen=chosen, controller=ctrl, subject=subject, legs=legs,
                  subjects=subjects, runs=runs, figures=figs, table=panels.interface_table(runs, ctrl),
                  si_rows=panels.si_table(runs, ctrl), reductions=panels.reductions(runs),
                  paper=panels.PAPER_REDUCTION_1MPS, speeds=all_speeds, speed=sp,
                  names={h.slug: h.name for h in hips})


# --- trials ------------------------------------------------------------------------------------------

@router.get("/trials")
def trials_page(request: Request, db: SessionDep, viewer: PageViewer,
                subject_id: Annotated[str, Query(max_length=12)] = "",
                prosthesis: Annotated[str, Query(max_length=64)] = "",
                source: Annotated[str, Query(max_length=20)] = "",
                controller: Annotated[str, Query(max_length=20)] = "",
                speed_mps: Annotated[str, Query(max_length=12)] = "",
                offset: Annotated[int, Query(ge=0, le=2_147_483_647)] = 0):
    stmt = (select(Trial).options(selectinload(Trial.files), selectinload(Trial.streams), selectinload(Trial.subject),
                                  selectinload(Trial.prosthesis)).order_by(Trial.id.desc()))
    filters = {"subject_id": subject_id, "prosthesis": prosthesis, "source": source, "controller": controller,
               "speed_mps": speed_mps}
    if subject_id.isdigit():
        stmt = stmt.where(Trial.subject_id == int(subject_id))
    if prosthesis:
        stmt = stmt.join(Prosthesis, Prosthesis.id == Trial.prosthesis_id).where(Prosthesis.slug == prosthesis)
    if source in ("capture", "simulated", "benchmark"):
        stmt = stmt.where(Trial.source == source)
    elif source != "all":
        stmt = stmt.where(Trial.source != "benchmark")  # benchmark trials are training data, shown on request
    if controller in ("ann", "position"):
        stmt = stmt.where(Trial.controller == controller)
    try:
        sp = float(speed_mps) if speed_mps else None
    except ValueError:
        sp = None
    if sp is not None:
        stmt = stmt.where(Trial.speed_mps.between(sp - 1e-6, sp + 1e-6))
    total = db.scalar(select(func.count()).select_from(stmt.order_by(None).subquery())) or 0
    items = [trial_document(db, t) for t in db.scalars(stmt.limit(50).offset(offset))]
    n_benchmark = 0 if source in ("all", "benchmark") else (db.scalar(
        select(func.count()).select_from(Trial).where(Trial.source == "benchmark")) or 0)
    return render(request, "trials.html", viewer, items=items, total=total, offset=offset, filters=filters,
                  subjects=_upload_subjects(db), prostheses=_prostheses(db), names=_prosthesis_names(db),
                  n_benchmark=n_benchmark)


def _related(db, t: Trial) -> dict[str, Any]:
    """Where a trial sits: the capture a simulated run replays, its study, its twin under the other
    controller; for a capture, the simulated runs that replay it."""
    out: dict[str, Any] = {"capture": None, "study": None, "twin": None, "replays": None}
    if t.source == "simulated":
        cid = (t.meta or {}).get("capture_trial_id")
        out["capture"] = db.get(Trial, cid, options=[selectinload(Trial.subject)]) if cid else None
        producer = db.get(Job, t.produced_by_job_id) if t.produced_by_job_id else None
        if producer is not None and producer.parent_id is not None:
            parent = db.get(Job, producer.parent_id)
            out["study"] = parent if parent is not None and parent.kind == "study" else None
        if t.prosthesis is not None and t.speed_mps is not None:
            other = "position" if t.controller == "ann" else "ann"
            out["twin"] = db.scalar(
                select(Trial).where(Trial.source == "simulated", Trial.subject_id == t.subject_id,
                                    Trial.prosthesis_id == t.prosthesis_id, Trial.controller == other,
                                    Trial.speed_mps.between(t.speed_mps - 1e-6, t.speed_mps + 1e-6))
                .order_by(Trial.id.desc()).limit(1))
    elif t.source == "capture":
        names = _prosthesis_names(db)
        replays = [r for r in db.scalars(select(Trial).where(Trial.source == "simulated", Trial.subject_id == t.subject_id)
                                         .options(selectinload(Trial.subject), selectinload(Trial.prosthesis))
                                         .order_by(Trial.id.desc()))
                   if (r.meta or {}).get("capture_trial_id") == t.id]
        seen: dict[tuple, data.Run] = {}
        for r in replays:
            seen.setdefault((r.prosthesis.slug if r.prosthesis else "", r.controller), data._run_from_trial(r, names))
        order = {p.slug: i for i, p in enumerate(_prostheses(db, "hip"))}
        runs = sorted(seen.values(), key=lambda r: (order.get(r.prosthesis, 99), r.controller != "ann"))
        out["replays"] = simulated_grid(runs) if runs else None
    return out


@router.get("/trials/{trial_id}")
def trial_page(trial_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    from frontend import cache

    version = cache.data_version(db)
    t = _trial(db, trial_id)
    doc = trial_document(db, t)
    pending = None
    if t.analysis is None and t.analysis_job_id is not None:
        job = db.get(Job, t.analysis_job_id)
        if job is not None and job.status in ("queued", "running", "failed"):
            pending = job_service.job_document(db, job, with_result=False)
    figs = cache.figures(version, ("trial", t.id), lambda: panels.trial_figures(db, t))
    producer = db.get(Job, t.produced_by_job_id) if t.produced_by_job_id else None
    return render(request, "trial.html", viewer, trial=t, doc=doc, analysis=t.analysis, pending=pending,
                  figures=figs, summary=(t.meta or {}).get("summary") or {}, producer=producer,
                  prosthetic_side=data.prosthetic_side(t), bypass=panels.bypass_result(db, t),
                  has_3d=any(s.name in THREE_D_STREAMS for s in t.streams), related=_related(db, t),
                  marks=panels.trial_marks(db, t))


@router.get("/trials/{trial_id}/report.html")
def trial_report(trial_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    from frontend.reports import trial_report_html

    t = _trial(db, trial_id)
    html = trial_report_html(db, t, viewer.user)
    audit(db, viewer.user, "export", "trial_report", t.id, {}, request)
    db.commit()
    return Response(html, media_type="text/html; charset=utf-8",
                    headers={"Content-Disposition": f'attachment; filename="trial-{t.id}-report.html"'})


# --- jobs ----------------------------------------------------------------------------------------------

def _kinds_for(viewer) -> list[dict]:
    from backend.auth import role_at_least

    docs = {k["kind"]: k for k in job_service.kinds_document()}
    order = list(DASHBOARD_KINDS) + (["noop"] if viewer.can("admin") else [])
    return [{**docs[k], "title": KIND_TITLES.get(k, k)} for k in order
            if k in docs and role_at_least(viewer.role, docs[k]["min_role"])]


@router.get("/jobs")
def jobs_page(request: Request, db: SessionDep, viewer: PageViewer,
              status: Annotated[str, Query(max_length=20)] = "", kind: Annotated[str, Query(max_length=32)] = "",
              offset: Annotated[int, Query(ge=0, le=2_147_483_647)] = 0):
    stmt = select(Job).where(Job.parent_id.is_(None)).order_by(Job.id.desc())
    if status in STATUS_LABEL:
        stmt = stmt.where(Job.status == status)
    if kind:
        stmt = stmt.where(Job.kind == kind)
    total = db.scalar(select(func.count()).select_from(stmt.order_by(None).subquery())) or 0
    items = [job_service.job_document(db, j, with_result=False) for j in db.scalars(stmt.limit(50).offset(offset))]
    return render(request, "jobs.html", viewer, items=items, total=total, offset=offset, status=status, kind=kind,
                  kinds=_kinds_for(viewer), all_kinds=sorted(k["kind"] for k in job_service.kinds_document()))


def _reference_options(db) -> list[dict]:
    from backend.services.references import list_references

    return [{"value": r["id"], "label": f"{r['name']} ({r['id']})"} for r in list_references(db)]


@router.get("/jobs/new")
def job_new_page(request: Request, db: SessionDep, viewer: PageViewer, kind: Annotated[str, Query(max_length=32)] = "",
                 prefill: Annotated[str, Query(max_length=4000)] = ""):
    kinds = _kinds_for(viewer)
    if not kinds:
        raise Problem(403, f"your role ({viewer.role}) cannot submit jobs")
    chosen = kind if any(k["kind"] == kind for k in kinds) else kinds[0]["kind"]
    try:
        values = json.loads(prefill) if prefill else {}
    except ValueError:
        values = {}
    models = list(db.scalars(select(TrainedModel).order_by(TrainedModel.id.desc()).limit(300)))
    options = {
        "subjects": [{"value": s.code, "label": f"{s.code} ({s.group}{', ' + s.amputation if s.amputation != 'none' else ''})"}
                     for s in db.scalars(select(Subject).order_by(Subject.code))],
        "capture_subjects": [{"value": s.code, "label": f"{s.code} ({s.group}{', ' + s.amputation if s.amputation != 'none' else ''})"}
                             for s in db.scalars(select(Subject).where(Subject.id.in_(
                                 select(Trial.subject_id).where(Trial.source == "capture"))).order_by(Subject.code))],
        "hips": [{"value": p.slug, "label": p.name} for p in _prostheses(db, "hip")],
        # simulate also takes knees, the OSL knee–ankle and a foot alone (issue 14)
        "rig_prostheses": [{"value": p.slug, "label": f"{p.name} ({p.component})"}
                           for c in ("hip", "knee", "knee-ankle", "foot") for p in _prostheses(db, c)],
        "captures": [{"value": t.id, "label": f"trial {t.id}: {t.subject.code}, {t.speed_mps or '?'} m/s"}
                     for t in db.scalars(select(Trial).where(Trial.source == "capture")
                                         .options(selectinload(Trial.subject)).order_by(Trial.id.desc()).limit(300))],
        "trials": [{"value": t.id, "label": f"trial {t.id}: {t.subject.code}, {t.source}"}
                   for t in db.scalars(select(Trial).options(selectinload(Trial.subject)).order_by(Trial.id.desc()).limit(300))],
        "models": [{"value": m.id, "label": f"model {m.id}: {m.kind} network"} for m in models],
        "models_equilibrium": [{"value": m.id, "label": f"model {m.id}: equilibrium-angle network"}
                               for m in models if m.kind == "equilibrium"],
        "models_impedance": [{"value": m.id, "label": f"model {m.id}: impedance network"}
                             for m in models if m.kind == "impedance"],
        "benchmarks": [{"value": b.id, "label": f"benchmark {b.id}: {b.name}"} for b in db.scalars(select(Benchmark))],
        "references": _reference_options(db),
        "benchmark_subjects": [{"value": c, "label": c} for c in db.scalars(
            select(Subject.code).where(Subject.id.in_(select(Trial.subject_id).where(Trial.source == "benchmark")))
            .order_by(Subject.code))],
        "benchmark_trials": [{"value": t.id, "label": f"trial {t.id}: {t.subject.code}, {t.speed_mps or '?'} m/s"}
                             for t in db.scalars(select(Trial).where(Trial.source == "benchmark")
                                                 .options(selectinload(Trial.subject)).order_by(Trial.id).limit(500))],
    }
    return render(request, "job_new.html", viewer, kinds=kinds, chosen=chosen, options=options, prefill=values)


@router.get("/jobs/{job_id}")
def job_page(job_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    from backend.db.models import JobLog

    job = db.get(Job, job_id)
    if job is None:
        raise Problem(404, f"job {job_id} does not exist")
    doc = job_service.job_document(db, job)
    logs = list(db.scalars(select(JobLog).where(JobLog.job_id == job_id).order_by(JobLog.seq).limit(2000)))
    children = [job_service.job_document(db, c, with_result=False)
                for c in db.scalars(select(Job).where(Job.parent_id == job_id).order_by(Job.id))]
    may_cancel = job.status in ("queued", "running") and (job.submitted_by == viewer.user.id or viewer.can("researcher"))
    submitter = db.get(User, job.submitted_by).email if job.submitted_by and db.get(User, job.submitted_by) else "–"
    return render(request, "job.html", viewer, job=doc, logs=logs, children=children, may_cancel=may_cancel,
                  names=_prosthesis_names(db),
                  submitter=submitter, result_json=json.dumps(doc["result"], indent=2, default=str) if doc["result"] else "",
                  links=_result_links(doc))


def _result_links(doc: dict) -> list[tuple[str, str]]:
    r = doc.get("result") or {}
    links = []
    if r.get("trial_id"):
        links.append((f"/trials/{r['trial_id']}", f"simulated trial {r['trial_id']}"))
    if r.get("model_id"):
        links.append((f"/models/{r['model_id']}", f"model {r['model_id']}"))
    if doc["kind"] == "study" and doc["status"] == "succeeded":
        links.append((f"/studies/{doc['id']}", "study report"))
    if doc["kind"] == "analyze" and doc["params"].get("trial"):
        links.append((f"/trials/{doc['params']['trial']}", f"trial {doc['params']['trial']}"))
    return links


# --- models ------------------------------------------------------------------------------------------------

@router.get("/models")
def models_page(request: Request, db: SessionDep, viewer: PageViewer):
    from frontend.models_view import paper_comparison

    models = list(db.scalars(select(TrainedModel).options(selectinload(TrainedModel.artifacts))
                             .order_by(TrainedModel.id.desc()).limit(200)))
    items = [model_document(m) for m in models]
    n_benchmarks = db.scalar(select(func.count()).select_from(Benchmark)) or 0
    return render(request, "models.html", viewer, items=items, paper=paper_comparison(db, models) if models else [],
                  n_benchmarks=n_benchmarks)


@router.get("/models/{model_id}")
def model_page(model_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    from frontend.models_view import model_view

    m = db.get(TrainedModel, model_id, options=[selectinload(TrainedModel.artifacts)])
    if m is None:
        raise Problem(404, f"model {model_id} does not exist")
    doc = model_document(m)
    view = model_view(db, m, doc)
    return render(request, "model.html", viewer, model=doc, **view)


# --- studies ----------------------------------------------------------------------------------------------

@router.get("/studies")
def studies_page(request: Request, db: SessionDep, viewer: PageViewer):
    items = [job_service.job_document(db, j, with_result=True)
             for j in db.scalars(select(Job).where(Job.kind == "study").order_by(Job.id.desc()).limit(100))]
    return render(request, "studies.html", viewer, items=items, names=_prosthesis_names(db))


def _study(db, job_id: int) -> Job:
    job = db.get(Job, job_id)
    if job is None or job.kind != "study":
        raise Problem(404, f"study {job_id} does not exist")
    return job


def study_context(db, job: Job) -> dict:
    from frontend import cache

    version = cache.data_version(db)
    db.refresh(job)
    runs = panels.by_speed(data.study_runs(db, job)) if job.result else []
    figs = []
    if runs:
        key = ("study", job.id, tuple(r.trial.id for r in runs if r.trial))
        figs = cache.figures(version, key, lambda: panels.grid_figures(db, runs, "ann"))
    names = _prosthesis_names(db)
    params = job.params or {}
    return {"study": job_service.job_document(db, job), "runs": runs, "figures": figs,
            "table": panels.interface_table(runs, "ann"), "table_position": panels.interface_table(runs, "position"),
            "si_rows": panels.si_table(runs, "ann"), "si_rows_position": panels.si_table(runs, "position"),
            "reductions": panels.reductions(runs, job.result), "paper": panels.PAPER_REDUCTION_1MPS,
            "ablation": panels.ablation(job.result, names), "ranking": panels.ranking(job.result, names),
            "legs": panels.leg_comparison(job.result, names),
            "prosthesis_names": [names.get(x, x) for x in params.get("prostheses") or []], "prosthesis_label": names,
            "controller_names": [data.controller_name(c) for c in params.get("controllers") or []]}


@router.get("/studies/{job_id}")
def study_page(job_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    job = _study(db, job_id)
    return render(request, "study.html", viewer, **study_context(db, job))


@router.get("/studies/{job_id}/report.html")
def study_report(job_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    from frontend.reports import study_report_html

    job = _study(db, job_id)
    html = study_report_html(db, job, viewer.user)
    audit(db, viewer.user, "export", "study_report", job.id, {}, request)
    db.commit()
    return Response(html, media_type="text/html; charset=utf-8",
                    headers={"Content-Disposition": f'attachment; filename="study-{job.id}-report.html"'})
