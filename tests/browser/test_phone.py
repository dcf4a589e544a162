"""Every dashboard page of a lab with data (H1's capture, a small study over two hip prostheses under both
controllers, the jobs that made them) at a phone's 390×844: nothing is wider than the screen (tables
scroll inside their own box, the navigation wraps), and every trial, run and study page opens with its
verdict. Screenshots under test-artifacts/screenshots/phone-*.png."""

from __future__ import annotations

import time

import pytest

from tests.browser.helpers import CSP_WATCH, PASSWORDS, csp_violations, screenshot
from tests.browser.test_dashboard import _c3d, _subject_id

pytestmark = [pytest.mark.browser, pytest.mark.timeout(600)]

PHONE = {"width": 390, "height": 844}


@pytest.fixture(scope="module")
def lab(lab_server):
    """H1's capture at 1.0 m/s and a study of two hip prostheses at 1.0 m/s under both controllers."""
    with lab_server.api("clinician") as api:
        r = api.post("/trials", data={"subject_id": str(_subject_id(api, "H1")), "speed_mps": "1.0"},
                     files=[("file", ("H1_1.0mps.c3d", _c3d("H1", 1.0, 14.0, seed=11), "application/octet-stream"))])
        assert r.status_code == 201, r.text
        lab_server.capture = r.json()["id"]
        deadline = time.monotonic() + 120
        while api.get(f"/trials/{lab_server.capture}").json().get("analysis_status") != "succeeded":
            assert time.monotonic() < deadline, "the capture's analysis did not finish"
            time.sleep(0.5)
        r = api.post("/jobs", json={"kind": "study", "params": {"subject": "H1", "prostheses": ["otto-7e7", "helix-3d"],
                                                                   "speeds_mps": [1.0], "duration_s": 10.0}})
        assert r.status_code in (200, 201, 202), r.text
        lab_server.study = r.json()["id"]
        deadline = time.monotonic() + 400
        while (job := api.get(f"/jobs/{lab_server.study}").json())["status"] not in ("succeeded", "failed", "cancelled"):
            assert time.monotonic() < deadline, "the study did not finish"
            time.sleep(1)
        assert job["status"] == "succeeded", job.get("error")
        lab_server.runs = [r["trial_id"] for r in job["result"]["runs"] if r.get("trial_id")]
        lab_server.subject = _subject_id(api, "H1")
    return lab_server


@pytest.fixture(scope="module")
def phone(browser, lab):
    ctx = browser.new_context(viewport=PHONE, device_scale_factor=1, is_mobile=True, has_touch=True)
    ctx.add_init_script(CSP_WATCH)
    ctx.set_default_timeout(60_000)
    page = ctx.new_page()
    page.goto(lab.url + "/login")
    page.fill("#email", "admin@browser.test")
    page.fill("#password", PASSWORDS["admin"])
    page.click("button[type=submit]")
    page.wait_for_url(lab.url + "/")
    yield page
    ctx.close()


def _overflow(page) -> dict:
    """The document's width and the widest elements that stick out past the viewport (for the message)."""
    return page.evaluate("""() => {
      const w = document.documentElement.clientWidth;
      const out = [];
      for (const el of document.querySelectorAll('body *')) {
        const r = el.getBoundingClientRect();
        if (r.right > w + 1 && r.width > 0) {
          let p = el.parentElement, clipped = false;
          while (p) { const o = getComputedStyle(p).overflowX; if (o === 'auto' || o === 'scroll' || o === 'hidden') { clipped = true; break; } p = p.parentElement; }
          if (!clipped) out.push(el.tagName.toLowerCase() + (el.id ? '#' + el.id : '') + (el.className && typeof el.className === 'string' ? '.' + el.className.split(' ').join('.') : '') + ' right=' + Math.round(r.right));
        }
      }
      return {scroll: document.documentElement.scrollWidth, client: w, offenders: out.slice(0, 8)};
    }""")


def test_no_page_is_wider_than_a_phone_and_every_result_page_has_a_verdict(phone, lab):
    page = phone
    pages = ["/", "/subjects", f"/subjects/{lab.subject}", "/prostheses", "/prostheses/otto-7e7",
             "/prostheses/compare", "/prostheses/compare?speed=1.0&controller=position", "/trials",
             f"/trials/{lab.capture}", *(f"/trials/{t}" for t in lab.runs), "/jobs", f"/jobs/{lab.study}",
             "/jobs/new?kind=simulate", "/jobs/new?kind=study", "/models", "/studies", f"/studies/{lab.study}",
             "/account", "/admin/users", "/admin/audit"]
    wide = {}
    for path in pages:
        resp = page.goto(lab.url + path)
        assert resp is not None and resp.status == 200, (path, resp and resp.status)
        page.wait_for_load_state("load")
        page.wait_for_timeout(300)  # plots lay themselves out after load
        o = _overflow(page)
        if o["scroll"] > PHONE["width"] + 1:
            wide[path] = o
        screenshot(page, "phone-" + (path.strip("/").replace("/", "-").replace("?", "-").replace("&", "-") or "home"))
        if path.startswith(("/trials/", "/studies/")):
            box = page.locator("#verdict")
            assert box.count() == 1, f"{path} has no verdict"
            assert box.get_attribute("data-level") in ("good", "caution", "bad"), (path, box.inner_text())
            assert len(box.locator(".verdict-headline").inner_text()) > 20
    assert not wide, wide
    assert csp_violations(page) == []


def test_the_runs_verdicts_name_stance_and_grf_and_compare_with_the_other_runs(phone, lab):
    page = phone
    for t in lab.runs:
        page.goto(lab.url + f"/trials/{t}")
        text = page.locator("#verdict").inner_text()
        assert "stance" in text and "N/kg" in text, text
        assert "other run" in text, text  # compared with the same capture's other runs
    page.goto(lab.url + f"/trials/{lab.capture}")
    text = page.locator("#verdict").inner_text()
    assert "suitable for the robot" in text.lower() and "|SI|" in text, text
    page.goto(lab.url + f"/studies/{lab.study}")
    text = page.locator("#verdict").inner_text()
    assert "(paper 45 %)" in text and "docs/results.md" in text, text
