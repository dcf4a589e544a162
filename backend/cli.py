"""The ``gse`` command: run the lab (serve, worker), manage it (db, user, token) and use it
headless (submit, jobs, subjects, prostheses, trials) through the REST API.

Remote commands talk to ``GSE_URL`` (default http://127.0.0.1:8000) with ``GSE_TOKEN``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Annotated, Any, Optional

import typer
from rich.console import Console
from rich.table import Table

app = typer.Typer(help="GSE Lab: gait simulation and evaluation of lower-limb prostheses.",
                  no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)
db_app = typer.Typer(help="Database: migrate, seed, back up, restore.", no_args_is_help=True)
user_app = typer.Typer(help="Users (run on the lab's host: talks to the database).", no_args_is_help=True)
token_app = typer.Typer(help="API tokens (run on the lab's host: talks to the database).", no_args_is_help=True)
jobs_app = typer.Typer(help="Jobs on a running lab (GSE_URL, GSE_TOKEN).", no_args_is_help=True)
subjects_app = typer.Typer(help="Subjects on a running lab.", no_args_is_help=True)
prostheses_app = typer.Typer(help="Prostheses on a running lab.", no_args_is_help=True)
trials_app = typer.Typer(help="Trials on a running lab.", no_args_is_help=True)
for name, sub in (("db", db_app), ("user", user_app), ("token", token_app), ("jobs", jobs_app),
                  ("subjects", subjects_app), ("prostheses", prostheses_app), ("trials", trials_app)):
    app.add_typer(sub, name=name)

out = Console()
err = Console(stderr=True)

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_CANCELLED = 0, 1, 2, 3


def _client():
    from gse.client import Client

    return Client()


def _fail(msg: str, code: int = EXIT_FAILED):
    err.print(f"[red]error:[/red] {msg}", highlight=False)
    raise typer.Exit(code)


def _remote(fn):
    """Run a client call, turning HTTP and connection errors into one clear line."""
    import httpx

    from gse.client import ClientError

    try:
        return fn()
    except ClientError as exc:
        code = EXIT_USAGE if exc.status in (400, 404, 409, 413, 415, 422) else EXIT_FAILED
        detail = exc.problem.get("detail") or exc
        _fail(f"{detail} (HTTP {exc.status})", code)
    except httpx.HTTPError as exc:
        _fail(f"cannot reach the lab at {os.environ.get('GSE_URL', 'http://127.0.0.1:8000')}: {exc}")


def _print_json(obj: Any) -> None:
    out.print_json(json.dumps(obj, default=str))


# --- serve and worker --------------------------------------------------------------------------

class WorkerSupervisor:
    """Keeps one ``gse worker`` child process alive; restarts it if it dies."""

    def __init__(self, queues: str, concurrency: int):
        self.args = [sys.executable, "-m", "backend.cli", "worker", "--queues", queues,
                     "--concurrency", str(concurrency), "--loglevel", "warning", "--quiet"]
        self.proc: subprocess.Popen | None = None
        self.stopping = threading.Event()
        self.restarts = 0
        self.thread = threading.Thread(target=self._loop, daemon=True, name="worker-supervisor")

    def start(self) -> None:
        self._spawn()
        self.thread.start()

    def _spawn(self) -> None:
        self.proc = subprocess.Popen(self.args, start_new_session=True)

    def _loop(self) -> None:
        while not self.stopping.wait(1.0):
            if self.proc is not None and self.proc.poll() is not None:
                self.restarts += 1
                err.print(f"worker exited with {self.proc.returncode}; restarting (restart {self.restarts})")
                time.sleep(min(30, 2 ** min(self.restarts, 5)) if self.restarts > 3 else 0.5)
                if not self.stopping.is_set():
                    self._spawn()

    def stop(self) -> None:
        self.stopping.set()
        if self.proc is not None and self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGTERM)
                self.proc.wait(timeout=15)
            except (ProcessLookupError, subprocess.TimeoutExpired):
                try:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass


@app.command()
def serve(host: Annotated[Optional[str], typer.Option(help="interface to listen on")] = None,
          port: Annotated[Optional[int], typer.Option(help="port (default 8000)")] = None,
          demo: Annotated[bool, typer.Option("--demo", help="seed demo data, print an admin login")] = False,
          worker: Annotated[bool, typer.Option(help="start a supervised worker process")] = True,
          concurrency: Annotated[int, typer.Option(help="worker processes")] = 2):
    """Start the lab: API and dashboard, a supervised worker and the viewer."""
    import uvicorn

    from backend.db import migrate
    from backend.settings import get_settings

    s = get_settings()
    host = host or s.host
    port = port or s.port
    s.ensure_data_dir()
    migrate.upgrade()
    from workers.celery_app import declare_queues

    declare_queues()  # before the worker starts, so the two never race to create them
    login_lines: list[str] = []
    if demo:
        login_lines = _prepare_demo(s, f"http://{_connect_host(host)}:{port}/")
    else:
        _seed_quietly()
    sup = None
    if worker:
        sup = WorkerSupervisor("short,long", max(1, concurrency))
        sup.start()
    from backend.app import create_app

    api = create_app()
    from workers.reaper import ReaperThread

    reaper = ReaperThread()
    reaper.start()
    api.state.shutdown_hooks.append(reaper.stop)
    if s.page_warm_interval_s > 0:
        try:
            from frontend.warm import PageWarmer
        except ImportError:  # an API-only install
            PageWarmer = None
        if PageWarmer is not None:
            warmer = PageWarmer(s.page_warm_interval_s)
            warmer.start()
            api.state.shutdown_hooks.append(warmer.stop)
    if sup is not None:
        api.state.shutdown_hooks.append(sup.stop)
    if demo:
        api.state.shutdown_hooks.append(lambda: None)
        threading.Thread(target=_demo_background, args=(f"http://{_connect_host(host)}:{port}",), daemon=True).start()
    url = f"http://{_connect_host(host)}:{port}/"
    out.print(f"GSE Lab on [bold]{url}[/bold]  (API {url}api/v1, docs {url}docs)", highlight=False, soft_wrap=True)
    for line in login_lines:
        out.print(line, highlight=False, soft_wrap=True)
    try:
        # idle keep-alive connections stay open longer than clients keep them (httpx: 5 s, the same as
        # uvicorn's default, so a client could reuse a connection in the instant the server closed it)
        uvicorn.run(api, host=host, port=port, log_level=s.log_level, proxy_headers=True,
                    timeout_keep_alive=s.keep_alive_s)
    finally:
        if sup is not None:
            sup.stop()


def _connect_host(host: str) -> str:
    return "127.0.0.1" if host in ("0.0.0.0", "::", "") else host


def _seed_quietly() -> None:
    from backend.services.common import session_scope
    from backend.services.seed import seed_prostheses

    with session_scope() as db:
        seed_prostheses(db)


def _prepare_demo(s, url: str) -> list[str]:
    """Seed, create the demo admin (password printed once and kept in demo-login.txt) and a token."""
    import secrets

    from backend.services.common import session_scope
    from backend.services.seed import seed_all
    from backend.services.users import create_user, get_user_by_email, issue_token

    login_file = s.data_dir / "demo-login.txt"
    email = "admin@gse.lab"
    with session_scope() as db:
        seed_all(db)
        user = get_user_by_email(db, email)
        if user is None:
            password = secrets.token_urlsafe(12)
            user = create_user(db, email, "admin", password)
            _tok, token = issue_token(db, user, name="demo")
            login_file.write_text(f"url: {url}\nemail: {email}\n"
                                  f"password: {password}\ntoken: {token}\n")
            login_file.chmod(0o600)
            return [f"Demo login: [bold]{email}[/bold] / [bold]{password}[/bold]",
                    f"API token:  {token}",
                    f"(also written to {login_file})"]
    return [f"Demo login: {email} — the password is in {login_file}"]


def _demo_background(url: str) -> None:
    """Load the demo content through the worker once the API is up."""
    from backend.demo import load_demo_content

    try:
        load_demo_content(url)
    except Exception as exc:  # the lab still runs without demo content
        err.print(f"demo content could not be loaded: {exc}")


def _lower_priority() -> None:
    """Workers (and the job processes they fork) yield the CPU to the web process: GSE_WORKER_NICE."""
    from backend.settings import get_settings

    want = get_settings().worker_nice
    try:
        now = os.nice(0)
        if want > now:
            os.nice(want - now)
    except OSError as exc:  # a platform without nice: run at the inherited priority
        err.print(f"worker priority left unchanged ({exc})")


@app.command()
def worker(queues: Annotated[str, typer.Option(help="comma-separated queues")] = "short,long",
           concurrency: Annotated[int, typer.Option(help="worker processes")] = 1,
           loglevel: Annotated[str, typer.Option(help="log level")] = "info",
           quiet: Annotated[bool, typer.Option("--quiet", help="no start-up banner")] = False):
    """Run a Celery worker for the lab's jobs."""
    from backend.db import migrate
    from workers.celery_app import app as celery_app

    bad = [q for q in queues.split(",") if q not in ("short", "long")]
    if bad:
        _fail(f"unknown queue(s) {', '.join(bad)}: use short, long", EXIT_USAGE)
    migrate.upgrade()
    from workers.celery_app import declare_queues

    declare_queues()
    _lower_priority()
    celery_app.worker_main([*(["--quiet"] if quiet else []), "worker", "-Q", queues, "-c", str(max(1, concurrency)), "-l", loglevel,
                            "--prefetch-multiplier", "1", "-n", f"gse-{os.getpid()}@%h", "--without-gossip",
                            "--without-mingle"])


