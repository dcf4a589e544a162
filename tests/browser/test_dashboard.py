"""The clinician dashboard in headless Chromium against a real `gse serve`: log in, subjects,
upload a capture and read its analysis, submit a simulation and watch it finish, the 3D view of
the simulated trial (canvas drawn, timeline moves the shown time), plots with their series, a
viewer offered nothing to submit, and a self-contained report. Each page is saved under
test-artifacts/screenshots/."""

from __future__ import annotations

import io
import re
import time

import httpx
import pytest

from tests.browser.helpers import CSP_WATCH, csp_violations, log_in, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.timeout(300)]


def _c3d(subject: str, speed: float, duration: float, seed: int) -> bytes:
    import tempfile
    from pathlib import Path

    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"{subject}.c3d"
        write_c3d(synth_walk(demo_subject(subject), speed, duration, seed=seed), path)
        return path.read_bytes()


def _subject_id(api: httpx.Client, code: str) -> int:
    return api.get("/subjects", params={"code": code}).json()["items"][0]["id"]


@pytest.fixture(scope="module")
def state():
    return {}


@pytest.fixture(scope="module")
def lab(lab_server):
    """The healthy capture the simulation replays (and the able-bodied reference at 1.0 m/s)."""
    with lab_server.api("clinician") as api:
        body = _c3d("H1", 1.0, 14.0, seed=11)
        r = api.post("/trials", data={"subject_id": str(_subject_id(api, "H1")), "speed_mps": "1.0"},
                     files=[("file", ("H1_1.0mps.c3d", body, "application/octet-stream"))])
        assert r.status_code == 201, r.text
        lab_server.h1_trial = r.json()["id"]
    return lab_server


@pytest.fixture(scope="module")
def clinician(browser, lab):
    ctx, page = log_in(browser, lab, "clinician")
    yield page
    ctx.close()


def _canvas_share(png: bytes) -> float:
    """Share of pixels that differ clearly from the canvas' most common (background) colour."""
    import numpy as np
    from PIL import Image

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    flat = img.reshape(-1, 3)
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    bg = colours[counts.argmax()]
    return float((np.abs(flat - bg).max(axis=1) > 30).mean())


def _job_ended(page, status, timeout_ms: int) -> None:
    """Wait for the job page to show ``status`` (a string or pattern) and then for the reload it makes
    of itself when the job ends (400 ms later): the reloaded page's job box is no longer live. A
    screenshot or click in between would race the navigation."""
    from playwright.sync_api import expect

    expect(page.locator("#job-status")).to_have_text(status, timeout=timeout_ms)
    expect(page.locator(".job-live[data-live]")).to_have_count(0, timeout=30_000)
    page.wait_for_load_state()


def test_login_rejects_a_wrong_password_then_opens_home(browser, lab):
    from playwright.sync_api import expect

    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    page = ctx.new_page()
    page.goto(lab.url + "/trials")
    assert "/login" in page.url  # pages need a login
    page.fill("#email", "clinician@browser.test")
    page.fill("#password", "not-the-password")
    page.click("button[type=submit]")
    expect(page.get_by_role("alert")).to_contain_text("Wrong e-mail or password")
    screenshot(page, "login")
    page.fill("#password", "clinician-password-1")
    page.click("button[type=submit]")
    page.wait_for_url(lab.url + "/trials")
    page.goto(lab.url + "/")
    expect(page.get_by_role("heading", name="Recent trials")).to_be_visible()
    expect(page.locator("header")).to_contain_text("clinician@browser.test")
    screenshot(page, "home")
    page.get_by_role("button", name="Log out").click()
    page.wait_for_url(re.compile(r".*/login$"))
    page.goto(lab.url + "/")
    assert "/login" in page.url
    ctx.close()


def test_submit_a_simulation_from_the_job_form(clinician, lab, state):
    from playwright.sync_api import expect

    page = clinician
    page.goto(lab.url + "/jobs")
    page.click("#submit-job")
    page.select_option("#job-kind", "simulate")
    expect(page.locator("#p-subject")).to_be_visible()
    page.select_option("#p-subject", "H1")
    page.select_option("#p-prosthesis", "otto-7e7")
    page.fill("#p-speed_mps", "9")  # out of range: the browser refuses before anything is sent
    page.fill("#p-duration_s", "9")
    page.click("#job-submit")
    assert "/jobs/new" in page.url
    assert page.locator("#p-speed_mps").evaluate("e => e.validity.rangeOverflow")
    page.fill("#p-speed_mps", "1.0")
    page.select_option("#p-controller", "ann")
    screenshot(page, "job_form_simulate")
    page.click("#job-submit")
    page.wait_for_url(re.compile(r".*/jobs/\d+$"))
    state["sim_job"] = int(page.url.rsplit("/", 1)[1])
    expect(page.locator("#job-status")).to_have_text(re.compile("queued|running|succeeded"))
    screenshot(page, "job_simulate_live")


