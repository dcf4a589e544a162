"""Users, passwords, bearer tokens, browser sessions with CSRF protection, roles and audit events.

* Passwords: Argon2id (memory-hard), via argon2-cffi.
* Bearer tokens: ``gse_`` + 256 random bits, shown once; only their HMAC-SHA-256 (keyed with
  GSE_SECRET_KEY) is stored (long random strings need no slow hash), with optional expiry and
  revocation.
* Browser sessions: a random cookie (HttpOnly, SameSite=Lax) stored the same way; each
  session has a CSRF token, sent back in the ``X-CSRF-Token`` header or a ``csrf_token`` form
  field on every state-changing request that authenticates with the cookie.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import hmac
import secrets
from typing import Annotated, Any

import anyio
from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError, VerifyMismatchError
from fastapi import Depends, Request
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.db.models import ROLES, ApiToken, AuditEvent, User, WebSession, utcnow
from backend.db.session import release_connection, session_factory
from backend.errors import Problem
from backend.settings import get_settings

SESSION_COOKIE = "gse_session"
CSRF_COOKIE = "gse_csrf"
CSRF_HEADER = "x-csrf-token"
SAFE_METHODS = {"GET", "HEAD", "OPTIONS"}

_hasher = PasswordHasher()  # Argon2id, 64 MiB, t=3 (argon2-cffi's RFC 9106 low-memory profile)


def hash_password(password: str) -> str:
    if len(password) < 8:
        from backend.services.errors import Invalid

        raise Invalid("password must be at least 8 characters", field="password")
    return _hasher.hash(password)


def verify_password(password_hash: str, password: str) -> bool:
    try:
        return _hasher.verify(password_hash, password)
    except (VerifyMismatchError, VerificationError, InvalidHashError):
        return False


# --- logging in: constant-ish time, throttled ----------------------------------------------------

_DUMMY_HASH: str | None = None


def _dummy_hash() -> str:
    global _DUMMY_HASH
    if _DUMMY_HASH is None:
        _DUMMY_HASH = _hasher.hash(secrets.token_urlsafe(16))
    return _DUMMY_HASH


class LoginThrottle:
    """Failed logins per account and per client address, with exponential back-off.

    After ``free`` failures (5 per account, 20 per address) within ``window_s``, each further
    attempt must wait 2^(n - free) s (at most ``max_wait_s``) after the last failure; until then it
    is refused with 429 and Retry-After, without looking at the password. A success clears the
    account's count. Counts live in this process (each server process throttles on its own)."""

    def __init__(self, window_s: float = 900.0, max_wait_s: float = 900.0):
        import threading

        self.window_s, self.max_wait_s = window_s, max_wait_s
        self._fails: dict[tuple[str, str], tuple[int, float]] = {}
        self._lock = threading.Lock()

    FREE = {"account": 5, "address": 20}

    def _entry(self, key: tuple[str, str], now: float) -> tuple[int, float]:
        n, last = self._fails.get(key, (0, 0.0))
        if n and now - last > self.window_s:
            self._fails.pop(key, None)
            return 0, 0.0
        return n, last

    def wait_s(self, email: str, address: str, now: float | None = None) -> float:
        import time

        now = time.monotonic() if now is None else now
        wait = 0.0
        with self._lock:
            for kind, value in (("account", email), ("address", address)):
                n, last = self._entry((kind, value), now)
                over = n - self.FREE[kind]
                if over >= 0:
                    wait = max(wait, min(self.max_wait_s, 2.0 ** over) - (now - last))
        return max(0.0, wait)

    def failed(self, email: str, address: str) -> None:
        import time

        now = time.monotonic()
        with self._lock:
            for key in (("account", email), ("address", address)):
                n, _ = self._entry(key, now)
                self._fails[key] = (n + 1, now)

    def succeeded(self, email: str) -> None:
        with self._lock:
            self._fails.pop(("account", email), None)

    def clear(self) -> None:
        with self._lock:
            self._fails.clear()


login_throttle = LoginThrottle()


def check_login(db: Session, request: Request | None, email: str, password: str, via: str) -> User:
    """The user these credentials belong to, or Problem 401 (429 while throttled). Unknown and
    inactive accounts cost one Argon2 verification too, so the answer's time does not tell which
    e-mails have accounts. Every failure and every throttled attempt leaves an audit row."""
    import math

    email = email.strip().lower()
    address = request.client.host if request is not None and request.client is not None else ""
    wait = login_throttle.wait_s(email, address)
    if wait > 0:
        audit(db, None, "login_throttled", "user", "", {"email": email, "via": via, "retry_after_s": math.ceil(wait)},
              request)
        db.commit()
        raise Problem(429, f"too many failed logins; try again in {math.ceil(wait)} s",
                      headers={"Retry-After": str(math.ceil(wait))})
    user = db.scalar(select(User).where(User.email == email))
    ok = verify_password(user.password_hash if user is not None else _dummy_hash(), password)
    if user is None or not user.active or not ok:
        login_throttle.failed(email, address)
        audit(db, user, "login_failed", "user", user.id if user else "", {"email": email, "via": via}, request)
        db.commit()
        raise Problem(401, "wrong e-mail or password")
    login_throttle.succeeded(email)
    return user


def _sha256(value: str) -> str:
    """Tokens and session cookies are stored as HMAC-SHA-256 keyed with GSE_SECRET_KEY, so a copy
    of the database alone cannot be matched against leaked values. Every host of a lab must share
    the key (it is generated into the data folder when not set)."""
    key = get_settings().resolved_secret_key().encode()
    return hmac.new(key, value.encode(), hashlib.sha256).hexdigest()


