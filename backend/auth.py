"""The HTTP side of users and sessions: the dependencies every protected route declares (the
request's database session, the current user, role checks), cookies and CSRF.

What is stored and checked (passwords, bearer tokens, browser sessions, the login throttle, the
audit trail) is ``backend.services.users``; a credential it refuses becomes 401 here.

* Browser sessions: a random cookie (HttpOnly, SameSite=Lax); each session has a CSRF token, sent
  back in the ``X-CSRF-Token`` header or a ``csrf_token`` form field on every state-changing request
  that authenticates with the cookie.
"""

from __future__ import annotations

import hmac
from typing import Annotated, Any

from fastapi import Depends, Request

from backend.errors import Problem
from backend.services.common import Session, release_connection, request_session
from backend.services.users import (  # noqa: F401  (re-exported: the names the dashboard and tests use)
    ROLES,
    LoginThrottle,
    NotAuthenticated,
    TokenHolder,
    User,
    check_credentials,
    create_user,
    end_session,
    hash_password,
    issue_token,
    login_throttle,
    record,
    role_at_least,
    session_for_cookie,
    session_user,
    set_password,
    start_session,
    token_holder,
    token_state,
    user_for_token,
    verify_password,
)
from backend.settings import get_settings

SESSION_COOKIE = "gse_session"
CSRF_COOKIE = "gse_csrf"
CSRF_HEADER = "x-csrf-token"
SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}


def client_ip(request: Request | None) -> str:
    """The client's address as the audit trail and the login throttle know it ("" when unknown)."""
    return request.client.host if request is not None and request.client is not None else ""


def refused(exc: NotAuthenticated) -> Problem:
    """The API's answer to refused credentials: 429 with Retry-After while throttled, else 401."""
    if exc.retry_after_s:
        return Problem(429, exc.detail, headers={"Retry-After": str(int(exc.retry_after_s))})
    return Problem(401, exc.detail)


# --- database session dependency -------------------------------------------------------------

SessionDep = Annotated[Session, Depends(request_session)]


# --- cookies ---------------------------------------------------------------------------------

def set_session_cookies(response, raw: str, csrf: str) -> None:
    s = get_settings()
    max_age = int(s.session_hours * 3600)
    response.set_cookie(SESSION_COOKIE, raw, max_age=max_age, httponly=True, samesite="lax",
                        secure=s.cookie_secure, path="/")
    # Readable by the page's JavaScript, which echoes it in X-CSRF-Token (double submit).
    response.set_cookie(CSRF_COOKIE, csrf, max_age=max_age, httponly=False, samesite="lax",
                        secure=s.cookie_secure, path="/")


def clear_session_cookies(response) -> None:
    response.delete_cookie(SESSION_COOKIE, path="/")
    response.delete_cookie(CSRF_COOKIE, path="/")


async def sent_csrf_token(request: Request) -> str | None:
    """The CSRF token a state-changing request sent (header, or a form field), read on the event loop.

    Kept apart from ``current_user`` so that dependency can be synchronous: its database work
    then runs in the thread pool, never blocking the event loop.
    """
    if request.method in SAFE_METHODS or request.headers.get("authorization"):
        return None
    header = request.headers.get(CSRF_HEADER)
    if header:
        return header
    ctype = request.headers.get("content-type", "")
    if ctype.startswith("application/x-www-form-urlencoded") or ctype.startswith("multipart/form-data"):
        try:
            form = await request.form()
        except Exception:
            return None
        value = form.get("csrf_token")
        return value if isinstance(value, str) else None
    return None


# --- the dependency every protected route uses -------------------------------------------------

def current_user(request: Request, db: SessionDep,
                 sent_csrf: Annotated[str | None, Depends(sent_csrf_token)]) -> User:
    try:
        return _authenticate(request, db, sent_csrf)
    finally:
        release_connection(db)


def _user_from_bearer(db: Session, raw: str) -> User:
    try:
        return user_for_token(db, raw)
    except NotAuthenticated as exc:
        raise Problem(401, exc.detail, headers={"WWW-Authenticate": "Bearer"}) from None


def _bearer(request: Request) -> str | None:
    """The bearer token a request sent (None without an Authorization header); 401 for another scheme."""
    auth = request.headers.get("authorization")
    if not auth:
        return None
    scheme, _, raw = auth.partition(" ")
    if scheme.lower() != "bearer" or not raw.strip():
        raise Problem(401, "use 'Authorization: Bearer <token>'", headers={"WWW-Authenticate": "Bearer"})
    return raw.strip()


def submitter(request: Request, db: Session, sent_csrf: str | None) -> User | TokenHolder:
    """``_authenticate`` for the job submission: a bearer token's user is read in one Core
    statement (``token_holder``: its id, e-mail and role, which is all a submission uses);
    a browser session is checked as everywhere."""
    raw = _bearer(request)
    if raw is None:
        return _authenticate(request, db, sent_csrf)
    try:
        user = token_holder(db, raw)
    except NotAuthenticated as exc:
        raise Problem(401, exc.detail, headers={"WWW-Authenticate": "Bearer"}) from None
    request.state.auth = "token"
    request.state.user = user
    return user


def _authenticate(request: Request, db: Session, sent_csrf: str | None) -> User:
    raw = _bearer(request)
    if raw is not None:
        user = _user_from_bearer(db, raw)
        request.state.auth = "token"
        request.state.user = user
        return user
    ws = session_for_cookie(db, request.cookies.get(SESSION_COOKIE))
    if ws is None:
        raise Problem(401, "authentication required: log in or send a bearer token",
                      headers={"WWW-Authenticate": "Bearer"})
    if request.method not in SAFE_METHODS:
        if not sent_csrf or not hmac.compare_digest(sent_csrf, ws.csrf_token):
            raise Problem(403, "missing or wrong CSRF token (send the X-CSRF-Token header or a csrf_token field)")
    user = session_user(db, ws)
    if user is None:
        raise Problem(401, "this account is disabled")
    request.state.auth = "session"
    request.state.user = user
    request.state.csrf = ws.csrf_token
    request.state.web_session_id = ws.id
    return user


CurrentUser = Annotated[User, Depends(current_user)]


def require_role(minimum: str):
    if minimum not in ROLES:
        raise ValueError(minimum)

    async def _dep(user: CurrentUser) -> User:  # no I/O: stays on the event loop (no thread hop)
        if not role_at_least(user.role, minimum):
            raise Problem(403, f"this needs the {minimum} role or higher; you are {user.role}")
        return user

    _dep.minimum_role = minimum  # read by the route-table audit test
    return Depends(_dep)


Viewer = Annotated[User, require_role("viewer")]
Clinician = Annotated[User, require_role("clinician")]
Researcher = Annotated[User, require_role("researcher")]
Admin = Annotated[User, require_role("admin")]


# --- audit --------------------------------------------------------------------------------------

def audit(db: Session, user: User | None, action: str, entity: str = "", entity_id: Any = "",
          detail: dict[str, Any] | None = None, request: Request | None = None) -> None:
    """An audit row for a request (``backend.services.users.record`` with the client's address)."""
    record(db, user, action, entity, entity_id, detail, client_ip(request))