def test_subject_list_shows_table_iii(clinician, lab):
    from playwright.sync_api import expect

    page = clinician
    page.goto(lab.url + "/subjects")
    rows = page.locator("main table tbody tr")
    codes = [rows.nth(i).locator("td").first.inner_text() for i in range(rows.count())]
    assert {"HD", "H1", "H2"} <= set(codes)
    hd = page.locator("main table tbody tr", has_text="hip-disarticulation")
    expect(hd).to_contain_text("amputee")
    expect(page.get_by_role("button", name="Add subject")).to_be_visible()  # a clinician may add subjects
    screenshot(page, "subjects")


def test_upload_a_capture_and_see_its_analysis(clinician, lab, state, tmp_path):
    from playwright.sync_api import expect

    page = clinician
    path = tmp_path / "HD_1.0mps.c3d"
    path.write_bytes(_c3d("HD", 1.0, 12.0, seed=5))
    page.goto(lab.url + "/trials")
    page.select_option("#u-subject", label="HD (amputee)")
    page.set_input_files("#u-file", str(path))
    page.fill("#u-speed", "1.0")
    page.click("form[data-upload] button[type=submit]")
    page.wait_for_url(re.compile(r".*/trials/\d+$"))
    state["hd_trial"] = int(page.url.rsplit("/", 1)[1])
    # the page follows the analysis job live and reloads when it ends
    expect(page.locator(".verdict")).to_have_text("not suitable for the robot", timeout=90_000)
    expect(page.locator("#results")).to_be_visible()
    expect(page.get_by_role("link", name="HD_1.0mps.c3d")).to_be_visible()
    names = page.evaluate("document.getElementById('gait-grf').data.map(t => t.name)")
    assert {"left side (prosthetic)", "right side (intact)"} <= set(names)
    # the published reference of the trial's speed class is named in the legend (it has no GRF band)
    kin_names = page.evaluate("document.getElementById('gait-angles-sagittal').data.map(t => t.name)")
    assert any(n.startswith("reference: Schwartz et al. 2008") for n in kin_names), kin_names
    si = page.evaluate("document.getElementById('si').data.map(t => [t.name, t.x])")
    assert si and "Hip flexion angle" in si[0][1]
    kin = page.evaluate("document.getElementById('gait-angles-sagittal').data.map(t => t.name)")
    assert "left side (prosthetic)" in kin
    assert "Gait cycle (%)" in page.evaluate("document.getElementById('gait-grf').layout.xaxis.title.text")
    screenshot(page, "trial_capture")
    page.get_by_role("link", name="HD", exact=True).first.click()
    expect(page.get_by_role("heading", name="Subject HD")).to_be_visible()
    expect(page.locator(".verdict")).to_have_text("not suitable for the robot")
    expect(page.locator("main")).to_contain_text("hip-disarticulation")
    names = page.evaluate("document.getElementById('subject-si').data.map(t => t.name)")
    assert names and names[0].startswith("HD")
    screenshot(page, "subject_detail")


