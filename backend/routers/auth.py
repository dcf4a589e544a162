"""Login and logout, the current user, users (admin) and API tokens."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from backend.auth import (
    SESSION_COOKIE,
    Admin,
    CurrentUser,
    SessionDep,
    clear_session_cookies,
    client_ip,
    refused,
    set_session_cookies,
)
from backend.routers.common import IdPath, LimitQ, OffsetQ, ReleasingRoute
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
from backend.services import users
from backend.services.users import NotAuthenticated

router = APIRouter(route_class=ReleasingRoute, tags=["auth"])


@router.post("/auth/login", response_model=LoginOut, summary="Log in (sets the browser session cookie)")
def login(body: LoginIn, request: Request, response: Response, db: SessionDep):
    try:
        done = users.log_in(db, body.email, body.password, ip=client_ip(request), via="api")
    except NotAuthenticated as exc:
        raise refused(exc) from None
    set_session_cookies(response, done.cookie, done.csrf)
    return {"user": done.user, "csrf_token": done.csrf}


@router.post("/auth/logout", status_code=204, summary="End the browser session")
def logout(request: Request, response: Response, db: SessionDep, user: CurrentUser):
    users.log_out(db, user, request.cookies.get(SESSION_COOKIE), ip=client_ip(request))
    clear_session_cookies(response)
    response.status_code = 204
    return response


@router.post("/auth/token", response_model=TokenCreated, status_code=201,
             summary="Exchange e-mail and password for a bearer token (shown once)")
def token_from_password(body: TokenExchange, request: Request, db: SessionDep):
    try:
        return users.token_for_password(db, body.email, body.password, name=body.name,
                                        expires_days=body.expires_days, ip=client_ip(request))
    except NotAuthenticated as exc:
        raise refused(exc) from None


@router.get("/auth/me", response_model=UserOut, summary="The user this request authenticates as")
def me(user: CurrentUser):
    return user


@router.post("/auth/password", status_code=204, summary="Change your own password",
             description="Needs the current password. Ends your other browser sessions (this one stays "
                         "logged in); API tokens stay valid — revoke them separately if they may have leaked.")
def change_password(body: PasswordChange, request: Request, response: Response, db: SessionDep,
                    user: CurrentUser):
    users.change_own_password(db, user, body.current_password, body.new_password,
                              web_session_id=getattr(request.state, "web_session_id", None), ip=client_ip(request))
    response.status_code = 204
    return response


# --- users (admin) --------------------------------------------------------------------------

@router.get("/users", response_model=Page[UserOut], summary="List users (admin)")
def list_users(db: SessionDep, _admin: Admin, limit: LimitQ = 50, offset: OffsetQ = 0):
    return users.list_users(db, limit, offset)


@router.post("/users", response_model=UserOut, status_code=201, summary="Create a user (admin)")
def add_user(body: UserCreate, request: Request, db: SessionDep, admin: Admin):
    # Invalid → 422, Conflict → 409
    return users.add_user(db, admin, body.email, body.role, body.password, ip=client_ip(request))


@router.patch("/users/{user_id}", response_model=UserOut, summary="Change a user's role, state or password (admin)")
def update_user(user_id: IdPath, body: UserUpdate, request: Request, db: SessionDep, admin: Admin):
    # null means "leave as it is" (none of these fields may be emptied)
    return users.update_user(db, admin, user_id, body.model_dump(exclude_unset=True), ip=client_ip(request))


# --- tokens ----------------------------------------------------------------------------------

@router.get("/tokens", response_model=Page[TokenOut], summary="List your tokens (admins: everyone's)")
def list_tokens(db: SessionDep, user: CurrentUser, limit: LimitQ = 50, offset: OffsetQ = 0):
    return users.list_tokens(db, user, limit, offset)


@router.post("/tokens", response_model=TokenCreated, status_code=201, summary="Create a token for yourself (shown once)")
def create_token(body: TokenCreate, request: Request, db: SessionDep, user: CurrentUser):
    return users.create_token(db, user, body.name, body.expires_days, ip=client_ip(request))


@router.delete("/tokens/{token_id}", response_model=TokenOut, summary="Revoke a token")
def revoke_token(token_id: IdPath, request: Request, db: SessionDep, user: CurrentUser):
    return users.revoke_token(db, user, token_id, ip=client_ip(request))


# --- audit (admin) ---------------------------------------------------------------------------

@router.get("/audit", response_model=Page[AuditOut], summary="Audit events, newest first (admin)")
def list_audit(db: SessionDep, _admin: Admin, limit: LimitQ = 100, offset: OffsetQ = 0,
               action: str | None = None, entity: str | None = None):
    return users.list_audit(db, limit, offset, action, entity)
