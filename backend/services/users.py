"""Users, passwords, bearer tokens, browser sessions, logging in (throttled) and the audit trail.

* Passwords: Argon2id (memory-hard), via argon2-cffi.
* Bearer tokens: ``gse_`` + 256 random bits, shown once; only their HMAC-SHA-256 (keyed with
  GSE_SECRET_KEY) is stored (long random strings need no slow hash), with optional expiry and
  revocation.
* Browser sessions: a random cookie stored the same way; each session has a CSRF token.

The HTTP side (cookies, headers, the dependencies routes declare) is ``backend.auth``; a refused
credential is ``NotAuthenticated`` here, which the API answers with 401 (429 while throttled) and
the login form with its message.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import hmac
import math
import secrets
import threading
import time
from dataclasses import dataclass
from typing import Any, NamedTuple

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError, VerifyMismatchError
from sqlalchemy import bindparam, func, select
from sqlalchemy.orm import Session, selectinload

from backend.db.models import ROLES, ApiToken, AuditEvent, User, WebSession, utcnow
from backend.services.common import page
from backend.services.errors import Conflict, DomainError, Invalid, NotFound
from backend.settings import get_settings

__all__ = ["ROLES", "User", "ApiToken", "WebSession", "NotAuthenticated", "LoginThrottle", "login_throttle",
           "Login", "hash_password", "verify_password", "role_at_least", "check_credentials", "log_in", "log_out",
           "token_for_password", "create_user", "add_user", "update_user", "set_password", "change_own_password",
           "get_user", "get_user_by_email", "list_users", "all_users", "issue_token", "token_state",
           "token_document", "create_token", "list_tokens", "all_tokens", "revoke_token", "revoke_token_by_id",
           "user_for_token", "start_session", "end_session", "session_for_cookie", "session_user", "record",
           "list_audit"]


class NotAuthenticated(DomainError):
    """Credentials that do not authenticate (wrong, unknown, expired, revoked, a disabled account), or
    a login attempt while throttled (``retry_after_s`` is set then). Not mapped app-wide: the API edge
    answers 401 (429 while throttled), the dashboard's login form shows it."""


_hasher = PasswordHasher()  # Argon2id, 64 MiB, t=3 (argon2-cffi's RFC 9106 low-memory profile)


def hash_password(password: str) -> str:
    if len(password) < 8:
        raise Invalid("password must be at least 8 characters", field="password")
    return _hasher.hash(password)


def verify_password(password_hash: str, password: str) -> bool:
    try:
        return _hasher.verify(password_hash, password)
    except (VerifyMismatchError, VerificationError, InvalidHashError):
        return False


def role_at_least(role: str, minimum: str) -> bool:
    return ROLES.index(role) >= ROLES.index(minimum)


def _sha256(value: str) -> str:
    """Tokens and session cookies are stored as HMAC-SHA-256 keyed with GSE_SECRET_KEY, so a copy
    of the database alone cannot be matched against leaked values. Every host of a lab must share
    the key (it is generated into the data folder when not set)."""
    key = get_settings().resolved_secret_key().encode()
    return hmac.new(key, value.encode(), hashlib.sha256).hexdigest()


# --- the audit trail ----------------------------------------------------------------------------

def record(db: Session, user: User | None, action: str, entity: str = "", entity_id: Any = "",
           detail: dict[str, Any] | None = None, ip: str = "", actor: str | None = None) -> None:
    """Add an audit row (the caller's transaction commits it). ``actor`` defaults to the user's
    e-mail, or "system" without one."""
    db.add(AuditEvent(**audit_values(user, action, entity, entity_id, detail, ip, actor)))


def audit_values(user: Any, action: str, entity: str = "", entity_id: Any = "", detail: dict[str, Any] | None = None,
                 ip: str = "", actor: str | None = None) -> dict[str, Any]:
    """An audit row's columns (``record`` adds it; the job submission inserts it with Core).
    ``user``: anything with ``id`` and ``email`` (a ``User`` or a ``TokenHolder``), or None."""
    return dict(at=utcnow(), user_id=user.id if user else None,
                actor=actor if actor is not None else (user.email if user else "system"),
                action=action, entity=entity, entity_id=str(entity_id), detail=detail or {}, ip=ip)


def list_audit(db: Session, limit: int, offset: int, action: str | None = None,
               entity: str | None = None) -> dict[str, Any]:
    """Audit events, newest first, as a page."""
    stmt = select(AuditEvent).order_by(AuditEvent.id.desc())
    if action:
        stmt = stmt.where(AuditEvent.action == action)
    if entity:
        stmt = stmt.where(AuditEvent.entity == entity)
    return page(db, stmt, limit, offset)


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