def test_the_simulation_finishes_and_its_trial_has_the_expected_plots(clinician, lab, state):
    from playwright.sync_api import expect

    page = clinician
    page.goto(f"{lab.url}/jobs/{state['sim_job']}")
    _job_ended(page, "succeeded", 180_000)
    expect(page.locator("pre.log")).to_contain_text("stored simulated trial")
    # a small study (two prostheses at 1 m/s under both controllers) runs while the next tests do
    open_trial = page.get_by_role("link", name=re.compile(r"Open simulated trial \d+")).get_attribute("href")
    state["sim_trial"] = int(open_trial.rstrip("/").rsplit("/", 1)[1])
    screenshot(page, "job_simulate_done")
    page.goto(lab.url + "/jobs/new?kind=study")
    page.select_option("#p-subject", "H1")
    page.select_option("#p-prostheses", ["otto-7e7", "rcm-hdp"])
    page.fill("#p-speeds_mps", "1.0")
    page.select_option("#p-controllers", ["position", "ann"])
    page.fill("#p-duration_s", "9")
    page.fill("#p-seed", "1")
    screenshot(page, "job_form_study")
    page.click("#job-submit")
    page.wait_for_url(re.compile(r".*/jobs/\d+$"))
    lab.study_job = int(page.url.rsplit("/", 1)[1])
    with lab.api("viewer") as api:
        params = api.get(f"/jobs/{lab.study_job}").json()["params"]
    assert params["prostheses"] == ["otto-7e7", "rcm-hdp"] and params["speeds_mps"] == [1.0]
    assert params["controllers"] == ["position", "ann"]
    page.goto(lab.url + open_trial)
    for fig_id, expected in (("tracking-position", {"ANN control"}),
                             ("gait-grf", {"left side (prosthetic)"}),
                             ("interface", {"fx", "fy", "fz", "tx", "ty", "tz"})):
        names = set(page.evaluate(f"document.getElementById('{fig_id}').data.map(t => t.name)"))
        assert expected <= names, (fig_id, names)
    assert page.evaluate("document.getElementById('tracking-position').layout.yaxis.title.text") == "error (mm)"


def test_a_clinician_goes_from_home_to_h1_at_1mps_its_replays_and_the_comparison(clinician, lab, state):
    """The path of the usability review: home → H1's capture at 1.0 m/s → a simulated run replaying it
    → the hip prostheses side by side at that speed, with the SI table filled in."""
    from playwright.sync_api import expect

    page = clinician
    page.goto(lab.url + "/")
    page.get_by_role("link", name="H1 capture at 1.0 m/s").click()
    expect(page.get_by_role("heading", level=1)).to_have_text(re.compile(r"Trial \d+: H1, capture, 1\.00 m/s"))
    names = page.evaluate("document.getElementById('gait-angles-sagittal').data.map(t => t.name)")
    ref = next(n for n in names if n.startswith("reference: Schwartz et al. 2008"))
    # the reference band sits behind the trial's curves: its traces come first
    assert names.index(ref) < names.index("left side")
    replays = page.locator("section", has=page.get_by_role("heading", name="Simulated test runs replaying this capture"))
    replays.get_by_role("link", name="Otto 7E7 at 1.0 m/s, ANN control").click()
    expect(page.get_by_role("heading", level=1)).to_contain_text("simulated, Otto 7E7, 1.00 m/s, ANN control")
    related = page.get_by_role("navigation", name="Related")
    expect(related).to_contain_text("Replays H1's capture at 1.0 m/s")
    assert page.get_by_role("button", name="Analyse again").count() == 0  # not offered for a simulated run
    si = page.evaluate("document.getElementById('si').data.map(t => [t.name, t.x, t.y])")
    assert si and si[0][0].startswith("Otto 7E7") and all(v is not None for v in si[0][2])
    screenshot(page, "path_simulated_trial")
    related.get_by_role("link", name="Compare the hip prostheses at 1.0 m/s").click()
    page.wait_for_url(re.compile(r".*/prostheses/compare\?.*speed=1"))
    expect(page.locator("#cmp-speed")).to_have_value("1.0")
    si_table = page.locator("section", has=page.get_by_role("heading", name=re.compile("Symmetry index against")))
    expect(si_table.locator("tbody tr").first).to_contain_text("Otto 7E7")
    expect(si_table).not_to_contain_text("No symmetry index")
    assert page.locator("#grid-si-1").count() == 1 and page.locator("#grid-interface").count() == 1
    itf = page.evaluate("document.getElementById('grid-interface').data.map(t => t.name)")
    assert "Otto 7E7" in itf
    screenshot(page, "path_compare_1mps")


def test_3d_view_draws_and_the_timeline_moves_the_shown_time(clinician, lab, state):
    from playwright.sync_api import expect

    page = clinician
    page.goto(f"{lab.url}/trials/{state['sim_trial']}")
    frame = page.frame_locator("iframe#viewer")
    canvas = frame.locator("canvas").first
    canvas.wait_for(state="visible", timeout=60_000)
    deadline = time.monotonic() + 60
    share = 0.0
    while time.monotonic() < deadline:
        share = _canvas_share(canvas.screenshot())
        if share > 0.01:
            break
        time.sleep(0.5)
    assert share > 0.01, f"the 3D canvas stayed blank ({share:.4f} of its pixels drawn)"
    expect(frame.get_by_text("t = 0.00 s")).to_be_visible(timeout=30_000)
    expect(frame.get_by_text("prosthetic hip angle")).to_be_visible()
    box = frame.locator(".mantine-NumberInput-input").first
    box.fill("3")
    box.press("Enter")
    expect(frame.get_by_text("t = 3.00 s")).to_be_visible(timeout=15_000)
    screenshot(page, "trial_simulated_3d")
    frame.get_by_role("button", name="Play").click()
    expect(frame.get_by_text(re.compile(r"t = (?!3\.00)\d+\.\d\d s"))).to_be_visible(timeout=15_000)
    assert csp_violations(page) == []  # the viser client runs under the viewer's strict CSP


