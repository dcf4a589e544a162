"""The registry of job kinds: each kind's parameter schema, queue, minimum role and runner.

Light to import (pydantic only): the API validates submissions and serves ``GET /jobs/kinds``
from it; the worker looks up the runner by kind. Runners live in ``workers.kinds.<module>``
and are imported only by the worker.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ConfigDict


class Params(BaseModel):
    """Base of every kind's parameters: unknown keys are refused, so typos are caught."""

    model_config = ConfigDict(extra="forbid")


@dataclass(frozen=True)
class JobKind:
    name: str
    queue: str  # "short" or "long"
    params: type[Params]
    runner: str  # "module:function", imported lazily by the worker
    min_role: str = "clinician"
    description: str = ""
    # Optional check of references against the database, run at submission:
    # check(db, params) raises backend.services.errors.Invalid(...) naming the bad parameter.
    check: Callable[[Any, Params], None] | None = None

    def load_runner(self) -> Callable[..., dict[str, Any]]:
        module, _, func = self.runner.partition(":")
        return getattr(importlib.import_module(module), func)


KINDS: dict[str, JobKind] = {}


def register(kind: JobKind) -> JobKind:
    if kind.queue not in ("short", "long"):
        raise ValueError(f"job kind {kind.name}: queue must be short or long")
    KINDS[kind.name] = kind
    return kind


def get_kind(name: str) -> JobKind:
    try:
        return KINDS[name]
    except KeyError:
        raise KeyError(f"unknown job kind {name!r} (known: {', '.join(sorted(KINDS))})") from None


# Importing the parameter modules registers the kinds.
from workers import params as _params  # noqa: E402,F401
