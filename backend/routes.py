"""What every router and every page shares: bounded ids, and the route class that hands a request's
database connection back before FastAPI serialises the response."""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from typing import Annotated

from fastapi import Path, Query
from fastapi.routing import APIRoute

from backend.services.common import release_sessions

MAX_ID = 2_147_483_647  # ids are 32-bit on every backend
IdPath = Annotated[int, Path(ge=1, le=MAX_ID)]
IdQuery = Annotated[int | None, Query(ge=1, le=MAX_ID)]


# --- connections are held only by running threads ---------------------------------------------

def _releasing(endpoint: Callable) -> Callable:
    @functools.wraps(endpoint)
    def call(*args, **kwargs):
        try:
            result = endpoint(*args, **kwargs)
        except BaseException:
            release_sessions(kwargs.values(), failed=True)
            raise
        release_sessions(kwargs.values(), failed=False)
        return result

    return call


class ReleasingRoute(APIRoute):
    """A synchronous endpoint runs in a pool thread, and FastAPI then validates its response in
    another; between the two the request waits for a free thread. Were its session to keep its
    connection through that wait, waiting requests could hold the whole connection pool while
    every thread waits for a connection: a deadlock under load. So a read-only transaction ends
    when the endpoint returns (a failed one is rolled back) and the connection goes back to the
    pool; anything still needed afterwards is loaded on a running thread."""

    def __init__(self, path: str, endpoint: Callable, **kwargs):
        if not (inspect.iscoroutinefunction(endpoint) or inspect.isasyncgenfunction(endpoint)
                or inspect.isgeneratorfunction(endpoint)):
            endpoint = _releasing(endpoint)
        super().__init__(path, endpoint, **kwargs)