# --- db ------------------------------------------------------------------------------------------

@db_app.command("upgrade")
def db_upgrade(revision: Annotated[str, typer.Argument(help="target revision")] = "head"):
    """Create or migrate the database schema."""
    from backend.db import migrate

    migrate.upgrade(revision=revision)
    out.print(f"database at revision {migrate.current_revision()}")


@db_app.command("downgrade")
def db_downgrade(revision: Annotated[str, typer.Argument(help="target revision, e.g. base")]):
    """Migrate the schema down (base removes every table)."""
    from backend.db import migrate

    migrate.downgrade(revision=revision)
    out.print(f"database at revision {migrate.current_revision()}")


@db_app.command("seed")
def db_seed():
    """Add the prosthesis catalogue and Table III's demo subjects (idempotent)."""
    from backend.db import migrate
    from backend.services.common import session_scope
    from backend.services.seed import seed_all

    migrate.upgrade()
    with session_scope() as db:
        counts = seed_all(db)
    out.print(", ".join(f"{k}: {v}" for k, v in counts.items()))


@db_app.command("backup")
def db_backup(path: Annotated[Path, typer.Argument(help="the backup file to write (a tar)")]):
    """Back up every row and every artifact into one file (restorable onto SQLite or PostgreSQL)."""
    from backend.db import migrate
    from backend.services.backup import backup_lab

    migrate.upgrade()
    manifest = backup_lab(path)
    rows = sum(manifest["tables"].values())
    out.print(f"wrote {path}: {rows} rows in {len(manifest['tables'])} tables, {len(manifest['artifacts'])} artifacts")


