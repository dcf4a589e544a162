"""What every router shares: bounded ids and page parameters, and the route class that hands a
request's database connection back before FastAPI serialises the response (the ids and the route
class are defined in ``backend.routes``, which the pages share; pagination is
``backend.services.common.page``)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Query

from backend.routes import MAX_ID, IdPath, IdQuery, ReleasingRoute

__all__ = ["MAX_ID", "IdPath", "IdQuery", "LimitQ", "OffsetQ", "ReleasingRoute"]

LimitQ = Annotated[int, Query(ge=1, le=500, description="page size (≤ 500)")]
OffsetQ = Annotated[int, Query(ge=0, le=10_000_000, description="items to skip")]
