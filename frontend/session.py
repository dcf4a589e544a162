"""Who is looking at a page: the browser session cookie, or a redirect to the login page.

Pages accept only the session cookie (scripts use the API with tokens). Logging in and out here
uses the same session records, audit events and CSRF token as ``/api/v1/auth/login``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any
from urllib.parse import quote

from fastapi import Depends, Request

from backend.auth import SESSION_COOKIE, SessionDep, role_at_least, session_for_cookie
from backend.services import dashboard
from backend.services.common import release_connection as release


class LoginRequired(Exception):
    def __init__(self, next_url: str):
        self.login_url = "/login" + (f"?next={quote(next_url, safe='/?=&')}" if next_url and next_url != "/" else "")


@dataclass
class Viewer:
    """The logged-in user of a page request and the session's CSRF token (for forms and fetch)."""

    user: Any  # the user's row (backend.db.models.User)
    csrf: str

    def can(self, minimum: str) -> bool:
        return role_at_least(self.user.role, minimum)

    @property
    def role(self) -> str:
        return self.user.role


def _page_viewer(request: Request, db: SessionDep) -> Viewer:
    try:
        ws = session_for_cookie(db, request.cookies.get(SESSION_COOKIE))
        user = dashboard.user(db, ws.user_id) if ws is not None else None
    finally:
        release(db)
    if ws is None or user is None or not user.active:
        target = request.url.path + (f"?{request.url.query}" if request.url.query else "")
        raise LoginRequired(target)
    request.state.user = user
    return Viewer(user, ws.csrf_token)


_page_viewer.minimum_role = "viewer"  # every page needs a logged-in user, any role
PageViewer = Annotated[Viewer, Depends(_page_viewer)]


def safe_next(url: str | None) -> str:
    """Only same-site paths are followed after login (no open redirect)."""
    if not url or not url.startswith("/") or url.startswith("//") or "\\" in url:
        return "/"
    return url
