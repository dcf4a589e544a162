"""Demo content for `gse serve --demo`, loaded through the lab's own job system once the API is
up: HD, H1 and H2 captures at 0.5, 1.0 and 1.2 m/s, a small synthetic benchmark, and H1's study.

Idempotency keys make a restart reuse what an earlier start submitted.
"""

from __future__ import annotations

from pathlib import Path

import httpx


def _token(data_dir: Path) -> str | None:
    login = data_dir / "demo-login.txt"
    if not login.exists():
        return None
    for line in login.read_text().splitlines():
        if line.startswith("token:"):
            return line.split(":", 1)[1].strip()
    return None


def load_demo_content(url: str, wait_s: float = 60.0) -> None:
    import time

    from backend.settings import get_settings
    from gse.client import Client

    token = _token(get_settings().data_dir)
    if token is None:
        return
    deadline = time.monotonic() + wait_s
    while True:  # the API starts after this thread
        try:
            if httpx.get(url + "/health", timeout=2).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        if time.monotonic() > deadline:
            return
        time.sleep(0.3)
    lab = Client(url, token)
    content = lab.submit("import", idempotency_key="demo-content", kind="demo", seed=get_settings().demo_seed)
    content.wait(timeout=3600)
    if content.status != "succeeded":
        return
    lab.submit("study", idempotency_key="demo-study-H1", subject="H1")