@db_app.command("restore")
def db_restore(path: Annotated[Path, typer.Argument(help="a file written by `gse db backup`")],
               wipe: Annotated[bool, typer.Option("--wipe", help="replace whatever this lab holds")] = False):
    """Restore a backup into this (empty) lab."""
    from backend.services.backup import BackupError, restore_lab

    if not path.is_file():
        _fail(f"{path}: no such file", EXIT_USAGE)
    try:
        manifest = restore_lab(path, wipe=wipe)
    except BackupError as exc:
        _fail(str(exc))
    out.print(f"restored {sum(manifest['tables'].values())} rows and {len(manifest['artifacts'])} artifacts "
              f"(backup of {manifest['created_at']})")


# --- users and tokens ------------------------------------------------------------------------

def _read_password() -> str:
    if sys.stdin.isatty():
        pw = typer.prompt("password", hide_input=True, confirmation_prompt=True)
    else:
        pw = sys.stdin.readline().rstrip("\n")
    return pw


def _cli_audit(db, action: str, entity: str, entity_id, detail: dict) -> None:
    """An audit row for a change made from the command line, naming the operator's OS account."""
    import getpass

    from backend.services.users import record

    try:
        who = getpass.getuser()
    except Exception:
        who = "unknown"
    record(db, None, action, entity, entity_id, {**detail, "via": "cli"}, actor=f"cli:{who}")