def role_at_least(role: str, minimum: str) -> bool:
    return ROLES.index(role) >= ROLES.index(minimum)


# --- database session dependency -------------------------------------------------------------

async def get_db():
    """A session per request. Opening one does no I/O (it connects on first use), so this runs on
    the event loop; closing only needs a thread when a transaction is still open (a rollback).

    That thread comes from its own limiter, not the shared pool of request threads: a close
    waiting for a request thread while it holds a pooled connection, and request threads waiting
    for a connection, would deadlock under load (FastAPI closes its own dependencies the same way,
    shielded from cancellation).
    """
    db = session_factory()()
    try:
        yield db
    finally:
        if db.in_transaction():
            with anyio.CancelScope(shield=True):  # a client that went away still gets its connection back
                await anyio.to_thread.run_sync(db.close, limiter=anyio.CapacityLimiter(1))
        else:
            db.close()


SessionDep = Annotated[Session, Depends(get_db)]


# --- users and tokens ------------------------------------------------------------------------

def create_user(db: Session, email: str, role: str, password: str) -> User:
    email = email.strip().lower()
    from backend.services.errors import Conflict, Invalid

    if role not in ROLES:
        raise Invalid(f"unknown role {role!r} (one of {', '.join(ROLES)})", field="role")
    if "@" not in email:
        raise Invalid(f"{email!r} is not an e-mail address", field="email")
    if db.scalar(select(User).where(User.email == email)):
        raise Conflict(f"a user {email} already exists", field="email")
    user = User(email=email, role=role, password_hash=hash_password(password))
    db.add(user)
    db.flush()
    return user


def set_password(db: Session, user: User, password: str, keep_session: WebSession | None = None) -> int:
    """Give ``user`` a new password and end their other browser sessions (a stolen cookie stops
    working with the old password); ``keep_session`` is the session making the change, if any.
    API tokens are separate credentials and stay valid: revoke them on their own. Returns the
    number of sessions ended."""
    user.password_hash = hash_password(password)
    stmt = select(WebSession).where(WebSession.user_id == user.id)
    if keep_session is not None:
        stmt = stmt.where(WebSession.id != keep_session.id)
    ended = 0
    for ws in db.scalars(stmt):
        db.delete(ws)
        ended += 1
    db.flush()
    return ended


def issue_token(db: Session, user: User, name: str = "", expires_days: float | None = None) -> tuple[ApiToken, str]:
    """Create a bearer token; the plain value is returned once and never stored."""
    raw = "gse_" + secrets.token_urlsafe(32)
    expires = utcnow() + dt.timedelta(days=expires_days) if expires_days else None
    tok = ApiToken(user_id=user.id, name=name, prefix=raw[:12], token_hash=_sha256(raw), expires_at=expires)
    db.add(tok)
    db.flush()
    return tok, raw


def token_state(tok: ApiToken) -> str:
    if tok.revoked_at is not None:
        return "revoked"
    if tok.expires_at is not None and tok.expires_at <= utcnow():
        return "expired"
    return "active"


def _user_from_bearer(db: Session, raw: str) -> User:
    # one query for the token and its user (every scripted request pays for it)
    row = db.execute(select(ApiToken, User).join(User, User.id == ApiToken.user_id)
                     .where(ApiToken.token_hash == _sha256(raw))).first()
    if row is None:
        raise Problem(401, "the bearer token is not valid", headers={"WWW-Authenticate": "Bearer"})
    tok, user = row
    state = token_state(tok)
    if state != "active":
        raise Problem(401, f"the bearer token is {state}", headers={"WWW-Authenticate": "Bearer"})
    if not user.active:
        raise Problem(401, "the token's user is disabled", headers={"WWW-Authenticate": "Bearer"})
    now = utcnow()
    if tok.last_used_at is None or (now - tok.last_used_at).total_seconds() > 60:
        tok.last_used_at = now
        db.commit()
    return user


# --- browser sessions -------------------------------------------------------------------------

def start_session(db: Session, user: User) -> tuple[str, str]:
    """Create a browser session; returns (cookie value, csrf token)."""
    raw = secrets.token_urlsafe(32)
    csrf = secrets.token_urlsafe(24)
    hours = get_settings().session_hours
    db.add(WebSession(user_id=user.id, session_hash=_sha256(raw), csrf_token=csrf,
                      expires_at=utcnow() + dt.timedelta(hours=hours)))
    db.flush()
    return raw, csrf


def end_session(db: Session, raw: str) -> None:
    ws = db.scalar(select(WebSession).where(WebSession.session_hash == _sha256(raw)))
    if ws is not None:
        db.delete(ws)


def session_for_cookie(db: Session, raw: str | None) -> WebSession | None:
    if not raw:
        return None
    ws = db.scalar(select(WebSession).where(WebSession.session_hash == _sha256(raw)))
    if ws is None or ws.expires_at <= utcnow():
        return None
    return ws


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


def _authenticate(request: Request, db: Session, sent_csrf: str | None) -> User:
    auth = request.headers.get("authorization")
    if auth:
        scheme, _, raw = auth.partition(" ")
        if scheme.lower() != "bearer" or not raw.strip():
            raise Problem(401, "use 'Authorization: Bearer <token>'", headers={"WWW-Authenticate": "Bearer"})
        user = _user_from_bearer(db, raw.strip())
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
    user = db.get(User, ws.user_id)
    if user is None or not user.active:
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
    ip = ""
    if request is not None and request.client is not None:
        ip = request.client.host
    db.add(AuditEvent(user_id=user.id if user else None, actor=user.email if user else "system",
                      action=action, entity=entity, entity_id=str(entity_id), detail=detail or {}, ip=ip))