def check_credentials(db: Session, email: str, password: str, *, ip: str = "", via: str) -> User:
    """The user these credentials belong to, or ``NotAuthenticated`` ("wrong e-mail or password";
    with ``retry_after_s`` while throttled). Unknown and inactive accounts cost one Argon2
    verification too, so the answer's time does not tell which e-mails have accounts. Every failure
    and every throttled attempt leaves an audit row (committed here)."""
    email = email.strip().lower()
    wait = login_throttle.wait_s(email, ip)
    if wait > 0:
        seconds = math.ceil(wait)
        record(db, None, "login_throttled", "user", "", {"email": email, "via": via, "retry_after_s": seconds}, ip)
        db.commit()
        raise NotAuthenticated(f"too many failed logins; try again in {seconds} s", retry_after_s=seconds)
    user = db.scalar(select(User).where(User.email == email))
    ok = verify_password(user.password_hash if user is not None else _dummy_hash(), password)
    if user is None or not user.active or not ok:
        login_throttle.failed(email, ip)
        record(db, user, "login_failed", "user", user.id if user else "", {"email": email, "via": via}, ip)
        db.commit()
        raise NotAuthenticated("wrong e-mail or password")
    login_throttle.succeeded(email)
    return user


@dataclass(frozen=True)
class Login:
    """A browser session just opened: its cookie value (shown once) and CSRF token."""

    user: User
    cookie: str
    csrf: str


def log_in(db: Session, email: str, password: str, *, ip: str = "", via: str) -> Login:
    """The one login of the API (``via="api"``) and the dashboard (``via="dashboard"``): check the
    credentials (throttled, audited), open a browser session and audit the login, committed.
    Raises ``NotAuthenticated``. (The API's session login has always been audited as via "session".)"""
    user = check_credentials(db, email, password, ip=ip, via=via)
    cookie, csrf = start_session(db, user)
    record(db, user, "login", "user", user.id, {"via": "session" if via == "api" else via}, ip)
    db.commit()
    return Login(user, cookie, csrf)


def log_out(db: Session, user: User, cookie: str | None, *, ip: str = "", via: str | None = None) -> None:
    """End the browser session of ``cookie`` (if any) and audit the logout, committed."""
    if cookie:
        end_session(db, cookie)
    record(db, user, "logout", "user", user.id, {"via": via} if via else {}, ip)
    db.commit()


def token_for_password(db: Session, email: str, password: str, *, name: str = "", expires_days: float | None = None,
                       ip: str = "") -> dict[str, Any]:
    """Exchange credentials for a new bearer token: its document with the plain ``token`` (shown once)."""
    user = check_credentials(db, email, password, ip=ip, via="api")
    tok, raw = issue_token(db, user, name, expires_days)
    record(db, user, "login", "user", user.id, {"via": "token", "token_id": tok.id}, ip)
    record(db, user, "create", "token", tok.id, {"name": tok.name}, ip)
    db.commit()
    return {**token_document(tok, user), "token": raw}


# --- users --------------------------------------------------------------------------------------

def get_user(db: Session, user_id: int) -> User:
    user = db.get(User, user_id)
    if user is None:
        raise NotFound("user", user_id)
    return user


def get_user_by_email(db: Session, email: str) -> User | None:
    return db.scalar(select(User).where(User.email == email.strip().lower()))


def list_users(db: Session, limit: int, offset: int) -> dict[str, Any]:
    return page(db, select(User).order_by(User.id), limit, offset)


def all_users(db: Session) -> list[User]:
    return list(db.scalars(select(User).order_by(User.id)))


def create_user(db: Session, email: str, role: str, password: str) -> User:
    """A new user (flushed, not committed); ``Invalid`` for a bad role, e-mail or password,
    ``Conflict`` when the e-mail has an account."""
    email = email.strip().lower()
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


def add_user(db: Session, admin: User, email: str, role: str, password: str, *, ip: str = "") -> User:
    """An admin creates a user: audited, committed."""
    user = create_user(db, email, role, password)
    record(db, admin, "create", "user", user.id, {"email": user.email, "role": user.role}, ip)
    db.commit()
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


