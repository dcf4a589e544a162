"""What services, parameter checks and the job runner raise when a request cannot be done: domain
errors, with no HTTP in them. The API maps them to problem+json in one place (``backend.errors``),
the dashboard to its error page in one place (``frontend.web``), the CLI to a message and an exit
code, and the runner to a failed job with the reason.

Each names what was wrong (``detail``) and, where a field of the request is at fault, which one
(``fields``: a path such as ``("params", "duration_s")`` with its message, and optionally a dict of
figures about it)."""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any


class DomainError(Exception):
    """A request the lab cannot do, with the reason a person can act on."""

    title: str | None = None  # a short name for the kind of refusal, where the default is too vague

    def __init__(self, detail: str, *, fields: Sequence[tuple] = (),
                 field: str | None = None, retry_after_s: float | None = None, title: str | None = None,
                 job_id: int | None = None):
        self.detail = detail
        loc = [(tuple(f[0]), f[1], dict(f[2]) if len(f) > 2 else {}) for f in fields]
        if field is not None:  # "params.duration_s" → ("params", "duration_s")
            loc.insert(0, (tuple(field.split(".")), detail, {}))
        self.fields = loc
        self.retry_after_s = retry_after_s
        if title is not None:
            self.title = title
        self.job_id = job_id  # the job a refusal concerns, where one was made (a broker that was down)
        super().__init__(detail)

    def field_errors(self) -> list[dict[str, Any]]:
        return [{"loc": list(path), "msg": msg, **extra} for path, msg, extra in self.fields]


class Invalid(DomainError):
    """A value that is wrong: out of range, malformed, inconsistent with the lab's data."""


class Unsuitable(Invalid):
    """A capture that fails the paper's suitability rule for the robot."""

    title = "Unsuitable Capture"


class NotFound(DomainError):
    """An id or name that names nothing: ``NotFound("trial", 5)`` says "trial 5 does not exist";
    ``NotFound("trial 5 has no cycle curves")`` says what is missing in its own words."""

    def __init__(self, what: str, ident: Any = ..., **kw):
        super().__init__(what if ident is ... else f"{what} {ident!s} does not exist", **kw)


class Conflict(DomainError):
    """The request clashes with what exists (a name already taken, a state that forbids it)."""


class Forbidden(DomainError):
    """The user's role does not allow it."""


class TooLarge(DomainError):
    """Over a size limit."""


class UnsupportedFormat(DomainError):
    """A file in a format the lab does not read."""


class TooManyQueued(DomainError):
    """A per-user limit on waiting work."""


class Unavailable(DomainError):
    """A part the lab needs is down or busy (the broker, the store); worth trying again."""


class StorageFull(Unavailable):
    """The artifact store has no space left."""


_SERVER_PATH = re.compile(r"(?<![\w/:.])(?:[A-Za-z]:\\|/)(?:tmp|var|home|root|usr|work|opt|srv|private|proc|etc|mnt|run|data|Users)"
                          r"(?:[/\\][^\s'\"`:,;()\[\]<>]*)*")


def scrub_paths(text: str | None) -> str | None:
    """A message for users without the server's file-system paths: each becomes its last part
    (a temporary upload folder's full path told a probe where the lab keeps its files)."""
    if not text:
        return text
    return _SERVER_PATH.sub(lambda m: "…/" + re.split(r"[/\\]", m.group(0).rstrip("/\\"))[-1], text)


__all__ = ["scrub_paths", "DomainError", "Invalid", "Unsuitable", "NotFound", "Conflict", "Forbidden", "TooLarge",
           "UnsupportedFormat", "TooManyQueued", "Unavailable", "StorageFull"]
