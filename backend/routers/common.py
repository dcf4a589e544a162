"""What every router shares: bounded ids, pagination, and the route class that hands a
request's database connection back before FastAPI serialises the response (the last two
defined in ``backend.routes``, which the pages share)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Query
from sqlalchemy import Select, func, select
from sqlalchemy.orm import Session

from backend.routes import MAX_ID, IdPath, IdQuery, ReleasingRoute

__all__ = ["MAX_ID", "IdPath", "IdQuery", "LimitQ", "OffsetQ", "ReleasingRoute", "paginate"]

LimitQ = Annotated[int, Query(ge=1, le=500, description="page size (≤ 500)")]
OffsetQ = Annotated[int, Query(ge=0, le=10_000_000, description="items to skip")]


def paginate(db: Session, stmt: Select, limit: int, offset: int) -> tuple[list, int]:
    total = db.scalar(select(func.count()).select_from(stmt.order_by(None).subquery())) or 0
    items = list(db.scalars(stmt.limit(limit).offset(offset)))
    return items, int(total)
