"""Liveness and readiness."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse

from backend.routers.common import ReleasingRoute
from backend.services.common import ping_database

router = APIRouter(route_class=ReleasingRoute, tags=["system"])


@router.get("/health", summary="The process is up")
async def health() -> dict:  # answered on the event loop: no I/O, no thread
    return {"status": "ok"}


@router.get("/ready", summary="Database, broker and artifact store are reachable",
            responses={503: {"description": "a dependency is down"}})
def ready():
    checks: dict[str, str] = {}
    try:
        ping_database()
        checks["database"] = "ok"
    except Exception as exc:
        checks["database"] = f"unreachable: {type(exc).__name__}"
    try:
        from workers.celery_app import app as celery_app

        with celery_app.connection_for_write() as conn:
            conn.ensure_connection(max_retries=1, timeout=2)
        checks["broker"] = "ok"
    except Exception as exc:
        checks["broker"] = f"unreachable: {type(exc).__name__}"
    try:
        from backend.storage import get_store

        get_store().ping()
        checks["store"] = "ok"
    except Exception as exc:
        checks["store"] = f"unreachable: {type(exc).__name__}"
    ok = all(v == "ok" for v in checks.values())
    return JSONResponse({"status": "ready" if ok else "unavailable", "checks": checks}, status_code=200 if ok else 503)