def test_comparison_and_study_pages(clinician, lab):
    from playwright.sync_api import expect

    page = clinician
    page.goto(lab.url + "/prostheses")
    expect(page.locator("main table")).to_contain_text("Helix3D")
    screenshot(page, "prostheses")
    page.get_by_role("button", name="Compare the chosen hip prostheses").click()
    page.wait_for_url(re.compile(r".*/prostheses/compare.*"))
    expect(page.get_by_role("heading", name="Interface force and torque (paper Table IV)")).to_be_visible()
    expect(page.locator("main table").first).to_contain_text("Otto 7E7")
    names = page.evaluate("document.getElementById('grid-grf').data.map(t => t.name)")
    assert "Otto 7E7" in names
    names = page.evaluate("document.getElementById('grid-hip').data.map(t => t.name)")
    assert any(n.startswith("reference: Schwartz et al. 2008") for n in names), names
    screenshot(page, "compare")
    for path, name in (("/studies", "studies"), ("/models", "models")):
        page.goto(lab.url + path)
        screenshot(page, name)


def test_a_viewer_is_offered_nothing_to_submit(browser, lab, state):
    from playwright.sync_api import expect

    ctx, page = log_in(browser, lab, "viewer")
    page.goto(lab.url + "/jobs")
    expect(page.locator("main")).to_contain_text("can follow jobs but not submit them")
    assert page.locator("#submit-job").count() == 0
    assert page.get_by_role("button", name="Submit").count() == 0
    screenshot(page, "jobs_viewer")
    page.goto(lab.url + "/trials")
    assert page.locator("form[data-upload]").count() == 0
    page.goto(f"{lab.url}/trials/{state['hd_trial']}")
    assert page.get_by_role("button", name="Analyse again").count() == 0
    assert page.get_by_role("link", name="Simulate with a hip prosthesis").count() == 0
    page.goto(lab.url + "/subjects")
    assert page.get_by_role("button", name="Add subject").count() == 0
    r = page.request.get(lab.url + "/jobs/new")
    assert r.status == 403
    page.goto(lab.url + "/prostheses/otto-7e7")
    expect(page.locator("#sim-table")).to_contain_text("hip stiffness")
    assert page.locator("#prosthesis-form, #sim-form").count() == 0 and page.locator("main input").count() == 0
    assert page.get_by_role("link", name="Users").count() == 0 and page.get_by_role("link", name="Audit log").count() == 0
    for path in ("/admin/users", "/admin/audit"):
        assert page.request.get(lab.url + path).status == 403
    screenshot(page, "prosthesis_viewer")
    ctx.close()


def test_the_viewer_proxy_needs_a_login(lab, state):
    r = httpx.get(f"{lab.url}/viewer/{state['sim_trial']}/", timeout=30)
    assert r.status_code == 401
    from websockets.sync.client import connect
    from websockets.exceptions import InvalidStatus, ConnectionClosed

    try:
        with connect(f"ws://127.0.0.1:{lab.port}/viewer/{state['sim_trial']}", subprotocols=["viser-v1.1.1"],
                     open_timeout=10) as ws:
            ws.recv(timeout=10)
        raise AssertionError("the viewer's websocket opened without a login")
    except (InvalidStatus, ConnectionClosed):
        pass


