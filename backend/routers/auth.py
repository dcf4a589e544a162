"""Login and logout, the current user, users (admin) and API tokens."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response
from sqlalchemy import func, select

from backend.auth import (
    SESSION_COOKIE,
    Admin,
    CurrentUser,
    SessionDep,
    audit,
    check_login,
    clear_session_cookies,
    create_user,
    end_session,
    issue_token,
    set_password,
    set_session_cookies,
    start_session,
    token_state,
    verify_password,
)
from backend.db.models import ApiToken, AuditEvent, User, WebSession, utcnow
from backend.errors import Problem, not_found
from backend.routers.common import IdPath, LimitQ, OffsetQ, ReleasingRoute, paginate
from backend.schemas import (
    AuditOut,
    LoginIn,
    LoginOut,
    Page,
    PasswordChange,
    TokenCreate,
    TokenCreated,
    TokenExchange,
    TokenOut,
    UserCreate,
    UserOut,
    UserUpdate,
)

router = APIRouter(route_class=ReleasingRoute, tags=["auth"])


def _check_login(db, request: Request, email: str, password: str) -> User:
    return check_login(db, request, email, password, via="api")


@router.post("/auth/login", response_model=LoginOut, summary="Log in (sets the browser session cookie)")
def login(body: LoginIn, request: Request, response: Response, db: SessionDep):
    user = _check_login(db, request, body.email, body.password)
    raw, csrf = start_session(db, user)
    audit(db, user, "login", "user", user.id, {"via": "session"}, request)
    db.commit()
    set_session_cookies(response, raw, csrf)
    return {"user": user, "csrf_token": csrf}


@router.post("/auth/logout", status_code=204, summary="End the browser session")
def logout(request: Request, response: Response, db: SessionDep, user: CurrentUser):
    raw = request.cookies.get(SESSION_COOKIE)
    if raw:
        end_session(db, raw)
    audit(db, user, "logout", "user", user.id, {}, request)
    db.commit()
    clear_session_cookies(response)
    response.status_code = 204
    return response


@router.post("/auth/token", response_model=TokenCreated, status_code=201,
             summary="Exchange e-mail and password for a bearer token (shown once)")
def token_from_password(body: TokenExchange, request: Request, db: SessionDep):
    user = _check_login(db, request, body.email, body.password)
    tok, raw = issue_token(db, user, body.name, body.expires_days)
    audit(db, user, "login", "user", user.id, {"via": "token", "token_id": tok.id}, request)
    audit(db, user, "create", "token", tok.id, {"name": tok.name}, request)
    db.commit()
    return {**_token_doc(tok, user), "token": raw}


@router.get("/auth/me", response_model=UserOut, summary="The user this request authenticates as")
def me(user: CurrentUser):
    return user


@router.post("/auth/password", status_code=204, summary="Change your own password",
             description="Needs the current password. Ends your other browser sessions (this one stays "
                         "logged in); API tokens stay valid — revoke them separately if they may have leaked.")
def change_password(body: PasswordChange, request: Request, response: Response, db: SessionDep,
                    user: CurrentUser):
    if not verify_password(user.password_hash, body.current_password):
        audit(db, user, "password_change_failed", "user", user.id, {}, request)
        db.commit()
        raise Problem(422, "the current password is wrong",
                      errors=[{"loc": ["body", "current_password"], "msg": "does not match"}])
    if body.new_password == body.current_password:
        raise Problem(422, "the new password is the same as the current one",
                      errors=[{"loc": ["body", "new_password"], "msg": "same as the current password"}])
    sid = getattr(request.state, "web_session_id", None)
    ended = set_password(db, user, body.new_password, keep_session=db.get(WebSession, sid) if sid else None)
    audit(db, user, "password_change", "user", user.id, {"sessions_ended": ended}, request)
    db.commit()
    response.status_code = 204
    return response


# --- users (admin) --------------------------------------------------------------------------

@router.get("/users", response_model=Page[UserOut], summary="List users (admin)")
def list_users(db: SessionDep, _admin: Admin, limit: LimitQ = 50, offset: OffsetQ = 0):
    items, total = paginate(db, select(User).order_by(User.id), limit, offset)
    return {"items": items, "total": total, "limit": limit, "offset": offset}


@router.post("/users", response_model=UserOut, status_code=201, summary="Create a user (admin)")
def add_user(body: UserCreate, request: Request, db: SessionDep, admin: Admin):
    user = create_user(db, body.email, body.role, body.password)  # Invalid → 422, Conflict → 409
    audit(db, admin, "create", "user", user.id, {"email": user.email, "role": user.role}, request)
    db.commit()
    return user


@router.patch("/users/{user_id}", response_model=UserOut, summary="Change a user's role, state or password (admin)")
def update_user(user_id: IdPath, body: UserUpdate, request: Request, db: SessionDep, admin: Admin):
    user = db.get(User, user_id)
    if user is None:
        raise not_found("user", user_id)
    # null means "leave as it is" (none of these fields may be emptied)
    changes = {k: v for k, v in body.model_dump(exclude_unset=True).items() if v is not None}
    demoted = changes.get("role", user.role) != "admin" or changes.get("active", user.active) is False
    if user.role == "admin" and user.active and demoted:
        others = db.scalar(select(func.count()).select_from(User).where(
            User.role == "admin", User.active.is_(True), User.id != user.id)) or 0
        if others == 0:
            raise Problem(409, f"{user.email} is the last active admin; make another user admin first",
                          errors=[{"loc": ["body", "role" if "role" in changes else "active"],
                                   "msg": "the lab needs an active admin"}])
    if "password" in changes:
        ended = set_password(db, user, changes.pop("password"))
        changes["password"] = "reset"
        changes["sessions_ended"] = ended
    for k, v in changes.items():
        if k not in ("password", "sessions_ended"):
            setattr(user, k, v)
    audit(db, admin, "update", "user", user.id, changes, request)
    db.commit()
    return user


# --- tokens ----------------------------------------------------------------------------------

def _token_doc(tok: ApiToken, user: User | None = None) -> dict:
    return {"id": tok.id, "user_id": tok.user_id, "user_email": (user or tok.user).email if (user or tok.user) else None,
            "name": tok.name, "prefix": tok.prefix, "created_at": tok.created_at, "expires_at": tok.expires_at,
            "revoked_at": tok.revoked_at, "last_used_at": tok.last_used_at, "state": token_state(tok)}


@router.get("/tokens", response_model=Page[TokenOut], summary="List your tokens (admins: everyone's)")
def list_tokens(db: SessionDep, user: CurrentUser, limit: LimitQ = 50, offset: OffsetQ = 0):
    stmt = select(ApiToken).order_by(ApiToken.id)
    if user.role != "admin":
        stmt = stmt.where(ApiToken.user_id == user.id)
    items, total = paginate(db, stmt, limit, offset)
    return {"items": [_token_doc(t) for t in items], "total": total, "limit": limit, "offset": offset}


@router.post("/tokens", response_model=TokenCreated, status_code=201, summary="Create a token for yourself (shown once)")
def create_token(body: TokenCreate, request: Request, db: SessionDep, user: CurrentUser):
    tok, raw = issue_token(db, user, body.name, body.expires_days)
    audit(db, user, "create", "token", tok.id, {"name": tok.name}, request)
    db.commit()
    return {**_token_doc(tok, user), "token": raw}


@router.delete("/tokens/{token_id}", response_model=TokenOut, summary="Revoke a token")
def revoke_token(token_id: IdPath, request: Request, db: SessionDep, user: CurrentUser):
    tok = db.get(ApiToken, token_id)
    if tok is None or (tok.user_id != user.id and user.role != "admin"):
        raise not_found("token", token_id)
    if tok.revoked_at is None:
        tok.revoked_at = utcnow()
        audit(db, user, "revoke", "token", tok.id, {}, request)
        db.commit()
    return _token_doc(tok)


# --- audit (admin) ---------------------------------------------------------------------------

@router.get("/audit", response_model=Page[AuditOut], summary="Audit events, newest first (admin)")
def list_audit(db: SessionDep, _admin: Admin, limit: LimitQ = 100, offset: OffsetQ = 0,
               action: str | None = None, entity: str | None = None):
    stmt = select(AuditEvent).order_by(AuditEvent.id.desc())
    if action:
        stmt = stmt.where(AuditEvent.action == action)
    if entity:
        stmt = stmt.where(AuditEvent.entity == entity)
    items, total = paginate(db, stmt, limit, offset)
    return {"items": items, "total": total, "limit": limit, "offset": offset}
