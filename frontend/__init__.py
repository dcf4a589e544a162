"""The browser dashboard and the 3D viewer, served by the backend (``web.install(app)``). It renders
the page documents of ``backend/services`` (``dashboard``, ``runs``, ``lab_admin``, ``viewer``) and
reads the database only through them.

    web.py        install(): pages, static files, plotly.js from the plotly package, viewer proxy
    session.py    the page's user (session cookie) or a redirect to /login
    pages.py      the clinical pages and their Jinja2 templates (templates/), the pages' JavaScript (static/)
    manage.py     looking after the lab: a prosthesis and its simulation parameters, users, your API
                  tokens, the audit log
    data.py       what the pages show of a trial: gait-cycle bands, the named normative reference
    panels.py     which figures and tables a trial, a comparison or a study shows
    figures.py    the Plotly figures
    cache.py      built figures kept while the data they show is unchanged
    reports.py    a trial or a study as one self-contained HTML file
    viewer/       the viser 3D view: motion from streams, the scene, one server per trial, the proxy
"""
