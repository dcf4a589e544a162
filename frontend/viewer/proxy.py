"""``/viewer/{trial_id}/…`` on the backend's own port: the viser client's page (HTTP) and its
WebSocket, forwarded to that trial's viser server on a loopback port.

The prefix is stripped before forwarding (the viser server serves ``/`` and ignores the path of
the WebSocket), and the ``viser-v<version>`` subprotocol the browser asks for is passed on and
echoed back. Both are checked against the browser session (or a bearer token for HTTP): the
same "viewer or higher" rule as reading the trial through the API.
"""

from __future__ import annotations

import asyncio
import gzip
import logging

import httpx
import websockets
from fastapi import APIRouter, Request, WebSocket
from fastapi.responses import RedirectResponse, Response
from starlette.websockets import WebSocketDisconnect

from backend.auth import SESSION_COOKIE, Viewer, role_at_least, session_for_cookie
from backend.errors import Problem
from backend.routes import IdPath, ReleasingRoute
from backend.services.viewer import active_user
from frontend.safety import add_nonce_to_scripts, request_nonce, viewer_policy
from frontend.viewer.pool import SECRET_HEADER, VIEW_SECRET, TooManyViewers, TrialNotFound, ViewerPool
from frontend.viewer.scene import with_notice_hidden

log = logging.getLogger("gse.viewer")

HOP_BY_HOP = {"connection", "keep-alive", "transfer-encoding", "upgrade", "content-length", "te", "trailer"}


def _pool(app) -> ViewerPool:
    return app.state.viewer_pool


async def _entry(request_app, trial_id: int, user_id: int | None = None):
    try:
        return await asyncio.to_thread(_pool(request_app).get, trial_id, user_id)
    except TrialNotFound:
        raise Problem(404, f"trial {trial_id} does not exist") from None
    except TooManyViewers as exc:
        raise Problem(429, str(exc), headers={"Retry-After": "60"}) from None


def _ws_user(websocket: WebSocket):
    """The logged-in user (viewer or higher) of the WebSocket's session cookie, or None."""
    cookie = websocket.cookies.get(SESSION_COOKIE)
    user = active_user(lambda db: session_for_cookie(db, cookie))
    return user if user is not None and role_at_least(user.role, "viewer") else None


def _same_origin(websocket: WebSocket) -> bool:
    origin = websocket.headers.get("origin")
    if not origin:
        return True  # not a browser
    host = websocket.headers.get("host", "")
    return origin.split("://", 1)[-1].rstrip("/") == host


def build_router() -> APIRouter:
    router = APIRouter(route_class=ReleasingRoute, include_in_schema=False)

    @router.get("/viewer/{trial_id}")
    async def viewer_root(trial_id: IdPath):
        return RedirectResponse(f"/viewer/{trial_id}/", status_code=307)

    @router.get("/viewer/{trial_id}/{path:path}")
    async def viewer_http(trial_id: IdPath, path: str, request: Request, user: Viewer):
        entry = await _entry(request.app, trial_id, user.id)
        url = f"http://127.0.0.1:{entry.port}/{path}"
        headers = {k: v for k, v in request.headers.items() if k.lower() in ("accept", "accept-encoding")}
        headers[SECRET_HEADER] = VIEW_SECRET
        async with httpx.AsyncClient(timeout=30) as client:
            async with client.stream("GET", url, params=request.query_params, headers=headers) as upstream:
                html = upstream.headers.get("content-type", "").lower().startswith("text/html")
                if html:  # decoded, to give its scripts this response's nonce
                    body = b"".join([chunk async for chunk in upstream.aiter_bytes()])
                else:
                    body = b"".join([chunk async for chunk in upstream.aiter_raw()])  # still compressed, as sent
        out = {k: v for k, v in upstream.headers.items() if k.lower() not in HOP_BY_HOP}
        out["cache-control"] = "no-store"
        if html:
            nonce = request_nonce(request)
            page = with_notice_hidden(body.decode("utf-8"), live=True)
            body = add_nonce_to_scripts(page, nonce).encode("utf-8")
            out = {k: v for k, v in out.items() if k.lower() != "content-encoding"}
            if "gzip" in request.headers.get("accept-encoding", ""):
                body = gzip.compress(body, compresslevel=5)
                out["content-encoding"] = "gzip"
            out["content-security-policy"] = viewer_policy(nonce)
        return Response(body, status_code=upstream.status_code, headers=out)

    @router.websocket("/viewer/{trial_id}")
    @router.websocket("/viewer/{trial_id}/{path:path}")
    async def viewer_ws(websocket: WebSocket, trial_id: IdPath, path: str = ""):
        user = await asyncio.to_thread(_ws_user, websocket)
        if user is None or not _same_origin(websocket):
            await websocket.close(code=1008, reason="log in to open the 3D view")
            return
        try:
            entry = await asyncio.to_thread(_pool(websocket.app).get, trial_id, user.id)
        except TrialNotFound:
            await websocket.close(code=1008, reason=f"trial {trial_id} does not exist")
            return
        except TooManyViewers as exc:
            await websocket.close(code=1008, reason=str(exc)[:120])
            return
        wanted = [p for p in websocket.scope.get("subprotocols", []) if p.startswith("viser-v")]
        pool = _pool(websocket.app)
        try:
            upstream = await websockets.connect(f"ws://127.0.0.1:{entry.port}/", subprotocols=wanted or None,
                                                additional_headers={SECRET_HEADER: VIEW_SECRET},
                                                max_size=50 * 1024 * 1024, compression=None, open_timeout=10)
        except (OSError, websockets.WebSocketException) as exc:
            log.warning("viewer upstream for trial %s unreachable: %s", trial_id, exc)
            await websocket.close(code=1011, reason="the 3D view is not available")
            return
        await websocket.accept(subprotocol=upstream.subprotocol)
        pool.connected(entry, +1)

        async def browser_to_viser():
            while True:
                msg = await websocket.receive()
                if msg["type"] == "websocket.disconnect":
                    return
                data = msg.get("bytes")
                await upstream.send(data if data is not None else msg.get("text", ""))

        async def viser_to_browser():
            async for data in upstream:
                if isinstance(data, bytes):
                    await websocket.send_bytes(data)
                else:
                    await websocket.send_text(data)

        tasks = [asyncio.create_task(browser_to_viser()), asyncio.create_task(viser_to_browser())]
        try:
            done, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            for t in pending:
                t.cancel()
            for t in done:
                exc = t.exception()
                if exc is not None and not isinstance(exc, (WebSocketDisconnect, websockets.ConnectionClosed)):
                    log.debug("viewer proxy for trial %s ended: %r", trial_id, exc)
        finally:
            pool.connected(entry, -1)
            await upstream.close()
            try:
                await websocket.close()
            except Exception:  # the browser is already gone
                pass

    return router
