"""Pages for looking after the lab: one prosthesis (researchers edit it and its simulation
parameters), users (admins), your own account and API tokens (everyone), the audit log (admins).

As on every page, reading is server-rendered and every change goes through ``/api/v1`` from the
page's JavaScript with the session's CSRF token; what a role may not do is not offered.
"""

from __future__ import annotations

from typing import Annotated, Any, get_args

from fastapi import APIRouter, Path, Query, Request

from backend.auth import SessionDep, token_state
from backend.errors import Problem
from backend.routes import ReleasingRoute
from backend.services import lab_admin
from backend.services.lab_admin import ROLES
from backend.schemas import Component, Drive, Mechanism
from frontend.pages import render
from frontend.session import PageViewer

router = APIRouter(route_class=ReleasingRoute, include_in_schema=False)

SlugPath = Annotated[str, Path(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$")]

# Units of simulation parameters, read from their keys' suffixes (longest first).
SIM_UNITS = (("_n_per_m1_5", "N/m^1.5"), ("_nms_per_rad", "N·m·s/rad"), ("_nm_per_rad", "N·m/rad"),
             ("_ns_per_m", "N·s/m"), ("_n_per_m", "N/m"), ("_s_per_m", "s/m"), ("_kg_m2", "kg·m²"),
             ("_nm", "N·m"), ("_deg", "°"), ("_kg", "kg"), ("_mps", "m/s"), ("_m", "m"), ("_n", "N"), ("_s", "s"),
             ("_hz", "Hz"), ("_g", "g"), ("_percent", "%"), ("_fraction", "fraction of 1"), ("_ratio", "ratio"))
ROLE_HELP = {"viewer": "reads everything", "clinician": "also adds subjects, uploads trials, runs simulations and studies",
             "researcher": "also edits prostheses, imports benchmarks, trains and exports models",
             "admin": "also manages users, deletes subjects and reads the audit log"}


def sim_unit(key: str) -> str:
    for suffix, unit in SIM_UNITS:
        if key.endswith(suffix):
            return unit
    return ""


def sim_label(key: str) -> str:
    for suffix, _unit in SIM_UNITS:
        if key.endswith(suffix):
            key = key[: -len(suffix)]
            break
    return key.replace("_", " ")


def sim_rows(sim: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for key, entry in (sim or {}).items():
        if isinstance(entry, dict) and "value" in entry:
            value, source = entry.get("value"), entry.get("source", "")
            source = source if isinstance(source, str) else "" if source is None else str(source)
        else:
            value, source = entry, ""
        kind = "bool" if isinstance(value, bool) else "number" if isinstance(value, (int, float)) else \
            "text" if isinstance(value, str) or value is None else "json"
        rows.append({"key": key, "label": sim_label(key), "unit": sim_unit(key), "value": value, "source": source,
                     "kind": kind, "assumed": str(source).lower().startswith(("assumed", "inferred"))})
    return rows


def _need(viewer, role: str, what: str) -> None:
    if not viewer.can(role):
        raise Problem(403, f"only {role}s {what}; your role is {viewer.role}")


# --- one prosthesis --------------------------------------------------------------------------

@router.get("/prostheses/{slug}")
def prosthesis_page(slug: SlugPath, request: Request, db: SessionDep, viewer: PageViewer):
    doc = lab_admin.prosthesis_document(db, slug)
    p = doc["p"]
    return render(request, "prosthesis.html", viewer, p=p, sim=sim_rows(p.sim), n_simulated=doc["n_simulated"],
                  components=get_args(Component), drives=get_args(Drive), mechanisms=get_args(Mechanism),
                  section="prostheses")


# --- users (admin) ---------------------------------------------------------------------------

@router.get("/admin/users")
def users_page(request: Request, db: SessionDep, viewer: PageViewer):
    _need(viewer, "admin", "manage users")
    doc = lab_admin.users_document(db)
    return render(request, "users.html", viewer, users=doc["users"], roles=ROLES, role_help=ROLE_HELP,
                  tokens=doc["tokens"], section="users")


# --- your account and API tokens (everyone) ---------------------------------------------------

@router.get("/account")
def account_page(request: Request, db: SessionDep, viewer: PageViewer):
    rows = lab_admin.account_tokens(db, None if viewer.can("admin") else viewer.user.id)
    tokens = [{"token": t, "state": token_state(t), "email": t.user.email if t.user else ""} for t in rows]
    return render(request, "account.html", viewer, tokens=tokens, role_help=ROLE_HELP, section="account")


# --- audit log (admin) -------------------------------------------------------------------------

AUDIT_PAGE = 100


@router.get("/admin/audit")
def audit_page(request: Request, db: SessionDep, viewer: PageViewer,
               action: Annotated[str, Query(max_length=64)] = "", entity: Annotated[str, Query(max_length=32)] = "",
               actor: Annotated[str, Query(max_length=320)] = "", offset: Annotated[int, Query(ge=0, le=10**9)] = 0):
    _need(viewer, "admin", "read the audit log")
    doc = lab_admin.audit_document(db, action=action, entity=entity, actor=actor, offset=offset, page=AUDIT_PAGE)
    return render(request, "audit.html", viewer, events=doc["events"], total=doc["total"], offset=offset,
                  page=AUDIT_PAGE, filters={"action": action, "entity": entity, "actor": actor},
                  choices=doc["choices"], section="audit")
