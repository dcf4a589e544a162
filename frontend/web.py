"""The dashboard's entry point: ``install(app)`` adds the pages, their static files (plotly.js
from the installed plotly package, never a CDN), the viewer proxy and its shutdown hook."""

from __future__ import annotations

from pathlib import Path

import plotly
from fastapi import FastAPI, Request
from fastapi.responses import FileResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles

from backend.errors import Problem, as_problem, problem_response
from backend.services.errors import DomainError
from backend.settings import get_settings
from frontend.session import LoginRequired
from frontend.viewer.pool import ViewerPool

HERE = Path(__file__).resolve().parent
PLOTLY_JS = Path(plotly.__file__).resolve().parent / "package_data" / "plotly.min.js"


def install(app: FastAPI) -> None:
    from frontend import manage, pages
    from frontend.viewer.proxy import build_router

    pool = ViewerPool(get_settings().viewer_idle_s, get_settings().viewer_max_per_user)
    app.state.viewer_pool = pool
    app.state.shutdown_hooks.append(pool.shutdown)

    @app.exception_handler(LoginRequired)
    async def _login_required(_req: Request, exc: LoginRequired):
        return RedirectResponse(exc.login_url, status_code=303)

    # Problems on pages are shown as a page; the API (and anything not a page) keeps its
    # problem+json documents.
    @app.exception_handler(DomainError)
    async def _domain(request: Request, exc: DomainError):
        return await _problem(request, as_problem(exc))

    @app.exception_handler(Problem)
    async def _problem(request: Request, exc: Problem):
        path = request.url.path
        if path.startswith(("/api/", "/viewer/", "/static/", "/vendor/")) or path in ("/health", "/ready") \
                or "text/html" not in request.headers.get("accept", ""):
            return problem_response(exc.status, exc.detail, title=exc.title, errors=exc.errors, type_=exc.type,
                                    headers=exc.headers, request=request)
        return pages.templates.TemplateResponse(request, "error.html",
                                                {"viewer": None, "status": exc.status, "title": exc.title,
                                                 "detail": exc.detail}, status_code=exc.status)

    @app.get("/vendor/plotly.min.js", include_in_schema=False)
    def plotly_js():
        return FileResponse(PLOTLY_JS, media_type="application/javascript",
                            headers={"Cache-Control": "public, max-age=86400"})

    app.mount("/static", StaticFiles(directory=HERE / "static"), name="static")
    app.include_router(build_router())
    app.include_router(pages.router)
    app.include_router(manage.router)  # after pages: /prostheses/compare before /prostheses/{slug}