@user_app.command("create")
def user_create(email: str, role: Annotated[str, typer.Option(help="viewer|clinician|researcher|admin")] = "viewer"):
    """Create a user; the password is read from stdin when it is not a terminal."""
    from backend.db import migrate
    from backend.services.common import session_scope
    from backend.services.errors import DomainError
    from backend.services.users import create_user

    migrate.upgrade()
    password = _read_password()
    try:
        with session_scope() as db:
            user = create_user(db, email, role, password)
            _cli_audit(db, "create", "user", user.id, {"email": user.email, "role": user.role})
            out.print(f"created {user.email} ({user.role}), id {user.id}")
    except DomainError as exc:
        _fail(str(exc), EXIT_USAGE)


@user_app.command("password")
def user_password(email: str):
    """Set a user's password (an operator's reset); ends their browser sessions. The password is
    read from stdin when it is not a terminal."""
    from backend.db import migrate
    from backend.services.common import session_scope
    from backend.services.errors import DomainError
    from backend.services.users import get_user_by_email, record, set_password

    migrate.upgrade()
    password = _read_password()
    email = email.strip().lower()
    try:
        with session_scope() as db:
            user = get_user_by_email(db, email)
            if user is None:
                _fail(f"no user {email}", EXIT_USAGE)
            ended = set_password(db, user, password)
            record(db, None, "update", "user", user.id, {"password": "reset", "sessions_ended": ended, "via": "cli"})
            out.print(f"password of {user.email} set; {ended} browser session(s) ended")
    except DomainError as exc:
        _fail(str(exc), EXIT_USAGE)


@user_app.command("list")
def user_list(as_json: Annotated[bool, typer.Option("--json")] = False):
    """List users."""
    from backend.services.common import session_scope
    from backend.services.users import all_users

    with session_scope() as db:
        rows = [{"id": u.id, "email": u.email, "role": u.role, "active": u.active} for u in all_users(db)]
    if as_json:
        return _print_json(rows)
    t = Table("id", "email", "role", "active")
    for r in rows:
        t.add_row(str(r["id"]), r["email"], r["role"], str(r["active"]))
    out.print(t)


@token_app.command("create")
def token_create(email: str, expires_days: Annotated[Optional[float], typer.Option(help="days until it expires")] = None,
                 name: Annotated[str, typer.Option(help="a label")] = "cli"):
    """Create a bearer token for a user; the token is printed on the last line, once."""
    from backend.services.common import session_scope
    from backend.services.users import get_user_by_email, issue_token

    with session_scope() as db:
        user = get_user_by_email(db, email)
        if user is None:
            _fail(f"no user {email}", EXIT_USAGE)
        tok, raw = issue_token(db, user, name, expires_days)
        _cli_audit(db, "create", "token", tok.id, {"name": tok.name, "for": user.email})
        err.print(f"token {tok.id} for {user.email}" + (f", expires {tok.expires_at:%Y-%m-%d}" if tok.expires_at else ""))
    print(raw)


@token_app.command("list")
def token_list(as_json: Annotated[bool, typer.Option("--json")] = False):
    """List tokens (never their values)."""
    from backend.services.common import session_scope
    from backend.services.users import all_tokens, token_state

    with session_scope() as db:
        rows = [{"id": t.id, "user": t.user.email, "name": t.name, "prefix": t.prefix, "state": token_state(t),
                 "expires_at": t.expires_at.isoformat() if t.expires_at else None}
                for t in all_tokens(db)]
    if as_json:
        return _print_json(rows)
    t = Table("id", "user", "name", "prefix", "state", "expires")
    for r in rows:
        t.add_row(str(r["id"]), r["user"], r["name"], r["prefix"], r["state"], r["expires_at"] or "never")
    out.print(t)


