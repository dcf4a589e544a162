"""Issue 15 in a real browser: the stored XSS that made a researcher admin, the `<!--<script>`
prosthesis name that broke /jobs/new, and the strict Content-Security-Policy of every page (no
violation anywhere, the 3D view and a downloaded report included)."""

from __future__ import annotations

import json
import re
import time

import httpx
import pytest

from tests.browser.helpers import PASSWORDS, log_in

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]

# Records every CSP violation and every dialog a page raises, before any of its scripts run.
WATCH = """
window.__csp = [];
document.addEventListener('securitypolicyviolation', e => window.__csp.push(e.violatedDirective + ' ' + e.blockedURI));
"""


def watched(browser, lab, role):
    ctx, page = log_in(browser, lab, role)
    ctx.add_init_script(WATCH)
    seen = {"dialogs": [], "console_csp": [], "responses": []}
    page.on("dialog", lambda d: (seen["dialogs"].append(d.message), d.dismiss()))
    page.on("console", lambda m: "Content Security Policy" in m.text and seen["console_csp"].append(m.text))
    page.on("response", lambda r: seen["responses"].append((r.status, r.url)))
    return ctx, page, seen


def _user(api: httpx.Client, email: str) -> dict:
    return next(u for u in api.get("/users", params={"limit": 200}).json()["items"] if u["email"] == email)


def test_a_sim_value_cannot_run_script_in_an_admins_browser(browser, lab_server):
    lab = lab_server
    with lab.api("admin") as admin_api:
        rid = _user(admin_api, "researcher@browser.test")["id"]
    # The payload of the finding: when the admin's browser focuses the input, PATCH the researcher
    # to admin with the admin's CSRF cookie.
    js = ("window.__xss=1;fetch(`/api/v1/users/" + str(rid) + "`,{method:`PATCH`,credentials:`same-origin`,"
          "headers:{[`Content-Type`]:`application/json`,[`X-CSRF-Token`]:document.cookie.match(/gse_csrf=([^;]+)/)[1]},"
          "body:JSON.stringify({role:`admin`})})")
    assert " " not in js and '"' not in js  # an unquoted attribute value once `"` ends the quoted one
    # a text parameter (the hip's mechanism model) carries it: the values a typed parameter may hold
    value = f'x" autofocus onfocus={js} data-x="'
    with lab.api("researcher") as api:
        r = api.patch("/prostheses/otto-7e7", json={"sim": {
            **api.get("/prostheses/otto-7e7").json()["sim"],
            "polycentric_model": {"value": value, "source": "assumed: <img src=x onerror=alert(1)>"}}})
        assert r.status_code == 200, r.text
    ctx, page, seen = watched(browser, lab, "admin")
    resp = page.goto(lab.url + "/prostheses/otto-7e7")
    box = page.locator('tr[data-key="polycentric_model"] input[name=value]')
    box.focus()
    page.wait_for_timeout(1500)
    with lab.api("admin") as admin_api:
        became = _user(admin_api, "researcher@browser.test")["role"]
    assert became == "researcher" and page.evaluate("window.__xss") is None, "the sim value ran script"
    assert box.input_value() == value
    assert box.get_attribute("onfocus") is None and box.get_attribute("autofocus") is None
    assert page.evaluate("window.__xss") is None
    with lab.api("admin") as admin_api:
        assert _user(admin_api, "researcher@browser.test")["role"] == "researcher"
    assert page.evaluate("window.__csp") == [] and seen["console_csp"] == [] and seen["dialogs"] == []
    csp = resp.headers["content-security-policy"]
    assert "script-src 'self' 'nonce-" in csp and "object-src 'none'" in csp and "base-uri 'none'" in csp
    assert "frame-ancestors 'none'" in csp and "unsafe-inline" not in csp.split("style-src")[0]
    assert resp.headers["x-content-type-options"] == "nosniff" and resp.headers["referrer-policy"]
    ctx.close()


def test_a_prosthesis_named_like_a_comment_leaves_the_job_form_working(browser, lab_server):
    lab = lab_server
    with lab.api("researcher") as api:
        r = api.post("/prostheses", json={"slug": "comment-hip", "name": "<!--<script>", "component": "hip",
                                          "source": "</script><script>alert(2)</script>"})
        assert r.status_code == 201, r.text
    ctx, page, seen = watched(browser, lab, "clinician")
    page.goto(lab.url + "/jobs/new?kind=simulate")
    page.wait_for_selector("#job-fields select, #job-fields input")
    options = page.evaluate("JSON.parse(document.getElementById('job-options').textContent)")
    assert {"value": "comment-hip", "label": "<!--<script>"} in options["hips"]
    assert page.locator("#job-fields [name=prosthesis] option", has_text="<!--<script>").count() == 1
    assert page.locator("#job-submit").is_visible()
    page.goto(lab.url + "/prostheses/comment-hip")
    assert page.locator("h1").inner_text().startswith("<!--<script>")
    assert page.evaluate("window.__csp") == [] and seen["console_csp"] == [] and seen["dialogs"] == []
    ctx.close()