def change_own_password(db: Session, user: User, current_password: str, new_password: str, *,
                        web_session_id: int | None = None, ip: str = "") -> int:
    """A user changes their own password, knowing the current one; their other browser sessions end
    (``web_session_id``, the one making the change, stays). Audited, committed; returns the number of
    sessions ended."""
    if not verify_password(user.password_hash, current_password):
        record(db, user, "password_change_failed", "user", user.id, {}, ip)
        db.commit()
        raise Invalid("the current password is wrong", fields=[(("current_password",), "does not match")])
    if new_password == current_password:
        raise Invalid("the new password is the same as the current one",
                      fields=[(("new_password",), "same as the current password")])
    keep = db.get(WebSession, web_session_id) if web_session_id else None
    ended = set_password(db, user, new_password, keep_session=keep)
    record(db, user, "password_change", "user", user.id, {"sessions_ended": ended}, ip)
    db.commit()
    return ended


def update_user(db: Session, admin: User, user_id: int, changes: dict[str, Any], *, ip: str = "") -> User:
    """An admin changes a user's role, state or password (``None`` values mean "leave as it is").
    The lab keeps an active admin (``Conflict``). Audited, committed."""
    user = get_user(db, user_id)
    changes = {k: v for k, v in changes.items() if v is not None}
    demoted = changes.get("role", user.role) != "admin" or changes.get("active", user.active) is False
    if user.role == "admin" and user.active and demoted:
        others = db.scalar(select(func.count()).select_from(User).where(
            User.role == "admin", User.active.is_(True), User.id != user.id)) or 0
        if others == 0:
            raise Conflict(f"{user.email} is the last active admin; make another user admin first",
                           fields=[(("role" if "role" in changes else "active",), "the lab needs an active admin")])
    if "password" in changes:
        ended = set_password(db, user, changes.pop("password"))
        changes["password"] = "reset"
        changes["sessions_ended"] = ended
    for k, v in changes.items():
        if k not in ("password", "sessions_ended"):
            setattr(user, k, v)
    record(db, admin, "update", "user", user.id, changes, ip)
    db.commit()
    return user


# --- tokens -------------------------------------------------------------------------------------

def issue_token(db: Session, user: User, name: str = "", expires_days: float | None = None) -> tuple[ApiToken, str]:
    """Create a bearer token (flushed, not committed); the plain value is returned once and never stored."""
    raw = "gse_" + secrets.token_urlsafe(32)
    expires = utcnow() + dt.timedelta(days=expires_days) if expires_days else None
    tok = ApiToken(user_id=user.id, name=name, prefix=raw[:12], token_hash=_sha256(raw), expires_at=expires)
    db.add(tok)
    db.flush()
    return tok, raw


def token_state(tok: ApiToken) -> str:
    return _token_state(tok.revoked_at, tok.expires_at)


def _token_state(revoked_at: dt.datetime | None, expires_at: dt.datetime | None) -> str:
    if revoked_at is not None:
        return "revoked"
    if expires_at is not None and expires_at <= utcnow():
        return "expired"
    return "active"


def token_document(tok: ApiToken, user: User | None = None) -> dict[str, Any]:
    """A token as the API shows it (never its value); ``user``: its owner, when at hand."""
    owner = user or tok.user
    return {"id": tok.id, "user_id": tok.user_id, "user_email": owner.email if owner else None,
            "name": tok.name, "prefix": tok.prefix, "created_at": tok.created_at, "expires_at": tok.expires_at,
            "revoked_at": tok.revoked_at, "last_used_at": tok.last_used_at, "state": token_state(tok)}


def create_token(db: Session, user: User, name: str = "", expires_days: float | None = None, *,
                 ip: str = "") -> dict[str, Any]:
    """A user creates a token for themselves: its document with the plain ``token``; audited, committed."""
    tok, raw = issue_token(db, user, name, expires_days)
    record(db, user, "create", "token", tok.id, {"name": tok.name}, ip)
    db.commit()
    return {**token_document(tok, user), "token": raw}


def list_tokens(db: Session, user: User, limit: int, offset: int) -> dict[str, Any]:
    """The user's tokens (an admin's: everyone's) as a page of token documents."""
    stmt = select(ApiToken).options(selectinload(ApiToken.user)).order_by(ApiToken.id)
    if user.role != "admin":
        stmt = stmt.where(ApiToken.user_id == user.id)
    return page(db, stmt, limit, offset, lambda items: [token_document(t) for t in items])


def all_tokens(db: Session) -> list[ApiToken]:
    """Every token, with its user loaded."""
    return list(db.scalars(select(ApiToken).options(selectinload(ApiToken.user)).order_by(ApiToken.id)))