@token_app.command("revoke")
def token_revoke(token_id: int):
    """Revoke a token by id."""
    from backend.services.common import session_scope
    from backend.services.users import revoke_token_by_id

    with session_scope() as db:
        if not revoke_token_by_id(db, token_id):
            _fail(f"no token {token_id}", EXIT_USAGE)
    out.print(f"token {token_id} revoked")


# --- submit and jobs -----------------------------------------------------------------------------

def parse_params(pairs: list[str]) -> dict[str, Any]:
    """``key=value`` pairs; a value that parses as JSON is JSON, else a string."""
    params: dict[str, Any] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise typer.BadParameter(f"{pair!r} is not key=value", param_hint="--param")
        try:
            params[key] = json.loads(value)
        except ValueError:
            params[key] = value
    return params


def _wait_with_progress(job, as_json: bool) -> int:
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    if as_json:
        job.wait()
    else:
        with Progress(TextColumn(f"job {job.id} {job.kind}"), BarColumn(), TextColumn("{task.percentage:>5.1f}%"),
                      TextColumn("{task.fields[msg]}"), TimeElapsedColumn(), console=err) as bar:
            task = bar.add_task("job", total=1.0, msg="")
            job.wait(on_progress=lambda j: bar.update(task, completed=j.progress.get("fraction", 0.0),
                                                      msg=(j.progress.get("message") or j.status)[:60]))
    if as_json:
        _print_json(job.data)
    elif job.status == "succeeded":
        err.print(f"job {job.id} succeeded")
    else:
        reason = (job.data.get("error") or {}).get("reason", "")
        err.print(f"job {job.id} {job.status}" + (f": {reason}" if reason else ""))
    return {"succeeded": EXIT_OK, "failed": EXIT_FAILED, "cancelled": EXIT_CANCELLED}[job.status]


@app.command()
def submit(kind: str,
           param: Annotated[list[str], typer.Option("--param", "-p", help="key=value (JSON values allowed)")] = [],
           wait: Annotated[bool, typer.Option("--wait", help="wait, showing progress; exit 0/1/3")] = False,
           as_json: Annotated[bool, typer.Option("--json", help="print the job as JSON")] = False,
           idempotency_key: Annotated[Optional[str], typer.Option(help="resubmitting with it returns the same job")] = None):
    """Submit a job; prints its id on the first line."""
    params = parse_params(param)
    client = _client()
    job = _remote(lambda: client.submit(kind, idempotency_key=idempotency_key, **params))
    print(job.id, flush=True)
    if not wait:
        if as_json:
            _print_json(job.data)
        raise typer.Exit(EXIT_OK)
    raise typer.Exit(_remote(lambda: _wait_with_progress(job, as_json)))


@jobs_app.command("list")
def jobs_list(status: Annotated[Optional[str], typer.Option()] = None,
              kind: Annotated[Optional[str], typer.Option()] = None,
              limit: Annotated[int, typer.Option()] = 30,
              as_json: Annotated[bool, typer.Option("--json")] = False):
    """Recent jobs."""
    client = _client()
    rows = _remote(lambda: client.jobs(status=status, kind=kind, limit=limit))
    if as_json:
        return _print_json(rows)
    t = Table("id", "kind", "status", "progress", "message", "created")
    for j in rows:
        t.add_row(str(j["id"]), j["kind"], j["status"], f"{100 * j['progress']['fraction']:.0f}%",
                  (j["progress"]["message"] or "")[:40], str(j["created_at"])[:19])
    out.print(t)