def test_the_trial_report_is_one_self_contained_file(browser, clinician, lab, state, tmp_path):
    from playwright.sync_api import expect

    page = clinician
    page.goto(f"{lab.url}/trials/{state['sim_trial']}")
    with page.expect_download() as dl:
        page.get_by_role("link", name="Download report (one HTML file)").click()
    path = tmp_path / "report.html"
    dl.value.save_as(path)
    html = path.read_text(encoding="utf-8")
    assert not re.search(r"""<(script|link|img|iframe)[^>]+(src|href)=["']?(https?:)?//""", html), "refers to the network"
    assert 'srcdoc="' in html and html.count('data-figure="') >= 4
    assert '<meta http-equiv="Content-Security-Policy"' in html and "'unsafe-inline'" not in html.split("style-src")[0]
    ctx = browser.new_context(offline=True)
    ctx.add_init_script(CSP_WATCH)
    offline = ctx.new_page()
    offline.goto(path.as_uri())
    expect(offline.locator(".js-plotly-plot").first).to_be_visible(timeout=30_000)
    # the report draws its figures one after another, then starts the 3D snapshot
    offline.wait_for_function("() => [...document.querySelectorAll('.plot')].every(e => e.querySelector('.main-svg'))",
                              timeout=60_000)
    assert offline.locator(".js-plotly-plot").count() >= 4
    offline.frame_locator("iframe.snapshot").locator("canvas").first.wait_for(state="visible", timeout=60_000)
    assert csp_violations(offline) == []  # plotly and the 3D snapshot run under the report's own CSP
    screenshot(offline, "report_trial")
    ctx.close()


def test_the_study_page_and_its_report(browser, clinician, lab, tmp_path):
    from playwright.sync_api import expect

    with lab.api("viewer") as api:
        deadline = time.monotonic() + 180
        while (job := api.get(f"/jobs/{lab.study_job}").json())["status"] not in ("succeeded", "failed", "cancelled"):
            assert time.monotonic() < deadline, job
            time.sleep(1)
    assert job["status"] == "succeeded", job
    page = clinician
    page.goto(lab.url + "/studies")
    page.get_by_role("link", name=f"study {lab.study_job}").click()
    expect(page.get_by_role("heading", name="Interface force and torque (paper Table IV)")).to_be_visible()
    table4 = page.locator("section", has=page.get_by_role("heading", name="Interface force and torque (paper Table IV)"))
    expect(table4.locator("table").first).to_contain_text("RCM HDP")
    reductions = page.locator("section", has=page.get_by_role("heading", name=re.compile("ANN control against")))
    assert reductions.locator("tbody tr").count() == 2  # one row per prosthesis at 1 m/s
    rmse = page.evaluate("document.getElementById('grid-rmse-position').data.map(t => t.name)")
    assert {"position control", "ANN control"} <= set(rmse)
    hip = page.evaluate("document.getElementById('grid-hip').data.map(t => t.name)")
    assert {"Otto 7E7", "RCM HDP"} <= set(hip)
    screenshot(page, "study")
    with page.expect_download() as dl:
        page.get_by_role("link", name="Download report (one HTML file)").click()
    path = tmp_path / "study.html"
    dl.value.save_as(path)
    html = path.read_text(encoding="utf-8")
    assert not re.search(r"""<(script|link|img|iframe)[^>]+(src|href)=["']?(https?:)?//""", html)
    assert 'srcdoc="' in html  # one run's 3D snapshot
    ctx = browser.new_context(offline=True)
    ctx.add_init_script(CSP_WATCH)
    offline = ctx.new_page()
    offline.goto(path.as_uri())
    expect(offline.locator(".js-plotly-plot").first).to_be_visible(timeout=30_000)
    expect(offline.get_by_role("heading", name="Interface force and torque (paper Table IV)")).to_be_visible()
    assert csp_violations(offline) == []
    screenshot(offline, "report_study")
    ctx.close()


def test_a_running_job_can_be_cancelled_from_its_page(clinician, lab):
    from playwright.sync_api import expect

    with lab.api("clinician") as api:
        # long enough to be still running when the page opens (the simulation runs many times real time)
        r = api.post("/jobs", json={"kind": "simulate", "params": {"subject": "H1", "speed_mps": 1.0, "duration_s": 600.0,
                                                                    "controller": "position"}})
        assert r.status_code == 201, r.text
        job_id = r.json()["id"]
    page = clinician
    page.goto(f"{lab.url}/jobs/{job_id}")
    page.get_by_role("button", name="Cancel job").click()
    _job_ended(page, "cancelled", 60_000)
    expect(page.get_by_role("button", name="Cancel job")).to_have_count(0)
    screenshot(page, "job_cancelled")


