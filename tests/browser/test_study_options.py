"""A study's attribution and sensitivity options from the dashboard's job form, in headless
Chromium against a real `gse serve`: the form offers them (ablation as a checkbox, the ANN parts
as choices, sensitivity as JSON), a submitted study runs them, and its page shows both tables."""

from __future__ import annotations

import re
import time

import pytest

from tests.browser.helpers import log_in, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.timeout(600)]


@pytest.fixture(scope="module")
def lab(lab_server):
    import tempfile
    from pathlib import Path

    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    with lab_server.api("clinician") as api, tempfile.TemporaryDirectory() as d:
        path = Path(d) / "H1_1.0mps.c3d"
        write_c3d(synth_walk(demo_subject("H1"), 1.0, 14.0, seed=11), path)
        sid = api.get("/subjects", params={"code": "H1"}).json()["items"][0]["id"]
        r = api.post("/trials", data={"subject_id": str(sid), "speed_mps": "1.0"},
                     files=[("file", (path.name, path.read_bytes(), "application/octet-stream"))])
        assert r.status_code == 201, r.text
    return lab_server


def test_the_study_form_runs_an_ablation_and_a_sensitivity_study(browser, lab):
    from playwright.sync_api import expect

    ctx, page = log_in(browser, lab, "clinician")
    problems = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.goto(lab.url + "/jobs/new?kind=study")
    expect(page.locator("#p-ablation")).to_have_attribute("type", "checkbox")
    expect(page.locator("#p-sensitivity")).to_have_attribute("placeholder", re.compile(r'"samples"'))
    assert page.locator("#p-ann_parts option").all_text_contents() == ["network", "observer", "force_feedforward"]
    # knees, feet and the OSL may join a study, and the OSL's trained-model arms are typed as JSON pairs
    offered = page.locator("#p-prostheses option").all_text_contents()
    assert any("3R60" in o for o in offered) and any("Open-Source Leg" in o for o in offered), offered
    expect(page.locator("label[for=p-osl_models]")).to_contain_text("trained models")
    expect(page.locator("#p-osl_models")).to_have_attribute("placeholder", re.compile(r'"equilibrium"'))
    page.select_option("#p-subject", "H1")
    page.select_option("#p-prostheses", ["otto-7e7"])
    page.fill("#p-speeds_mps", "1.0")
    page.fill("#p-duration_s", "9")
    page.fill("#p-seed", "2")
    page.check("#p-ablation")
    page.fill("#p-sensitivity", '{"samples": 2, "batch_size": 10}')
    screenshot(page, "job_form_study_sensitivity")
    page.click("#job-submit")
    page.wait_for_url(re.compile(r".*/jobs/\d+$"))
    job_id = int(page.url.rsplit("/", 1)[1])
    with lab.api("viewer") as api:
        job = api.get(f"/jobs/{job_id}").json()
        assert job["params"]["ablation"] is True and job["params"]["sensitivity"]["samples"] == 2
        deadline = time.monotonic() + 500
        while job["status"] not in ("succeeded", "failed", "cancelled") and time.monotonic() < deadline:
            time.sleep(1)
            job = api.get(f"/jobs/{job_id}").json()
    assert job["status"] == "succeeded", job["error"]
    page.goto(f"{lab.url}/studies/{job_id}")
    abl = page.locator("section[aria-labelledby=abl]")
    expect(abl).to_contain_text("τ_HDP feed-forward")
    assert abl.locator("tbody tr").count() == 7  # three parts alone, three pairs, all three
    rank = page.locator("section[aria-labelledby=rank]")
    expect(rank).to_contain_text("mean interface |fz|")
    expect(rank).to_contain_text("2 times")
    screenshot(page, "study_ablation_ranking")
    assert not problems, problems
    ctx.close()