@jobs_app.command("show")
def jobs_show(job_id: int, as_json: Annotated[bool, typer.Option("--json")] = False):
    """One job."""
    client = _client()
    job = _remote(lambda: client.job(job_id))
    if as_json:
        return _print_json(job.data)
    d = job.data
    out.print(f"job {d['id']} {d['kind']} [bold]{d['status']}[/bold] {100 * d['progress']['fraction']:.0f}% "
              f"{d['progress']['message']}", highlight=False)
    out.print(f"params: {json.dumps(d['params'])}", highlight=False)
    if d.get("error"):
        out.print(f"error: {d['error']['reason']}", highlight=False)
    if d.get("children"):
        out.print(f"children: {', '.join(map(str, d['children']))}")


@jobs_app.command("logs")
def jobs_logs(job_id: int, follow: Annotated[bool, typer.Option("--follow", "-f")] = False):
    """A job's log (with --follow, until it ends)."""
    client = _client()
    since = 0
    while True:
        page = _remote(lambda: client.log(job_id, since))
        for ln in page["lines"]:
            print(ln["line"], flush=True)
        since = page["next"]
        if not follow:
            return
        if _remote(lambda: client.job(job_id)).done and not page["lines"]:
            return
        time.sleep(0.5)


@jobs_app.command("cancel")
def jobs_cancel(job_id: int):
    """Cancel a queued or running job."""
    client = _client()
    job = _remote(lambda: client.cancel(job_id))
    out.print(f"job {job.id}: {job.status}" + (" (cancel requested)" if job.status == "running" else ""))


@jobs_app.command("result")
def jobs_result(job_id: int):
    """Print a succeeded job's result as JSON (exit 1 if it failed, 3 if cancelled)."""
    client = _client()
    job = _remote(lambda: client.job(job_id))
    if job.status == "succeeded":
        print(json.dumps(job.data.get("result"), indent=2, default=str))
        return
    reason = (job.data.get("error") or {}).get("reason", "")
    code = {"failed": EXIT_FAILED, "cancelled": EXIT_CANCELLED}.get(job.status, EXIT_FAILED)
    _fail(f"job {job_id} is {job.status}" + (f": {reason}" if reason else ""), code)


# --- subjects, prostheses, trials ---------------------------------------------------------------

@subjects_app.command("list")
def subjects_list(as_json: Annotated[bool, typer.Option("--json")] = False):
    client = _client()
    rows = _remote(client.subjects)
    if as_json:
        return _print_json(rows)
    t = Table("id", "code", "group", "amputation", "sex", "age", "height cm", "mass kg", "trials")
    for s in rows:
        t.add_row(str(s["id"]), s["code"], s["group"], s["amputation"], s["sex"] or "", str(s["age_years"] or ""),
                  str(s["height_cm"] or ""), str(s["mass_kg"] or ""), str(s["trials"]))
    out.print(t)


@subjects_app.command("create")
def subjects_create(code: str, group: Annotated[str, typer.Option(help="able-bodied|amputee")] = "able-bodied",
                    amputation: Annotated[str, typer.Option()] = "none",
                    amputated_side: Annotated[Optional[str], typer.Option()] = None,
                    sex: Annotated[Optional[str], typer.Option()] = None,
                    age_years: Annotated[Optional[int], typer.Option()] = None,
                    height_cm: Annotated[Optional[float], typer.Option()] = None,
                    mass_kg: Annotated[Optional[float], typer.Option()] = None):
    client = _client()
    fields = {k: v for k, v in dict(code=code, group=group, amputation=amputation, amputated_side=amputated_side,
                                    sex=sex, age_years=age_years, height_cm=height_cm, mass_kg=mass_kg).items()
              if v is not None}
    s = _remote(lambda: client.create_subject(**fields))
    print(s["id"])


@prostheses_app.command("list")
def prostheses_list(as_json: Annotated[bool, typer.Option("--json")] = False):
    client = _client()
    rows = _remote(client.prostheses)
    if as_json:
        return _print_json(rows)
    t = Table("slug", "name", "component", "weight g", "range °", "drive", "mechanism", "max kg")
    for p in rows:
        t.add_row(p["slug"], p["name"], p["component"], _fmt(p["weight_g"]), _fmt(p["motion_range_deg"]),
                  p["drive"] or "", p["mechanism"] or "", _fmt(p["max_support_kg"]))
    out.print(t)