PAGES = ["/", "/subjects", "/prostheses", "/prostheses/otto-7e7", "/prostheses/compare", "/trials", "/jobs",
         "/jobs/new", "/models", "/studies", "/account", "/admin/users", "/admin/audit", "/jobs/999999"]


@pytest.mark.parametrize("role", ["viewer", "clinician", "researcher", "admin"])
def test_every_page_runs_under_the_csp_without_a_violation(browser, lab_server, role):
    lab = lab_server
    ctx, page, seen = watched(browser, lab, role)
    for path in PAGES:
        resp = page.goto(lab.url + path)
        assert resp.status < 500, (path, resp.status)
        assert "nonce-" in resp.headers.get("content-security-policy", ""), path
        page.wait_for_load_state("load")
        assert page.evaluate("window.__csp") == [], path
    assert seen["console_csp"] == [] and seen["dialogs"] == []
    assert not [r for r in seen["responses"] if r[0] >= 500]
    ctx.close()


def test_the_login_page_and_api_docs_have_the_csp_and_work(browser, lab_server):
    lab = lab_server
    ctx = browser.new_context()
    ctx.add_init_script(WATCH)
    page = ctx.new_page()
    resp = page.goto(lab.url + "/docs")
    assert "nonce-" in resp.headers["content-security-policy"]
    page.wait_for_selector("#swagger-ui .swagger-ui", timeout=30_000)  # its set-up script ran
    assert page.evaluate("window.__csp") == []
    resp = page.goto(lab.url + "/login")
    assert "nonce-" in resp.headers["content-security-policy"]
    page.fill("#email", "viewer@browser.test")
    page.fill("#password", PASSWORDS["viewer"])
    page.click("button[type=submit]")
    page.wait_for_url(lab.url + "/")
    assert page.evaluate("window.__csp") == []
    ctx.close()