def test_a_researcher_edits_a_prosthesis_and_its_simulation_parameters(browser, lab):
    from playwright.sync_api import expect

    slug = "ottobock-3r60"  # a knee no test simulates, so the runs elsewhere in this module keep their inputs
    with lab.api("viewer") as api:
        before = api.get(f"/prostheses/{slug}").json()
    ctx, page = log_in(browser, lab, "researcher")
    page.goto(lab.url + "/prostheses")
    page.get_by_role("link", name=before["name"]).click()
    expect(page.get_by_role("heading", level=1)).to_contain_text(before["name"])
    page.fill("#pf-weight", "1170")
    page.fill("#pf-man", "Ottobock SE & Co. KGaA")
    page.click("#pf-save")
    expect(page.locator("#pf-status")).to_contain_text("Saved: weight_g, manufacturer")
    key = next(iter(before["sim"]))
    row = page.locator(f"#sim-table tr[data-key='{key}']")
    row.locator("[name=source]").fill("")
    page.click("#sim-save")  # a parameter without a source is refused before anything is sent
    expect(page.locator("#sim-status")).to_contain_text(f"{key}: needs a source")
    row.locator("[name=source]").fill("measured on the bench, 2026")
    page.fill("#sim-new-key", "shank_length_m")  # not a knee's parameter: refused, named, nothing saved
    page.fill("#sim-new-value", "0.41")
    page.fill("#sim-new-source", "assumed: median adult shank")
    page.click("#sim-save")
    expect(page.locator("#sim-status")).to_contain_text("shank_length_m")
    expect(page.locator("#sim-status")).to_contain_text("not a parameter of a knee prosthesis")
    for box in ("#sim-new-key", "#sim-new-value", "#sim-new-source"):
        page.fill(box, "")
    screenshot(page, "prosthesis_edit")
    page.click("#sim-save")
    expect(page.locator("#sim-status")).to_contain_text("Saved")
    with lab.api("viewer") as api:
        after = api.get(f"/prostheses/{slug}").json()
    assert after["weight_g"] == 1170 and after["manufacturer"] == "Ottobock SE & Co. KGaA"
    assert after["sim"][key] == {"value": before["sim"][key]["value"], "source": "measured on the bench, 2026"}
    assert "shank_length_m" not in after["sim"]
    assert {k: v for k, v in after["sim"].items() if k != key} == \
        {k: v for k, v in before["sim"].items() if k != key}
    ctx.close()


def test_api_tokens_are_shown_once_work_and_can_be_revoked(browser, lab):
    from playwright.sync_api import expect

    ctx, page = log_in(browser, lab, "clinician")
    page.get_by_role("link", name=re.compile("clinician@browser.test")).click()
    expect(page.get_by_role("heading", name="API tokens")).to_be_visible()
    page.fill("#tk-name", "gait-lab upload script")
    page.fill("#tk-days", "30")
    page.click("#tk-submit")
    expect(page.locator("#token-created")).to_be_visible()
    token = page.locator("#token-value").inner_text()
    assert token.startswith("gse_") and len(token) > 30
    screenshot(page, "account_token_created")
    me = httpx.get(f"{lab.url}/api/v1/auth/me", headers={"Authorization": f"Bearer {token}"}, timeout=30)
    assert me.status_code == 200 and me.json()["email"] == "clinician@browser.test"
    page.reload()
    assert token not in page.content()  # shown once only
    row = page.locator("#tokens-table tr", has_text="gait-lab upload script")
    expect(row).to_contain_text("active")
    row.get_by_role("button", name="Revoke").click()
    expect(row).to_contain_text("revoked")
    r = httpx.get(f"{lab.url}/api/v1/auth/me", headers={"Authorization": f"Bearer {token}"}, timeout=30)
    assert r.status_code == 401
    assert page.get_by_role("link", name="Users").count() == 0  # not an admin
    ctx.close()


