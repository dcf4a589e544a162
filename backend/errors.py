"""Problem-details errors (RFC 9457, ``application/problem+json``) for every failure the API returns."""

from __future__ import annotations

from http import HTTPStatus
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import DataError, InterfaceError, OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

PROBLEM = "application/problem+json"


from backend.services.errors import scrub_paths  # noqa: E402  (re-exported for the API edge)


class Problem(Exception):
    """Raise anywhere in a request to answer with a problem document."""

    def __init__(self, status: int, detail: str, *, title: str | None = None,
                 errors: list[dict[str, Any]] | None = None, type_: str | None = None,
                 headers: dict[str, str] | None = None):
        self.status = status
        self.title = title or HTTPStatus(status).phrase
        self.detail = detail
        self.errors = errors or []
        self.type = type_ or f"https://gse-lab.invalid/problems/{self.title.lower().replace(' ', '-')}"
        self.headers = headers
        super().__init__(detail)


def not_found(what: str, ident: Any) -> Problem:
    return Problem(404, f"{what} {ident!s} does not exist")


def _statuses() -> list[tuple[type, int]]:
    from backend.services import errors as e

    # most specific first: the first class an error is an instance of gives its status
    return [(e.Unsuitable, 422), (e.Invalid, 422), (e.NotFound, 404), (e.Conflict, 409), (e.Forbidden, 403),
            (e.TooLarge, 413), (e.UnsupportedFormat, 415), (e.TooManyQueued, 429), (e.StorageFull, 507),
            (e.Unavailable, 503)]


def as_problem(exc: Exception) -> Problem:
    """The one mapping of a domain error (``backend.services.errors``) to its HTTP problem."""
    status = next((code for cls, code in _statuses() if isinstance(exc, cls)), 422)
    headers = {"Retry-After": str(max(1, round(exc.retry_after_s)))} if getattr(exc, "retry_after_s", None) else None
    errors = [{"loc": list(path) if path and path[0] in ("header", "query", "path", "body", "file") else ["body", *path],
               "msg": msg, **extra} for path, msg, extra in exc.fields]
    return Problem(status, exc.detail, title=exc.title, errors=errors, headers=headers)


def problem_response(status: int, detail: str, *, title: str | None = None,
                     errors: list[dict[str, Any]] | None = None, type_: str | None = None,
                     headers: dict[str, str] | None = None, request: Request | None = None) -> JSONResponse:
    title = title or HTTPStatus(status).phrase
    errors = [{**e, "msg": scrub_paths(e["msg"])} if isinstance(e, dict) and isinstance(e.get("msg"), str) else e
              for e in errors or []]
    body = {
        "type": type_ or f"https://gse-lab.invalid/problems/{title.lower().replace(' ', '-')}",
        "title": title,
        "status": status,
        "detail": scrub_paths(detail) if isinstance(detail, str) else detail,
        "errors": errors,
    }
    rid = getattr(getattr(request, "state", None), "request_id", None) if request is not None else None
    if rid and status >= 500:
        body["request_id"] = rid  # the same id as the X-Request-ID header and the server's log
    return JSONResponse(body, status_code=status, media_type=PROBLEM, headers=headers)


def _jsonable_loc(loc: Any) -> list[Any]:
    return [x if isinstance(x, (str, int)) else str(x) for x in (loc or [])]


def install(app: FastAPI) -> None:
    from backend.services.errors import DomainError

    @app.exception_handler(Problem)
    async def _problem(_req: Request, exc: Problem):
        return problem_response(exc.status, exc.detail, title=exc.title, errors=exc.errors,
                                type_=exc.type, headers=exc.headers, request=_req)

    @app.exception_handler(DomainError)
    async def _domain(_req: Request, exc: DomainError):
        p = as_problem(exc)
        return problem_response(p.status, p.detail, title=p.title, errors=p.errors, type_=p.type,
                                headers=p.headers, request=_req)

    @app.exception_handler(RequestValidationError)
    async def _validation(_req: Request, exc: RequestValidationError):
        errors = [{"loc": _jsonable_loc(e.get("loc")), "msg": str(e.get("msg", "")), "type": str(e.get("type", ""))}
                  for e in exc.errors()]
        # each field with what was wrong with it, so a script's user sees the fix (the full list is in errors)
        names = "; ".join(f'{".".join(str(p) for p in e["loc"] if p not in ("body", "query", "path")) or "request"}: '
                          f'{e["msg"][:200]}' for e in errors[:5])
        return problem_response(422, f"invalid request: {names}", errors=errors)

    @app.exception_handler(StarletteHTTPException)
    async def _http(_req: Request, exc: StarletteHTTPException):
        detail = exc.detail if isinstance(exc.detail, str) else HTTPStatus(exc.status_code).phrase
        return problem_response(exc.status_code, detail, headers=getattr(exc, "headers", None), request=_req)

    @app.exception_handler(DataError)
    async def _unstorable(_req: Request, exc: DataError):
        first = str(getattr(exc, "orig", exc)).strip().splitlines()[0][:300]
        return problem_response(422, f"a value in the request cannot be stored or compared: {first}")

    @app.exception_handler(OperationalError)
    @app.exception_handler(InterfaceError)
    async def _db_down(_req: Request, exc: Exception):
        return problem_response(503, "the database is unreachable or busy; try again shortly",
                                title="Service Unavailable", headers={"Retry-After": "5"}, request=_req)
