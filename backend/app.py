"""The FastAPI application: REST API under /api/v1, the dashboard at /, health at /health."""

from __future__ import annotations

import json
import logging
import re
import uuid
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from starlette.exceptions import HTTPException as StarletteHTTPException

from backend import errors
from backend.routers import auth, jobs, models, references, subjects, system, trials
from backend.settings import get_settings

log = logging.getLogger("gse.api")

API = "/api/v1"
JSON_BODY_LIMIT = 2 * 1024 * 1024


class BodyLimit:
    """Refuse bodies over the limit with 413, whether or not they declare a length.

    Multipart uploads may be as large as ``GSE_UPLOAD_LIMIT_MB`` (plus a little for the form
    fields); every other body is capped at 2 MiB.
    """

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] in ("GET", "HEAD", "OPTIONS"):
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        ctype = headers.get(b"content-type", b"").decode("latin-1")
        limit = (get_settings().upload_limit_bytes + 1024 * 1024) if ctype.startswith("multipart/") else JSON_BODY_LIMIT
        declared = headers.get(b"content-length")
        if declared is not None:
            try:
                if int(declared) > limit:
                    return await _too_large(send, limit)
            except ValueError:
                pass
        seen = 0

        async def limited_receive():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise StarletteHTTPException(413, f"the request body is larger than {limit // (1024 * 1024)} MiB")
            return message

        return await self.app(scope, limited_receive, send)


