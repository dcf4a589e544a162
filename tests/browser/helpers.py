"""Helpers of the browser tests: a real `gse serve` with users of all four roles, logging a browser
context in, and screenshots under test-artifacts/screenshots/."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

from tests.conftest import ROOT

SCREENSHOTS = ROOT / "test-artifacts" / "screenshots"
CHROMIUM = os.environ.get("GSE_TEST_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--enable-unsafe-swiftshader"]
PASSWORDS = {"viewer": "viewer-password-1", "clinician": "clinician-password-1", "researcher": "researcher-password-1",
             "admin": "admin-password-1"}

_SETUP = """
import json
from backend.auth import create_user, issue_token
from backend.db import migrate
from backend.db.session import session_scope
from backend.services.seed import seed_all
migrate.upgrade()
out = {}
with session_scope() as db:
    seed_all(db)
    for role, pw in %r.items():
        u = create_user(db, f"{role}@browser.test", role, pw)
        out[role] = issue_token(db, u, name="browser-test")[1]
print(json.dumps(out))
"""


def _free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class LabServer:
    """`gse serve` on a free port with its own data folder; users of every role with tokens."""

    def __init__(self, tmp: Path, idle_s: float = 120.0):
        self.tmp = tmp
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.env = {k: v for k, v in os.environ.items() if not k.startswith("GSE_")}
        self.env.update({"GSE_DATA_DIR": str(tmp / "var"), "GSE_JOB_HEARTBEAT_S": "0.5", "GSE_JOB_STALE_AFTER_S": "20",
                         "GSE_REAPER_INTERVAL_S": "1", "GSE_VIEWER_IDLE_S": str(idle_s), "PYTHONUNBUFFERED": "1"})
        r = subprocess.run([sys.executable, "-c", _SETUP % (PASSWORDS,)], cwd=ROOT, env=self.env, capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        self.tokens = json.loads(r.stdout.strip().splitlines()[-1])
        self.log_path = tmp / "serve.log"
        self.proc = subprocess.Popen([sys.executable, "-m", "backend.cli", "serve", "--port", str(self.port),
                                      "--concurrency", "2"], cwd=ROOT, env=self.env, stdout=open(self.log_path, "wb"),
                                     stderr=subprocess.STDOUT, start_new_session=True)
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            try:
                if httpx.get(self.url + "/ready", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            assert self.proc.poll() is None, self.log()
            time.sleep(0.2)
        raise AssertionError("gse serve did not become ready:\n" + self.log())

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")[-5000:]

    def api(self, role: str = "clinician") -> httpx.Client:
        return httpx.Client(base_url=self.url + "/api/v1", headers={"Authorization": f"Bearer {self.tokens[role]}"},
                            timeout=60)

    def _worker_groups(self) -> list[int]:
        """Process groups of the worker(s) this server supervises (its children in their own sessions)."""
        try:
            kids = Path(f"/proc/{self.proc.pid}/task/{self.proc.pid}/children").read_text().split()
        except OSError:
            return []
        groups = []
        for k in map(int, kids):
            try:
                if os.getpgid(k) == k:
                    groups.append(k)
            except ProcessLookupError:
                pass
        return groups

    def stop(self) -> None:
        # The worker's warm shutdown takes its supervisor's full 15 s grace; nothing of it is
        # needed after the tests, so it is stopped hard first.
        for group in self._worker_groups():
            try:
                os.killpg(group, signal.SIGKILL)
            except ProcessLookupError:
                pass
        try:
            os.killpg(self.proc.pid, signal.SIGTERM)
            self.proc.wait(timeout=30)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


# Records every Content-Security-Policy violation of every frame, before the page's scripts run.
CSP_WATCH = """
window.__csp = [];
document.addEventListener('securitypolicyviolation',
  e => window.__csp.push(e.violatedDirective + ' ' + e.blockedURI + ' ' + (e.sourceFile || '') + ':' + e.lineNumber));
"""


def csp_violations(page) -> list[str]:
    """The CSP violations seen so far in the page and all of its frames.

    One is expected and left out: the viser client (the 3D view, and the snapshot in a report)
    probes for ``eval`` once; the policy blocks it and the view works without it (its canvas draws
    and its timeline moves, which the tests check). Only that, only in a viser frame."""
    out = []
    for frame in page.frames:
        try:
            seen = frame.evaluate("window.__csp || []")
        except Exception:  # a frame that went away
            continue
        if frame != page.main_frame and ("/viewer/" in frame.url or frame.url == "about:srcdoc"):
            seen = [v for v in seen if not v.startswith("script-src eval ")]
        out += seen
    return out


def log_in(browser, server: LabServer, role: str):
    """A fresh browser context logged in as ``role``; returns (context, page)."""
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    ctx.add_init_script(CSP_WATCH)
    ctx.set_default_timeout(30_000)
    page = ctx.new_page()
    page.goto(server.url + "/login")
    page.fill("#email", f"{role}@browser.test")
    page.fill("#password", PASSWORDS[role])
    page.click("button[type=submit]")
    page.wait_for_url(server.url + "/")
    return ctx, page


def screenshot(page, name: str) -> Path:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / f"{name}.png"
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    try:
        page.screenshot(path=str(path), full_page=True)
    except PlaywrightTimeout:  # a navigation the page made of itself began under the capture: once more
        page.wait_for_load_state()
        page.screenshot(path=str(path), full_page=True, timeout=60_000)
    return path
