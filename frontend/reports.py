"""Reports: a trial or a study as ONE self-contained HTML file that opens offline.

The file carries plotly.js once (its basic bundle, vendored beside the pages' full one and of the same
version, gzip-compressed and inflated by the browser), every figure as compact JSON, the tables, and for a trial a static 3D snapshot of its scene (viser's ``scene.as_html()``) in an
iframe's ``srcdoc``. It references no URL.
"""

from __future__ import annotations

import datetime as dt
from functools import lru_cache
from pathlib import Path

from frontend import panels, safety
from frontend.data import prosthetic_side

HERE = Path(__file__).resolve().parent


# plotly.js's basic bundle (scatter and bar traces: all a report draws), the pages' plotly.js version
PLOTLY_BASIC_JS = HERE / "static" / "vendor" / "plotly-basic-4.1.1.min.js"


@lru_cache(maxsize=1)
def _plotly_js_gz() -> tuple[str, int]:
    """plotly.js's basic bundle gzip-compressed and base64-encoded (0.53 MB of text for 1.19 MB of
    JavaScript), and its length uncompressed: the report carries the library once, inflated by the browser."""
    import base64
    import gzip

    raw = PLOTLY_BASIC_JS.read_bytes()
    return base64.b64encode(gzip.compress(raw, compresslevel=9, mtime=0)).decode("ascii"), len(raw)


def _plotly_args() -> dict:
    gz, n = _plotly_js_gz()
    return {"plotly_js_gz": gz, "plotly_gz_length": n}


@lru_cache(maxsize=1)
def _css() -> str:
    return (HERE / "static" / "app.css").read_text(encoding="utf-8")


def _env():
    from frontend.pages import templates

    return templates.env


def _stamp(user) -> dict:
    import gse

    return {"css": _css(), "generated_at": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "generated_by": user.email if user else "", "code_version": gse.code_version()}


def trial_report_html(db, trial, user) -> str:
    from backend.services import dashboard
    from backend.services.trials import trial_document
    from frontend.verdicts import trial_verdict
    from frontend.viewer import snapshot_html

    from frontend.pages import THREE_D_STREAMS

    page = dashboard.trial_page_document(db, trial.id)  # the page's verdict, from the same numbers
    verdict = trial_verdict(trial, page["related"].get("siblings"), page["bypass"])
    figs = panels.trial_figures(db, trial)
    scene, scene_error = None, "This trial has no positions to show in 3D."
    if any(s.name in THREE_D_STREAMS for s in trial.streams):
        try:
            scene, scene_error = snapshot_html(trial.id), ""
        except Exception as exc:  # a trial whose scene cannot be built still gets its report
            scene_error = f"No 3D snapshot: {exc}"
    return _with_csp(_env().get_template("report_trial.html").render(
        trial=trial, doc=trial_document(db, trial), analysis=trial.analysis, figures=figs, scene_html=scene,
        scene_error=scene_error, **_plotly_args(), summary=(trial.meta or {}).get("summary") or {},
        prosthetic_side=prosthetic_side(trial), marks=panels.trial_marks(db, trial),
        stp=panels.spatiotemporal_table(db, trial), page_verdict=verdict, **_stamp(user)), scene)


def study_report_html(db, job, user) -> str:
    from frontend.pages import study_context

    from frontend.viewer import snapshot_html

    ctx = study_context(db, job)
    runs = [r for r in ctx["runs"] if r.trial is not None]
    shown, scene = None, None
    if runs:  # one run in 3D: ANN control at the speed nearest 1 m/s
        shown = min(runs, key=lambda r: (r.controller != "ann", abs(r.speed_mps - 1.0)))
        try:
            scene = snapshot_html(shown.trial.id)
        except Exception:
            scene = None
    return _with_csp(_env().get_template("report_study.html").render(
        **_plotly_args(), scene_html=scene, scene_run=shown, report=True, **ctx, **_stamp(user)), scene)


def _with_csp(html: str, scene_html: str | None) -> str:
    """The report's own Content-Security-Policy, as the first element of its head: only its inline
    scripts run (by SHA-256), and those of the 3D snapshot, whose ``iframe srcdoc`` inherits it."""
    hashes = safety.inline_script_hashes(html) + (safety.inline_script_hashes(scene_html) if scene_html else [])
    meta = f'<meta http-equiv="Content-Security-Policy" content="{safety.report_policy(sorted(set(hashes)))}">'
    at = html.index("<head>") + len("<head>")
    return html[:at] + "\n" + meta + html[at:]