def revoke_token(db: Session, user: User, token_id: int, *, ip: str = "") -> dict[str, Any]:
    """Revoke one of the user's tokens (an admin: anyone's); someone else's is ``NotFound``. Revoking
    again changes nothing. Audited, committed; returns the token's document."""
    tok = db.get(ApiToken, token_id)
    if tok is None or (tok.user_id != user.id and user.role != "admin"):
        raise NotFound("token", token_id)
    if tok.revoked_at is None:
        tok.revoked_at = utcnow()
        record(db, user, "revoke", "token", tok.id, {}, ip)
        db.commit()
    return token_document(tok)


def revoke_token_by_id(db: Session, token_id: int) -> bool:
    """An operator revokes a token (not audited; the caller commits); False when there is none."""
    tok = db.get(ApiToken, token_id)
    if tok is None:
        return False
    if tok.revoked_at is None:
        tok.revoked_at = utcnow()
    return True


_TOKEN_AND_USER = (select(ApiToken, User).join(User, User.id == ApiToken.user_id)
                   .where(ApiToken.token_hash == bindparam("token_hash")))


def user_for_token(db: Session, raw: str) -> User:
    """The active user a bearer token belongs to, or ``NotAuthenticated`` saying why not."""
    # one query for the token and its user, built once (every scripted request pays for it)
    row = db.execute(_TOKEN_AND_USER, {"token_hash": _sha256(raw)}).first()
    if row is None:
        raise NotAuthenticated("the bearer token is not valid")
    tok, user = row
    _refuse_unless_usable(tok.revoked_at, tok.expires_at, user.active)
    now = utcnow()
    if _use_worth_noting(tok.last_used_at, now):
        tok.last_used_at = now
        db.commit()
    return user


class TokenHolder(NamedTuple):
    """A bearer token's user as a job submission needs it, read without the ORM."""

    id: int
    email: str
    role: str


_TOKENS = ApiToken.__table__
_USERS = User.__table__
_TOKEN_HOLDER = (select(_TOKENS.c.id, _TOKENS.c.revoked_at, _TOKENS.c.expires_at, _TOKENS.c.last_used_at,
                        _USERS.c.id, _USERS.c.email, _USERS.c.role, _USERS.c.active)
                 .join(_USERS, _USERS.c.id == _TOKENS.c.user_id)
                 .where(_TOKENS.c.token_hash == bindparam("token_hash")))
_TOKEN_USED = _TOKENS.update().where(_TOKENS.c.id == bindparam("token_id")).values(last_used_at=bindparam("now"))


def token_holder(db: Session, raw: str) -> TokenHolder:
    """``user_for_token`` in one Core statement on the session's connection: the same checks and
    refusals, and the token's last use noted the same way, for the job submission (whose start
    waits on it: ≈ 0.15 ms less than loading the two ORM objects)."""
    conn = db.connection()
    row = conn.execute(_TOKEN_HOLDER, {"token_hash": _sha256(raw)}).first()
    if row is None:
        raise NotAuthenticated("the bearer token is not valid")
    token_id, revoked_at, expires_at, last_used_at, user_id, email, role, active = row
    _refuse_unless_usable(revoked_at, expires_at, active)
    now = utcnow()
    if _use_worth_noting(last_used_at, now):
        conn.execute(_TOKEN_USED, {"token_id": token_id, "now": now})
        db.commit()
    return TokenHolder(user_id, email, role)


def _refuse_unless_usable(revoked_at: dt.datetime | None, expires_at: dt.datetime | None, active: bool) -> None:
    state = _token_state(revoked_at, expires_at)
    if state != "active":
        raise NotAuthenticated(f"the bearer token is {state}")
    if not active:
        raise NotAuthenticated("the token's user is disabled")


def _use_worth_noting(last_used_at: dt.datetime | None, now: dt.datetime) -> bool:
    """A token's last use is written at most once a minute (not a write per request)."""
    return last_used_at is None or (now - last_used_at).total_seconds() > 60


# --- browser sessions -----------------------------------------------------------------------------

def start_session(db: Session, user: User) -> tuple[str, str]:
    """Create a browser session (flushed, not committed); returns (cookie value, csrf token)."""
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
    """The unexpired browser session of a cookie value, or None."""
    if not raw:
        return None
    ws = db.scalar(select(WebSession).where(WebSession.session_hash == _sha256(raw)))
    if ws is None or ws.expires_at <= utcnow():
        return None
    return ws


def session_user(db: Session, ws: WebSession) -> User | None:
    """The active user of a browser session, or None (deleted or disabled)."""
    user = db.get(User, ws.user_id)
    return user if user is not None and user.active else None
