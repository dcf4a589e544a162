"""The layers of docs/architecture.md, checked on the source: what each part may import.

- ``gse`` (the science core) knows nothing of the web, the database or the job system.
- Services, the parameter checks, the runner and the job kinds raise domain errors
  (``backend.services.errors``) and import nothing HTTP: no FastAPI or Starlette, no
  ``backend.errors`` (the API edge's mapping), no routers, no pages.
- The dashboard (``frontend``) renders what the services give it: it imports no router.
- Only ``backend/services``, ``backend/db`` and ``migrations`` talk to the database (SQLAlchemy, the ORM
  models, sessions). ``DATABASE_DEBT`` would list a module that still did, to be moved behind a
  service; it is empty, and a module that no longer needs an entry fails the test until removed.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

HTTP = ("fastapi", "starlette", "backend.errors", "backend.routers", "backend.app", "frontend")
DATABASE = ("sqlalchemy", "backend.db.models", "backend.db.session")
# the embedded broker's transport speaks SQL to the broker's own file, not to the lab's database
DATABASE_HOMES = ("backend/services/", "backend/db/", "migrations/", "workers/sqlite_broker.py")
DATABASE_DEBT: set[str] = set()
# catching the database's errors (the API edge maps "busy" to 503) and closing a forked worker's
# connections are not talking to it
NOT_QUERIES = ("sqlalchemy.exc", "backend.db.session.dispose_all")


def _modules(*folders: str) -> list[Path]:
    return sorted(p for f in folders for p in (ROOT / f).rglob("*.py"))


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


def _hits(names: set[str], banned: tuple[str, ...], allowed: tuple[str, ...] = ()) -> list[str]:
    inside = lambda n, prefixes: any(n == b or n.startswith(b + ".") for b in prefixes)  # noqa: E731
    # "from sqlalchemy.exc import X" also records "sqlalchemy.exc" and its parent is not imported
    return sorted(n for n in names if inside(n, banned) and not inside(n, allowed)
                  and not any(a.startswith(n + ".") for a in allowed))


def _rel(p: Path) -> str:
    return p.relative_to(ROOT).as_posix()


def test_the_science_core_knows_nothing_of_the_web_the_database_or_the_jobs():
    banned = ("backend", "workers", "frontend", "sqlalchemy", "fastapi", "starlette", "celery", "kombu", "alembic")
    bad = {_rel(p): h for p in _modules("gse") if (h := _hits(_imports(p), banned))}
    assert not bad, bad


def test_services_checks_runner_and_kinds_import_nothing_http():
    bad = {_rel(p): h for p in _modules("backend/services", "workers") if (h := _hits(_imports(p), HTTP))}
    assert not bad, bad


def test_the_dashboard_imports_no_router():
    bad = {_rel(p): h for p in _modules("frontend") if (h := _hits(_imports(p), ("backend.routers",)))}
    assert not bad, bad


def test_only_the_services_and_the_database_layer_talk_to_the_database():
    users = {_rel(p) for p in _modules("backend", "frontend", "workers")
             if not _rel(p).startswith(DATABASE_HOMES) and _hits(_imports(p), DATABASE, NOT_QUERIES)}
    new = sorted(users - DATABASE_DEBT)
    assert not new, f"these modules reach the database directly; go through a service in backend/services: {new}"
    moved = sorted(DATABASE_DEBT - users)
    assert not moved, f"no longer reach the database: remove them from DATABASE_DEBT: {moved}"
