"""Jobs: kinds, submission (with Idempotency-Key), status, log, live events, cancel."""

from __future__ import annotations

import asyncio
import json
from typing import Annotated, Literal

from fastapi import APIRouter, Depends, Header, Query, Request, Response
from fastapi.responses import StreamingResponse

from backend.auth import (
    SESSION_COOKIE,
    CurrentUser,
    SessionDep,
    Viewer,
    client_ip,
    role_at_least,
    sent_csrf_token,
    submitter,
)
from backend.errors import Problem
from backend.routers.common import IdPath, IdQuery, LimitQ, OffsetQ, ReleasingRoute
from backend.schemas import JobKindOut, JobOut, JobSubmit, LogOut, Page
from backend.services import jobs as job_service
from backend.services.common import session_factory
from backend.services.jobs import TERMINAL
from workers.registry import get_kind

router = APIRouter(route_class=ReleasingRoute, tags=["jobs"])


@router.get("/jobs/kinds", response_model=list[JobKindOut], summary="Job kinds and their parameter schemas")
def list_kinds(_u: Viewer):
    return job_service.kinds_document()


async def _credentials_sent(request: Request) -> None:
    """POST /jobs authenticates inside its one thread, in the job's own transaction; a request
    with no credentials at all is refused here first, on the event loop, before its body is read
    (as every route refuses it)."""
    if not request.headers.get("authorization") and not request.cookies.get(SESSION_COOKIE):
        raise Problem(401, "authentication required: log in or send a bearer token",
                      headers={"WWW-Authenticate": "Bearer"})


@router.post("/jobs", response_model=JobOut, status_code=201, dependencies=[Depends(_credentials_sent)],
             summary="Submit a job (validated before anything is queued)",
             responses={200: {"description": "the job an earlier submission with this Idempotency-Key created"},
                        401: {"description": "no or bad credentials"},
                        422: {"description": "a bad parameter, named"}, 503: {"description": "broker unreachable"}})
def submit_job(body: JobSubmit, request: Request,
               sent_csrf: Annotated[str | None, Depends(sent_csrf_token)],
               idempotency_key: Annotated[str | None, Header(max_length=200)] = None):
    # One thread for the whole submission (the job's start waits on it), with its own session:
    # authentication (the token and its user in one query), the job row and its audit row in one
    # commit, the send, the answer built from the row as committed.
    with session_factory()() as db:
        user = submitter(request, db, sent_csrf)
        try:
            kind = get_kind(body.kind)
        except KeyError as exc:
            raise Problem(422, str(exc.args[0]), errors=[{"loc": ["body", "kind"], "msg": "unknown kind"}]) from None
        if not role_at_least(user.role, kind.min_role):
            raise Problem(403, f"{kind.name} jobs need the {kind.min_role} role or higher; you are {user.role}")
        job, created = job_service.submit(db, body.kind, body.params, user_id=user.id,
                                          idempotency_key=idempotency_key, audit_by=user, ip=client_ip(request))
        doc = job_service.job_document(db, job, new=created)
    # serialised as every other job document is (through JobOut: UTC times end in "Z")
    return Response(JobOut.model_validate(doc).model_dump_json(), status_code=201 if created else 200,
                    media_type="application/json")


@router.get("/jobs", response_model=Page[JobOut], summary="List jobs, newest first")
def list_jobs(db: SessionDep, _u: Viewer, limit: LimitQ = 50, offset: OffsetQ = 0,
              status: Literal["queued", "running", "succeeded", "failed", "cancelled"] | None = None,
              kind: Annotated[str | None, Query(max_length=32)] = None,
              parent_id: IdQuery = None,
              top_level: bool = False):
    return job_service.list_jobs(db, limit, offset, status=status, kind=kind, parent_id=parent_id,
                                 top_level=top_level)


@router.get("/jobs/{job_id}", response_model=JobOut, summary="One job, with its result")
def read_job(job_id: IdPath, db: SessionDep, user: Viewer):
    # a failed job's traceback is for admins (and the log); everyone sees its reason
    return job_service.job_document(db, job_service.get_job(db, job_id), show_detail=role_at_least(user.role, "admin"))


@router.post("/jobs/{job_id}/cancel", response_model=JobOut, summary="Cancel a queued or running job")
def cancel_job(job_id: IdPath, request: Request, db: SessionDep, user: CurrentUser):
    job = job_service.cancel_by(db, job_id, user, ip=client_ip(request))  # Forbidden → 403
    return job_service.job_document(db, job)


@router.get("/jobs/{job_id}/log", response_model=LogOut, summary="Log lines after line number `since`")
def read_log(job_id: IdPath, db: SessionDep, _u: Viewer, since: Annotated[int, Query(ge=0, le=2_147_483_647)] = 0,
             limit: Annotated[int, Query(ge=1, le=5000)] = 1000):
    return job_service.log_page(db, job_id, since, limit)


@router.get("/jobs/{job_id}/events", summary="Server-sent events: progress, log lines, the end state",
            response_class=StreamingResponse, responses={200: {"content": {"text/event-stream": {}}}})
async def job_events(job_id: IdPath, request: Request, _u: Viewer,
                     interval_s: Annotated[float, Query(ge=0.1, le=10)] = 0.5):
    # database work stays off the event loop
    await asyncio.to_thread(job_service.job_exists, job_id)

    async def stream():
        since = 0
        last = None
        while True:
            if await request.is_disconnected():
                return
            doc, lines = await asyncio.to_thread(job_service.event_snapshot, job_id, since)
            for seq, line in lines:
                since = seq
                yield f"event: log\nid: {seq}\ndata: {json.dumps({'seq': seq, 'line': line})}\n\n"
            state = (doc["status"], doc["progress"]["fraction"], doc["progress"]["message"])
            if state != last:
                last = state
                yield f"event: progress\ndata: {JobOut.model_validate(doc).model_dump_json()}\n\n"
            if doc["status"] in TERMINAL:
                yield f"event: end\ndata: {json.dumps({'status': doc['status']})}\n\n"
                return
            await asyncio.sleep(interval_s)

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})