async def _too_large(send, limit: int) -> None:
    import json

    body = json.dumps({"type": "https://gse-lab.invalid/problems/content-too-large", "title": "Content Too Large",
                       "status": 413, "detail": f"the request body is larger than {limit // (1024 * 1024)} MiB",
                       "errors": []}).encode()
    await send({"type": "http.response.start", "status": 413,
                "headers": [(b"content-type", b"application/problem+json"), (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close")]})
    await send({"type": "http.response.body", "body": body})


_REQUEST_ID = re.compile(r"^[A-Za-z0-9._-]{1,64}$")


class ServerErrors:
    """Every request gets an id (``X-Request-ID``, the client's if it sent a sane one); an
    unhandled exception becomes a 500 problem+json document naming that id, with the traceback
    in the log only. The exception is not re-raised, so the server keeps the keep-alive
    connection open (a re-raised error made uvicorn drop it after a plain-text 500)."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        incoming = dict(scope.get("headers") or []).get(b"x-request-id", b"").decode("latin-1")
        rid = incoming if _REQUEST_ID.match(incoming) else uuid.uuid4().hex
        scope.setdefault("state", {})["request_id"] = rid
        started = False

        async def _send(message):
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
                message["headers"] = [*(message.get("headers") or []), (b"x-request-id", rid.encode())]
            await send(message)

        try:
            await self.app(scope, receive, _send)
        except Exception:
            log.exception("request %s %s %s failed", rid, scope.get("method"), scope.get("path"))
            if started:
                return  # the response is on its way; nothing better can be sent now
            body = json.dumps({"type": "https://gse-lab.invalid/problems/internal-server-error",
                               "title": "Internal Server Error", "status": 500,
                               "detail": f"the lab could not answer this request; quote request id {rid} "
                                         "to its administrator", "request_id": rid, "errors": []}).encode()
            await _send({"type": "http.response.start", "status": 500,
                         "headers": [(b"content-type", b"application/problem+json"),
                                     (b"content-length", str(len(body)).encode())]})
            await _send({"type": "http.response.body", "body": body})


class SecurityHeaders:
    """Headers on every response; on every HTML response a strict Content-Security-Policy with a
    nonce made for that response (templates read it through ``csp_nonce()``). A response that
    sets its own policy (the 3D viewer) keeps it."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        from frontend.safety import page_policy, request_nonce

        nonce = request_nonce(scope)

        async def _send(message):
            if message["type"] == "http.response.start":
                hdrs = list(message.get("headers") or [])
                names = {k.lower(): v for k, v in hdrs}
                extra = [(b"x-content-type-options", b"nosniff"), (b"referrer-policy", b"same-origin"),
                         (b"x-frame-options", b"SAMEORIGIN")]
                ctype = names.get(b"content-type", b"").lower()
                if ctype.startswith(b"text/html") or ctype.startswith(b"application/xhtml"):
                    extra.append((b"content-security-policy", page_policy(nonce).encode()))
                for k, v in extra:
                    if k not in names:
                        hdrs.append((k, v))
                message["headers"] = hdrs
            await send(message)

        return await self.app(scope, receive, _send)


PROBLEM_STATUSES = {400: "Bad request", 401: "Missing, bad, expired or revoked credentials",
                    403: "Not allowed for this role, or a missing CSRF token", 404: "No such resource",
                    409: "Conflicts with the current state", 413: "Body too large",
                    415: "Unsupported file format", 422: "Invalid request, naming the problem",
                    429: "Too many failed logins, queued jobs or open 3D views; see Retry-After",
                    503: "A dependency (database, broker, store) is unreachable"}


def _problem_openapi(app: FastAPI):
    """OpenAPI with every error documented as a problem-details document."""
    from fastapi.openapi.utils import get_openapi

    def openapi():
        if app.openapi_schema:
            return app.openapi_schema
        schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
        comps = schema.setdefault("components", {}).setdefault("schemas", {})
        comps["Problem"] = {
            "type": "object", "title": "Problem", "required": ["type", "title", "status", "detail"],
            "properties": {"type": {"type": "string"}, "title": {"type": "string"}, "status": {"type": "integer"},
                           "detail": {"type": "string"},
                           "errors": {"type": "array", "items": {"type": "object", "properties": {
                               "loc": {"type": "array", "items": {"anyOf": [{"type": "string"}, {"type": "integer"}]}},
                               "msg": {"type": "string"}}}}}}
        comps.pop("HTTPValidationError", None)
        comps.pop("ValidationError", None)
        ref = {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}
        for path in schema.get("paths", {}).values():
            for op in path.values():
                responses = op.setdefault("responses", {})
                for status, text in PROBLEM_STATUSES.items():
                    responses[str(status)] = {"description": responses.get(str(status), {}).get("description", text),
                                              "content": ref}
        app.openapi_schema = schema
        return schema

    return openapi


def _offline_docs(app: FastAPI) -> None:
    """Interactive API docs at /docs with Swagger UI served from an installed package: the lab
    has no internet at run time, so no CDN."""
    import swagger_ui_bundle
    from fastapi.openapi.docs import get_swagger_ui_html
    from fastapi.staticfiles import StaticFiles

    app.mount("/docs-assets", StaticFiles(directory=swagger_ui_bundle.swagger_ui_path), name="docs-assets")

    @app.get("/docs", include_in_schema=False)
    async def docs(request: Request):
        from fastapi.responses import HTMLResponse

        from frontend.safety import add_nonce_to_scripts, request_nonce

        page = get_swagger_ui_html(openapi_url="/openapi.json", title="GSE Lab API",
                                   swagger_js_url="/docs-assets/swagger-ui-bundle.js",
                                   swagger_css_url="/docs-assets/swagger-ui.css",
                                   swagger_favicon_url="/docs-assets/favicon-32x32.png")
        # its one inline script (the set-up) runs with this response's CSP nonce
        return HTMLResponse(add_nonce_to_scripts(page.body.decode(), request_nonce(request)))


def create_app() -> FastAPI:
    settings = get_settings()
    settings.ensure_data_dir()
    from backend.auth import login_throttle

    login_throttle.clear()  # failed-login counts belong to one running server

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        import anyio.to_thread

        anyio.to_thread.current_default_thread_limiter().total_tokens = settings.api_threads
        yield
        hooks = getattr(app.state, "shutdown_hooks", [])
        for hook in hooks:
            try:
                hook()
            except Exception:
                log.exception("shutdown hook failed")

    app = FastAPI(title="GSE Lab", version=__import__("gse").__version__, lifespan=lifespan,
                  description="Gait simulation and evaluation of lower-limb prostheses: subjects, prostheses, "
                              "trials, simulation and learning jobs, models.",
                  openapi_url="/openapi.json", docs_url=None, redoc_url=None)
    _offline_docs(app)
    from backend.services import reading

    app.state.shutdown_hooks = [reading.shutdown]
    errors.install(app)
    app.include_router(system.router)
    app.include_router(system.router, prefix=API)
    for r in (jobs.router, auth.router, subjects.router, trials.router, models.router, references.router):
        app.include_router(r, prefix=API)
    try:
        from frontend.web import install as install_frontend
    except ImportError:
        install_frontend = None
    if install_frontend is not None:
        install_frontend(app)
    app.add_middleware(ServerErrors)  # innermost: its 500s get the headers below too
    app.add_middleware(BodyLimit)
    app.add_middleware(SecurityHeaders)
    app.openapi = _problem_openapi(app)
    return app