def test_an_admin_manages_users_and_reads_the_audit_log(browser, lab):
    from playwright.sync_api import expect

    ctx, page = log_in(browser, lab, "admin")
    page.on("dialog", lambda d: d.accept())
    page.get_by_role("link", name="Users").click()
    expect(page.get_by_role("heading", name="Users", level=1)).to_be_visible()
    me = page.locator("#users-table tr", has_text="admin@browser.test")
    assert me.locator("select, button").count() == 0  # an admin cannot lock themselves out here
    page.fill("#nu-email", "physio@gse-lab.org")
    page.select_option("#nu-role", "viewer")
    page.fill("#nu-password", "physio-password-1")
    page.click("#nu-submit")
    row = page.locator("#users-table tr", has_text="physio@gse-lab.org")
    expect(row).to_contain_text("active", timeout=15_000)
    row.get_by_label("role of physio@gse-lab.org").select_option("clinician")
    row.get_by_role("button", name="Save role").click()
    expect(page.locator("#users-status")).to_contain_text("physio@gse-lab.org: clinician, active")
    # the page reloads itself after a change; the reloaded page's status line is empty
    expect(page.locator("#users-status")).to_have_text("", timeout=15_000)
    page.wait_for_load_state()
    row = page.locator("#users-table tr", has_text="physio@gse-lab.org")
    expect(row.get_by_label("role of physio@gse-lab.org")).to_have_value("clinician")
    login = httpx.post(f"{lab.url}/api/v1/auth/login", json={"email": "physio@gse-lab.org",
                                                             "password": "physio-password-1"}, timeout=30)
    assert login.status_code == 200
    row.get_by_role("button", name="Deactivate").click()
    expect(page.locator("#users-table tr", has_text="physio@gse-lab.org")).to_contain_text("deactivated",
                                                                                          timeout=15_000)
    login = httpx.post(f"{lab.url}/api/v1/auth/login", json={"email": "physio@gse-lab.org",
                                                             "password": "physio-password-1"}, timeout=30)
    assert login.status_code == 401
    screenshot(page, "users")
    page.get_by_role("link", name="Audit log").click()
    expect(page.locator("#audit-table")).to_contain_text("login")
    page.select_option("#a-action", "update")
    page.select_option("#a-entity", "user")
    page.get_by_role("button", name="Filter").click()
    rows = page.locator("#audit-table tbody tr")
    expect(rows.first).to_contain_text("admin@browser.test")
    texts = [rows.nth(i).inner_text() for i in range(rows.count())]
    assert any("role" in t and "clinician" in t for t in texts) and any("active" in t for t in texts)
    screenshot(page, "audit")
    ctx.close()


def test_an_admin_resets_a_password_and_the_user_changes_it_on_their_account_page(browser, lab):
    from playwright.sync_api import expect

    with lab.api("admin") as api:
        assert api.post("/users", json={"email": "nurse@gse-lab.org", "role": "clinician",
                                        "password": "first-password-1"}).status_code == 201
    ctx, page = log_in(browser, lab, "admin")
    page.get_by_role("link", name="Users").click()
    expect(page.get_by_role("heading", name="Reset a password")).to_be_visible()
    assert page.locator("#rp-user option", has_text="admin@browser.test").count() == 0  # own: on the account page
    page.select_option("#rp-user", label="nurse@gse-lab.org")
    page.fill("#rp-password", "given-by-admin-1")
    page.click("#rp-submit")
    expect(page.locator("#rp-status")).to_contain_text("New password set for nurse@gse-lab.org")
    ctx.close()

    def login(password):
        return httpx.post(f"{lab.url}/api/v1/auth/login", json={"email": "nurse@gse-lab.org", "password": password},
                          timeout=30).status_code

    assert login("first-password-1") == 401 and login("given-by-admin-1") == 200
    ctx = browser.new_context(viewport={"width": 1280, "height": 900})
    page = ctx.new_page()
    page.goto(lab.url + "/login")
    page.fill("#email", "nurse@gse-lab.org")
    page.fill("#password", "given-by-admin-1")
    page.click("button[type=submit]")
    page.wait_for_url(lab.url + "/")
    page.get_by_role("link", name=re.compile("nurse@gse-lab.org")).click()
    expect(page.get_by_role("heading", name="Password")).to_be_visible()
    page.fill("#pw-current", "wrong-password")
    page.fill("#pw-new", "my-own-password-1")
    page.fill("#pw-repeat", "my-own-password-2")
    page.click("#pw-submit")
    expect(page.locator("#pw-status")).to_contain_text("differ")  # caught before anything is sent
    page.fill("#pw-repeat", "my-own-password-1")
    page.click("#pw-submit")
    expect(page.locator("#pw-status")).to_contain_text("current password is wrong")
    page.fill("#pw-current", "given-by-admin-1")
    page.fill("#pw-new", "my-own-password-1")
    page.fill("#pw-repeat", "my-own-password-1")
    page.click("#pw-submit")
    expect(page.locator("#pw-status")).to_contain_text("Password changed")
    screenshot(page, "account_password_changed")
    page.reload()
    expect(page.get_by_role("heading", name="Password")).to_be_visible()  # still logged in here
    assert login("given-by-admin-1") == 401 and login("my-own-password-1") == 200
    ctx.close()


def _trace_names(page, fig_id: str) -> list[str]:
    """The trace names of a figure once plotly.js has drawn it."""
    page.wait_for_function(f"(() => {{ const e = document.getElementById('{fig_id}'); return e && e.data; }})()")
    return page.evaluate(f"document.getElementById('{fig_id}').data.map(t => t.name)")


