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

from backend.auth import SESSION_COOKIE, SessionDep, audit, clear_session_cookies, end_session, set_session_cookies
from backend.errors import Problem
from backend.routes import IdPath, ReleasingRoute
from backend.services import dashboard
from backend.services import jobs as job_service
from backend.services.dashboard import JOB_STATUSES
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
STATUS_LABEL = {s: s for s in JOB_STATUSES}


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

@router.get("/")
def home(request: Request, db: SessionDep, viewer: PageViewer):
    return render(request, "home.html", viewer, **dashboard.home_document(db))


# --- subjects ----------------------------------------------------------------------------------------

@router.get("/subjects")
def subjects_page(request: Request, db: SessionDep, viewer: PageViewer):
    return render(request, "subjects.html", viewer, **dashboard.subjects_document(db))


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

    doc = dashboard.subject_document(db, subject_id)
    s, sym = doc["subject"], doc["symmetry"]
    figs = []
    if sym["rows"]:
        figs.append(si_figure("subject-si", f"Symmetry index of {s.code}'s captures (paper Fig. 10)",
                              [(f"{s.code}, mean over {sym['n_trials']} capture(s)", sym["rows"])]))
    return render(request, "subject.html", viewer, subject=s, trials=doc["trials"], symmetry=sym, figures=figs,
                  prostheses=doc["prostheses"], names=doc["names"], grid=simulated_grid(doc["runs"]),
                  n_simulated=doc["n_simulated"])


# --- prostheses -----------------------------------------------------------------------------------

@router.get("/prostheses")
def prostheses_page(request: Request, db: SessionDep, viewer: PageViewer):
    return render(request, "prostheses.html", viewer, **dashboard.prostheses_document(db))


def run_key(runs) -> tuple:
    """A grid's runs in a figure-cache key: each stored run's trial and the analysis its curves come from
    (a stored run's streams and summary never change; a new run is a new trial)."""
    return tuple((r.trial.id, r.trial.analysis_job_id) for r in runs if r.trial)


def compare_figures(db, wanted: list[str], subject: str | None, speed: str, controller: str) -> tuple[dict, list]:
    """The comparison page's document and its figures (from the figure cache; ``frontend.warm`` builds
    the default views ahead of the first visit through this same function). When runs arrived since
    the view's figures were built, those are answered (marked stale) while its own session rebuilds them."""
    from backend.services.common import session_scope
    from frontend import cache

    version = dashboard.grid_version(db)
    doc = dashboard.compare_document(db, wanted, subject, speed)
    runs = doc["runs"]
    figs = []
    if runs:
        key = ("compare", run_key(runs), controller)

        def rebuild() -> None:
            with session_scope() as own:
                compare_figures(own, wanted, subject, speed, controller)

        figs = cache.figures(version, key, lambda: panels.grid_figures(db, runs, controller),
                             view=("compare", tuple(wanted), subject, speed, controller), rebuild=rebuild)
    return doc, figs


