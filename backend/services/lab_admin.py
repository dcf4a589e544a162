"""Page documents of looking after the lab: one prosthesis, the users, API tokens, the audit log."""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from backend.db.models import ROLES, ApiToken, AuditEvent, Prosthesis, Trial, User
from backend.services.errors import NotFound

__all__ = ["ROLES", "account_tokens", "audit_document", "prosthesis_document", "users_document"]


def prosthesis_document(db: Session, slug: str) -> dict[str, Any]:
    """A prosthesis row and how many simulated trials it has."""
    p = db.scalar(select(Prosthesis).where(Prosthesis.slug == slug))
    if p is None:
        raise NotFound("prosthesis", slug)
    n_sim = db.scalar(select(func.count()).select_from(Trial).where(Trial.prosthesis_id == p.id,
                                                                    Trial.source == "simulated")) or 0
    return {"p": p, "n_simulated": n_sim}


def users_document(db: Session) -> dict[str, Any]:
    """Every user, and each one's count of API tokens not revoked."""
    users = list(db.scalars(select(User).order_by(User.id)))
    tokens = dict(db.execute(select(ApiToken.user_id, func.count(ApiToken.id))
                             .where(ApiToken.revoked_at.is_(None)).group_by(ApiToken.user_id)).all())
    return {"users": users, "tokens": tokens}


def account_tokens(db: Session, user_id: int | None, limit: int = 500) -> list[ApiToken]:
    """API tokens, newest first: one user's, or everyone's (``user_id`` None), with their users loaded."""
    from sqlalchemy.orm import selectinload

    stmt = select(ApiToken).options(selectinload(ApiToken.user)).order_by(ApiToken.id.desc())
    if user_id is not None:
        stmt = stmt.where(ApiToken.user_id == user_id)
    return list(db.scalars(stmt.limit(limit)))


def audit_document(db: Session, *, action: str, entity: str, actor: str, offset: int, page: int) -> dict[str, Any]:
    """A page of audit events, newest first, under the filters, and the choices of each filter."""
    stmt = select(AuditEvent).order_by(AuditEvent.id.desc())
    if action:
        stmt = stmt.where(AuditEvent.action == action)
    if entity:
        stmt = stmt.where(AuditEvent.entity == entity)
    if actor:
        stmt = stmt.where(AuditEvent.actor == actor)
    total = db.scalar(select(func.count()).select_from(stmt.order_by(None).subquery())) or 0
    events = list(db.scalars(stmt.limit(page).offset(offset)))
    choices = {"actions": list(db.scalars(select(AuditEvent.action).distinct().order_by(AuditEvent.action))),
               "entities": [e for e in db.scalars(select(AuditEvent.entity).distinct().order_by(AuditEvent.entity)) if e],
               "actors": list(db.scalars(select(AuditEvent.actor).distinct().order_by(AuditEvent.actor)))}
    return {"events": events, "total": total, "choices": choices}