def _submit_and_wait(page, lab, kind: str, fill, timeout_ms: int = 120_000) -> int:
    """Fill a job form (opened by the caller), submit it, follow the job to its end; the job's id."""

    fill(page)
    page.click("#job-submit")
    page.wait_for_url(re.compile(r".*/jobs/\d+$"))
    _job_ended(page, re.compile("succeeded|failed|cancelled"), timeout_ms)
    job_id = int(page.url.rsplit("/", 1)[1])
    with lab.api("viewer") as api:
        job = api.get(f"/jobs/{job_id}").json()
    assert job["status"] == "succeeded", (kind, job.get("error"))
    return job_id


def test_a_researcher_imports_trains_evaluates_exports_and_bypass_tests_from_forms(browser, lab, tmp_path_factory):
    """Quick settings (2 epochs, 3000 windows) on a 4-subject benchmark: the forms, the model page with
    its loss curves and the Pearson table beside the paper's, the artifacts and the bypass run."""
    from playwright.sync_api import expect

    from gse.synth import write_benchmark

    root = tmp_path_factory.mktemp("benchmark")
    write_benchmark(root, n_subjects=4, speeds_mps=(1.0, 1.4), duration_s=12.0, seed=3)
    ctx, page = log_in(browser, lab, "researcher")
    page.goto(lab.url + "/models")
    page.get_by_role("link", name="Import a benchmark").click()

    def fill_import(pg):
        pg.select_option("#p-kind", "camargo")
        pg.fill("#p-path", str(root))
        pg.fill("#p-name", "browser benchmark")
    _submit_and_wait(page, lab, "import", fill_import)
    page.goto(lab.url + "/models")
    page.get_by_role("link", name="Train a network").click()

    def fill_train(network):
        def fill(pg):
            pg.select_option("#p-network", network)
            pg.fill("#p-epochs", "2")
            pg.fill("#p-max_windows", "3000")
        return fill
    _submit_and_wait(page, lab, "train", fill_train("equilibrium"))
    page.get_by_role("link", name=re.compile(r"Open model \d+")).click()
    eq_id = int(page.url.rsplit("/", 1)[1])
    assert {"training", "validation"} <= set(_trace_names(page, "loss"))
    page.goto(lab.url + "/jobs/new?kind=train")
    _submit_and_wait(page, lab, "train", fill_train("impedance"))
    imp_id = int(page.get_by_role("link", name=re.compile(r"Open model \d+")).get_attribute("href").rsplit("/", 1)[1])
    page.goto(f"{lab.url}/models/{eq_id}")
    page.get_by_role("link", name="Evaluate").click()
    expect(page.locator("#p-model")).to_have_value(str(eq_id))  # prefilled from the model page
    _submit_and_wait(page, lab, "evaluate", lambda pg: None)
    page.goto(f"{lab.url}/models/{eq_id}")
    pearson = page.locator("section", has=page.get_by_role("heading", name="Pearson correlation with the benchmark"))
    knee = pearson.locator("tr", has_text="knee equilibrium angle")
    expect(knee).to_contain_text("0.98")  # the paper's value beside the measured ones
    cells = knee.locator("td.num")
    assert cells.nth(0).inner_text() != "–" and cells.nth(1).inner_text() != "–"
    screenshot(page, "model_evaluated")
    page.get_by_role("link", name="Export ONNX / TorchScript").click()
    _submit_and_wait(page, lab, "export", lambda pg: None)
    page.goto(f"{lab.url}/models/{eq_id}")
    expect(page.get_by_role("link", name="model.onnx")).to_be_visible()
    page.get_by_role("link", name="Bypass test").click()
    expect(page.locator("#p-model_equilibrium")).to_have_value(str(eq_id))

    def fill_bypass(pg):
        pg.select_option("#p-model_impedance", str(imp_id))
        pg.fill("#p-duration_s", "6")
    _submit_and_wait(page, lab, "bypass", fill_bypass)
    page.get_by_role("link", name=re.compile(r"Open simulated trial \d+")).click()
    assert {"benchmark (recorded)", "simulated OSL leg"} <= set(_trace_names(page, "bypass-cycles"))
    page.goto(lab.url + "/models")
    paper = page.locator("#paper-table")
    for value in ("0.89", "0.91", "0.78", "0.63", "0.98"):
        expect(paper).to_contain_text(value)
    screenshot(page, "models")
    ctx.close()