@router.get("/prostheses/compare")
def compare_page(request: Request, db: SessionDep, viewer: PageViewer,
                 p: Annotated[list[str], Query(max_length=10)] = [],
                 controller: Annotated[str, Query(max_length=20)] = "ann",
                 subject: Annotated[str, Query(max_length=32)] = "",
                 speed: Annotated[str, Query(max_length=12)] = ""):
    ctrl = controller if controller in ("ann", "position") else "ann"
    doc, figs = compare_figures(db, p, subject or None, speed, ctrl)
    hips, runs = doc["hips"], doc["runs"]
    legs = panels.leg_rows(doc["leg_runs"], doc["names"])
    return render(request, "compare.html", viewer, hips=hips, chosen=doc["chosen"], controller=ctrl, subject=subject,
                  legs=legs, subjects=doc["subjects"], runs=runs, figures=figs, table=panels.interface_table(runs, ctrl),
                  si_rows=panels.si_table(runs, ctrl), reductions=panels.reductions(runs),
                  paper=panels.PAPER_REDUCTION_1MPS, speeds=doc["speeds"], speed=doc["speed"],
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
    filters = {"subject_id": subject_id, "prosthesis": prosthesis, "source": source, "controller": controller,
               "speed_mps": speed_mps}
    doc = dashboard.trials_document(db, **filters, offset=offset)
    return render(request, "trials.html", viewer, offset=offset, filters=filters, **doc)


@router.get("/trials/{trial_id}")
def trial_page(trial_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    from frontend import cache

    # a trial's figures depend on it, its analysis and what a grid's do (subjects, names, references):
    # not on the rest of the lab's data, which a running study changes with every run it stores
    version = dashboard.grid_version(db)
    page = dashboard.trial_page_document(db, trial_id)
    t, related = page["trial"], page["related"]
    runs = related.pop("replay_runs")
    related["replays"] = simulated_grid(runs) if runs else None
    from frontend.verdicts import trial_verdict

    verdict = trial_verdict(t, related.pop("siblings"), page["bypass"])
    # the analysis job is named when it is queued and writes its document when it succeeds: the key
    # changes with the job, with the document's arrival and with the job's state while it is pending
    pending = page["pending"]
    key = ("trial", t.id, t.analysis_job_id, bool(t.analysis), pending["status"] if pending else None)
    figs = cache.figures(version, key, lambda: panels.trial_figures(db, t, bypass=page["bypass"]))
    return render(request, "trial.html", viewer, trial=t, doc=page["doc"], analysis=t.analysis, pending=page["pending"],
                  figures=figs, summary=(t.meta or {}).get("summary") or {}, producer=page["producer"],
                  prosthetic_side=data.prosthetic_side(t), bypass=page["bypass"],
                  has_3d=any(s.name in THREE_D_STREAMS for s in t.streams), related=related,
                  marks=panels.trial_marks(db, t), page_verdict=verdict, stp=panels.spatiotemporal_table(db, t))


@router.get("/trials/{trial_id}/report.html")
def trial_report(trial_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    from frontend.reports import trial_report_html

    t = dashboard.trial_row(db, trial_id)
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
    doc = dashboard.jobs_document(db, status=status, kind=kind, offset=offset)
    return render(request, "jobs.html", viewer, items=doc["items"], total=doc["total"], offset=offset, status=status,
                  kind=kind, kinds=_kinds_for(viewer), all_kinds=sorted(k["kind"] for k in job_service.kinds_document()))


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
    return render(request, "job_new.html", viewer, kinds=kinds, chosen=chosen, options=dashboard.job_form_options(db),
                  prefill=values)


@router.get("/jobs/{job_id}")
def job_page(job_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    page = dashboard.job_page_document(db, job_id)
    doc = page["job"]
    may_cancel = doc["status"] in ("queued", "running") and (doc["submitted_by"] == viewer.user.id
                                                             or viewer.can("researcher"))
    return render(request, "job.html", viewer, job=doc, logs=page["logs"], children=page["children"],
                  may_cancel=may_cancel, names=page["names"], submitter=page["submitter"],
                  result_json=json.dumps(doc["result"], indent=2, default=str) if doc["result"] else "",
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

    doc = dashboard.models_document(db)
    return render(request, "models.html", viewer, items=doc["items"],
                  paper=paper_comparison(db, doc["models"]) if doc["models"] else [], n_benchmarks=doc["n_benchmarks"])


@router.get("/models/{model_id}")
def model_page(model_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    from backend.services.models import model_document
    from frontend.models_view import model_view

    m = dashboard.model_row(db, model_id)
    doc = model_document(m)
    view = model_view(db, m, doc)
    return render(request, "model.html", viewer, model=doc, **view)


# --- studies ----------------------------------------------------------------------------------------------

@router.get("/studies")
def studies_page(request: Request, db: SessionDep, viewer: PageViewer):
    return render(request, "studies.html", viewer, **dashboard.studies_document(db))


def study_context(db, job, allow_stale: bool = False) -> dict:
    """What a study's page and report show: its job document, runs, figures and tables. With
    ``allow_stale`` (the page, not the report) a running study's newest runs may be answered with the
    figures of its earlier runs while they are rebuilt (``frontend.cache``)."""
    from backend.services.common import session_scope
    from frontend import cache

    job_id = job.id

    def rebuild() -> None:
        with session_scope() as own:
            study_context(own, dashboard.study_job(own, job_id))

    version = dashboard.grid_version(db)
    doc = dashboard.study_document(db, job)
    runs = panels.by_speed(doc["runs"])
    figs = []
    if runs:
        key = ("study", job.id, run_key(runs))
        figs = cache.figures(version, key, lambda: panels.grid_figures(db, runs, "ann"),
                             view=("study", job_id), rebuild=rebuild if allow_stale else None)
    names = doc["names"]
    params = job.params or {}
    from frontend.verdicts import study_verdict

    reductions = panels.reductions(runs, job.result)
    verdict = study_verdict(reductions, panels.PAPER_REDUCTION_1MPS, runs, params) if job.result else None
    return {"study": doc["study"], "runs": runs, "figures": figs, "page_verdict": verdict,
            "table": panels.interface_table(runs, "ann"), "table_position": panels.interface_table(runs, "position"),
            "si_rows": panels.si_table(runs, "ann"), "si_rows_position": panels.si_table(runs, "position"),
            "reductions": reductions, "paper": panels.PAPER_REDUCTION_1MPS,
            "ablation": panels.ablation(job.result, names), "ranking": panels.ranking(job.result, names),
            "legs": panels.leg_comparison(job.result, names),
            "prosthesis_names": [names.get(x, x) for x in params.get("prostheses") or []], "prosthesis_label": names,
            "controller_names": [data.controller_name(c) for c in params.get("controllers") or []]}


@router.get("/studies/{job_id}")
def study_page(job_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    job = dashboard.study_job(db, job_id)
    return render(request, "study.html", viewer, **study_context(db, job, allow_stale=True))


@router.get("/studies/{job_id}/report.html")
def study_report(job_id: IdPath, request: Request, db: SessionDep, viewer: PageViewer):
    from frontend.reports import study_report_html

    job = dashboard.study_job(db, job_id)
    html = study_report_html(db, job, viewer.user)
    audit(db, viewer.user, "export", "study_report", job.id, {}, request)
    db.commit()
    return Response(html, media_type="text/html; charset=utf-8",
                    headers={"Content-Disposition": f'attachment; filename="study-{job.id}-report.html"'})