@prostheses_app.command("show")
def prostheses_show(slug: str):
    client = _client()
    _print_json(_remote(lambda: client.prosthesis(slug)))


def _fmt(v) -> str:
    return "" if v is None else f"{v:g}"


@trials_app.command("list")
def trials_list(subject: Annotated[Optional[str], typer.Option(help="subject code")] = None,
                source: Annotated[Optional[str], typer.Option()] = None,
                prosthesis: Annotated[Optional[str], typer.Option()] = None,
                as_json: Annotated[bool, typer.Option("--json")] = False):
    client = _client()
    filters: dict[str, Any] = {"source": source, "prosthesis": prosthesis}
    if subject:
        filters["subject_id"] = _remote(lambda: client.subject_by_code(subject))["id"]
    rows = _remote(lambda: client.trials(**filters))
    if as_json:
        return _print_json(rows)
    t = Table("id", "subject", "source", "speed m/s", "prosthesis", "controller", "files", "analysis")
    for r in rows:
        t.add_row(str(r["id"]), r.get("subject_code") or str(r["subject_id"]), r["source"], _fmt(r["speed_mps"]),
                  r["prosthesis"] or "", r["controller"] or "", ", ".join(f["name"] for f in r["files"]),
                  r.get("analysis_status") or "")
    out.print(t)


@trials_app.command("upload")
def trials_upload(subject: Annotated[str, typer.Argument(help="subject code")],
                  files: Annotated[list[Path], typer.Argument(help="C3D, or TRC with its MOT files, or CSV")],
                  speed_mps: Annotated[Optional[float], typer.Option()] = None,
                  prosthesis: Annotated[Optional[str], typer.Option()] = None,
                  notes: Annotated[str, typer.Option()] = "",
                  wait: Annotated[bool, typer.Option("--wait", help="wait for the analysis")] = False):
    """Upload a trial; prints its id."""
    for f in files:
        if not f.is_file():
            _fail(f"{f}: no such file", EXIT_USAGE)
    client = _client()
    sid = _remote(lambda: client.subject_by_code(subject))["id"]
    trial = _remote(lambda: client.upload_trial(sid, files, speed_mps=speed_mps, prosthesis=prosthesis, notes=notes))
    print(trial["id"], flush=True)
    if wait and trial.get("analysis_job_id"):
        job = _remote(lambda: client.job(trial["analysis_job_id"]))
        raise typer.Exit(_remote(lambda: _wait_with_progress(job, False)))


@trials_app.command("download")
def trials_download(trial_id: int, name: str, dest: Annotated[Optional[Path], typer.Option("--to")] = None):
    """Download an original file of a trial."""
    client = _client()
    target = dest or Path(name)
    _remote(lambda: client.download_file(trial_id, name, target))
    out.print(f"wrote {target}")


# --- synthetic data and imports ------------------------------------------------------------------

synth_app = typer.Typer(help="Seeded synthetic gait data in real file formats (no lab needed).", no_args_is_help=True)
app.add_typer(synth_app, name="synth")
import_app = typer.Typer(help="Import datasets into a running lab.", no_args_is_help=True)
app.add_typer(import_app, name="import")


@synth_app.command("walk")
def synth_walk_cmd(out_path: Annotated[Path, typer.Argument(help="file to write: .c3d, .csv or .trc")],
                   subject: Annotated[str, typer.Option(help="HD, H1 or H2")] = "H1",
                   speed_mps: Annotated[float, typer.Option()] = 1.0,
                   duration_s: Annotated[float, typer.Option()] = 30.0,
                   seed: Annotated[int, typer.Option()] = 0):
    """One walk of a Table III subject (HD is the hip-disarticulation amputee)."""
    from gse import io as gio
    from gse.errors import GSEError
    from gse.synth import demo_subject, synth_walk

    writers = {".c3d": gio.write_c3d, ".csv": gio.write_csv, ".trc": gio.write_trc}
    writer = writers.get(out_path.suffix.lower())
    if writer is None:
        _fail(f"{out_path}: write .c3d, .csv or .trc", EXIT_USAGE)
    try:
        rec = synth_walk(demo_subject(subject), speed_mps, duration_s, seed)
        writer(rec, out_path)
    except (GSEError, KeyError, ValueError) as exc:
        _fail(str(exc), EXIT_USAGE)
    out.print(f"wrote {out_path}")