def test_templates_have_no_inline_handlers_or_scripts():
    """The class of bug, checked at the source: no on…= attributes, no javascript: URLs, no inline
    executable <script> (only JSON data blocks and nonce'd external files), no |safe on user data."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "frontend"
    for path in list((root / "templates").glob("*.html")):
        text = path.read_text()
        assert not re.search(r"\son[a-z]+\s*=", text, re.I), path
        assert "javascript:" not in text, path
        for m in re.finditer(r"<script([^>]*)>", text):
            attrs = m.group(1)
            if path.name.startswith("_report") or path.name.startswith("report_"):
                continue  # reports carry their scripts inline, allowed by hash (tested with the reports)
            assert "application/json" in attrs or ("src=" in attrs and "csp_nonce()" in attrs), (path, attrs)
        for m in re.finditer(r"\{\{([^}]*)\|\s*safe", text):
            assert m.group(1).strip() in ("head", "css", "plotly_js"), (path, m.group(0))
    for path in (root / "static").glob("*.js"):
        text = path.read_text()
        assert not re.search(r"\bon[a-z]+\s*=\s*[\"']", text), path  # no handler attributes in built HTML
        assert "eval(" not in text and "new Function" not in text, path


# --- 10. hostile data everywhere, every page and report, every role ---------------------------------

HOSTILE = ['"><img src=x-img onerror=alert(1)>', "</script><script>alert(2)</script>", "<!--<script>",
           "javascript:alert(3)", "' onmouseover='alert(4)' x='", "{{7*7}}${7*7}", "\u2028alert(5)\u2029",
           '<svg onload=alert(6)>', '<a href="x-link">x</a>', "&lt;b&gt;&amp;"]
ALL = " | ".join(HOSTILE)


def _c3d_bytes() -> bytes:
    import tempfile
    from pathlib import Path

    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "walk.c3d"
        write_c3d(synth_walk(demo_subject("H1"), 1.0, 4.0, seed=3), path)
        return path.read_bytes()


def _seed_hostile(lab) -> dict:
    ids = {}
    with lab.api("clinician") as api:
        r = api.post("/subjects", json={"code": "HX1", "group": "amputee", "amputation": "transfemoral",
                                        "amputated_side": "left", "notes": ALL})
        assert r.status_code == 201, r.text
        ids["subject"] = r.json()["id"]
        r = api.post("/trials", data={"subject_id": str(ids["subject"]), "speed_mps": "1.0", "notes": ALL},
                     files=[("file", (HOSTILE[0][:40].replace("/", "_") + ".c3d", _c3d_bytes(),
                                      "application/octet-stream"))])
        assert r.status_code == 201, r.text
        ids["trial"] = r.json()["id"]
        assert api.post("/tokens", json={"name": ALL[:200]}).status_code == 201
    with lab.api("researcher") as api:
        from gse.prosthesis.params import schema

        # every hostile string as a parameter's source, and all of them as the one text parameter's value
        keys = sorted(k for k, p in schema("hip").items() if p.kind == "float")[:len(HOSTILE)]
        sim = {k: {"value": 1.0, "source": h} for k, h in zip(keys, HOSTILE)}
        sim["polycentric_model"] = {"value": ALL, "source": "assumed: " + ALL}
        r = api.post("/prostheses", json={"slug": "hostile-hip", "name": HOSTILE[0][:120], "component": "hip",
                                          "manufacturer": ALL[:200], "source": ALL, "sim": sim})
        assert r.status_code == 201, r.text
    with lab.api("admin") as api:
        ok = api.post("/jobs", json={"kind": "noop", "params": {"message": ALL[:1000]}})
        bad = api.post("/jobs", json={"kind": "noop", "params": {"message": ALL[:1000], "fail": True}})
        assert ok.status_code == 201 and bad.status_code == 201
        ids["jobs"] = [ok.json()["id"], bad.json()["id"]]
        r = api.post("/users", json={"email": "hostile+x@example.org", "role": "viewer",
                                     "password": "hostile-password-1"})
        assert r.status_code == 201, r.text
        deadline = time.monotonic() + 120
        while any(api.get(f"/jobs/{j}").json()["status"] not in ("succeeded", "failed") for j in ids["jobs"]):
            assert time.monotonic() < deadline
            time.sleep(0.5)
    return ids


def _allowed(url: str, base: str) -> bool:
    if url.startswith(("data:", "blob:")):
        return True
    if not url.startswith(base + "/"):
        return False
    path = url[len(base):].split("?")[0]
    return path.startswith(("/static/", "/vendor/", "/api/v1/", "/viewer/", "/favicon")) or path in PAGE_PATHS


PAGE_PATHS: set[str] = set()


def test_hostile_text_in_every_field_runs_nothing_on_any_page_for_any_role(browser, lab_server, tmp_path):
    import time as _t

    lab = lab_server
    ids = _seed_hostile(lab)
    pages = ["/", "/subjects", f"/subjects/{ids['subject']}", "/prostheses", "/prostheses/hostile-hip",
             "/prostheses/compare", "/trials", f"/trials/{ids['trial']}", "/jobs", *[f"/jobs/{j}" for j in ids["jobs"]],
             "/jobs/new", "/jobs/new?kind=simulate&prefill=" + json.dumps({"prosthesis": HOSTILE[1]}),
             "/models", "/studies", "/account", "/admin/users", "/admin/audit"]
    PAGE_PATHS.update(p.split("?")[0] for p in pages)
    for role in ("viewer", "clinician", "researcher", "admin"):
        ctx, page, seen = watched(browser, lab, role)
        requests = []
        page.on("request", lambda r: requests.append(r.url))
        for path in pages:
            resp = page.goto(lab.url + path)
            assert resp.status < 500, (role, path, resp.status)
            page.wait_for_load_state("load")
            _t.sleep(0.2)
            # hover and focus everything once: handlers injected as attributes would fire now
            page.evaluate("document.querySelectorAll('input, textarea, a, td').forEach(e => { try { e.focus(); "
                          "e.dispatchEvent(new MouseEvent('mouseover', {bubbles: true})); } catch (x) {} })")
            assert page.evaluate("window.__csp") == [], (role, path, page.evaluate("window.__csp"))
            assert page.locator("img[src='x-img'], svg[onload], [onmouseover], [onerror]").count() == 0, (role, path)
        assert seen["dialogs"] == [], (role, seen["dialogs"])
        assert seen["console_csp"] == [], (role, seen["console_csp"][:3])
        assert not [r for r in seen["responses"] if r[0] >= 500], role
        unexpected = [u for u in requests if not _allowed(u, lab.url)]
        assert unexpected == [], (role, unexpected[:5])
        ctx.close()
    # the downloaded report, opened from a file, offline
    ctx, page, seen = watched(browser, lab, "clinician")
    with page.expect_download() as dl:
        page.goto(f"{lab.url}/trials/{ids['trial']}")
        page.get_by_role("link", name="Download report (one HTML file)").click()
    path = tmp_path / "hostile-report.html"
    dl.value.save_as(path)
    off = browser.new_context(offline=True)
    off.add_init_script(WATCH)
    opage = off.new_page()
    dialogs = []
    opage.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    opage.goto(path.as_uri())
    opage.wait_for_timeout(2000)
    assert dialogs == [] and opage.evaluate("window.__csp") == []
    assert HOSTILE[2] in opage.inner_text("body") or "HX1" in opage.inner_text("body")
    off.close()
    ctx.close()