@synth_app.command("demo")
def synth_demo_cmd(out_dir: Annotated[Path, typer.Argument(help="folder for the C3D files")],
                   seed: Annotated[int, typer.Option()] = 0,
                   duration_s: Annotated[float, typer.Option()] = 30.0):
    """C3D captures of HD, H1, H2 at 0.5, 1.0 and 1.2 m/s."""
    from gse.synth import write_demo_captures

    for item in write_demo_captures(out_dir, seed=seed, duration_s=duration_s):
        out.print(f"{item['subject']} {item['speed_mps']:.1f} m/s → {item['path']}", highlight=False)


@synth_app.command("benchmark")
def synth_benchmark_cmd(out_dir: Annotated[Path, typer.Argument(help="root of the Camargo-style tree")],
                        subjects: Annotated[int, typer.Option(help="number of subjects")] = 10,
                        speeds_mps: Annotated[str, typer.Option(help="comma-separated speeds")] = "0.5,0.95,1.4,1.85",
                        duration_s: Annotated[float, typer.Option()] = 20.0,
                        seed: Annotated[int, typer.Option()] = 0):
    """A Camargo et al.-style treadmill benchmark tree (ik, fp, emg, gcRight/gcLeft, conditions)."""
    from gse.errors import GSEError
    from gse.synth import write_benchmark

    try:
        speeds = [float(v) for v in speeds_mps.split(",") if v.strip()]
        manifest = write_benchmark(out_dir, n_subjects=subjects, speeds_mps=speeds, duration_s=duration_s, seed=seed)
    except (GSEError, ValueError) as exc:
        _fail(str(exc), EXIT_USAGE)
    out.print(f"wrote {len(manifest)} trials of {subjects} subjects under {out_dir}")


@import_app.command("camargo")
def import_camargo_cmd(path: Annotated[Path, typer.Argument(help="benchmark root (readable by the lab's workers)")],
                       name: Annotated[Optional[str], typer.Option()] = None,
                       analyze: Annotated[bool, typer.Option("--analyze", help="analyse every trial")] = False,
                       wait: Annotated[bool, typer.Option("--wait")] = True):
    """Import a Camargo benchmark tree as an `import` job; prints the job id."""
    client = _client()
    params: dict[str, Any] = {"kind": "camargo", "path": str(path.resolve()), "analyze": analyze}
    if name:
        params["name"] = name
    job = _remote(lambda: client.submit("import", **params))
    print(job.id, flush=True)
    if wait:
        code = _remote(lambda: _wait_with_progress(job, False))
        if code == EXIT_OK:
            res = job.result()
            out.print(f"benchmark {res['benchmark']}: {res['trials']} trials of {', '.join(res['subjects'])}")
        raise typer.Exit(code)


@app.command("check")
def check_cmd(paths: Annotated[list[Path], typer.Argument(help="files or folders of captures")],
              as_json: Annotated[bool, typer.Option("--json", help="one JSON document per file, as a list")] = False):
    """Without a server: read each file as an upload would and say what the lab will make of it
    (format, duration, rates, markers, plates loaded, events, axis mapping, gait cycles per side), or
    why it would be refused. Exit 0 when every file reads, 1 otherwise."""
    from gse.io._check import check_file, files_to_check, verdict_line

    files = files_to_check(paths)
    if not files:
        _fail("no gait files found in " + ", ".join(str(p) for p in paths), EXIT_USAGE)
    verdicts = []
    for f in files:
        v = check_file(f)
        verdicts.append(v)
        if not as_json:
            out.print(verdict_line(v), highlight=False, markup=False, soft_wrap=True)
    if as_json:
        print(json.dumps(verdicts, indent=1, default=str))
    raise typer.Exit(EXIT_OK if all(v["ok"] for v in verdicts) else EXIT_FAILED)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
