"""The 3D view in real Chromium, several browsers on one trial: each has its own timeline (one
seeking or playing leaves the others at t = 0, paused; a new visitor opens at t = 0, paused),
1× plays in real time, a real capture shows a stick figure with its left and right legs in their
own colours, viser's software-rendering notice stays off the scene, and on a phone the panel
starts collapsed. Screenshots under test-artifacts/screenshots/."""

from __future__ import annotations

import io
import re
import time
from pathlib import Path

import numpy as np
import pytest

from tests.browser.helpers import CSP_WATCH, PASSWORDS, csp_violations, log_in, screenshot
from tests.conftest import need

pytestmark = [pytest.mark.browser, pytest.mark.timeout(600)]

PIG = Path("/work/shared/data/c3d/btk_PiG_Motion3_FF.c3d")  # BTK's Plug-in Gait sample (overground walk)
TIME = re.compile(r"t = (\d+\.\d\d) s")


def _synth_c3d(duration: float) -> bytes:
    import tempfile

    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "walk.c3d"
        write_c3d(synth_walk(demo_subject("H1"), 1.0, duration, seed=7), path)
        return path.read_bytes()


@pytest.fixture(scope="module")
def trials(lab_server):
    out = {}
    with lab_server.api("clinician") as api:
        sid = api.get("/subjects", params={"code": "H1"}).json()["items"][0]["id"]
        r = api.post("/trials", data={"subject_id": str(sid), "speed_mps": "1.0"},
                     files=[("file", ("H1_treadmill.c3d", _synth_c3d(20.0), "application/octet-stream"))])
        assert r.status_code == 201, r.text
        out["synth"] = r.json()["id"]
        need(PIG.exists(), f"{PIG} is not here")
        r = api.post("/trials", data={"subject_id": str(sid)},
                     files=[("file", (PIG.name, PIG.read_bytes(), "application/octet-stream"))])
        assert r.status_code == 201, r.text
        out["pig"] = r.json()["id"]
    return out


def _open(browser, lab, trial_id: int, viewport=None):
    ctx, page = log_in(browser, lab, "clinician")
    if viewport:
        page.set_viewport_size(viewport)
    page.goto(f"{lab.url}/trials/{trial_id}")
    frame = page.frame_locator("iframe#viewer")
    return ctx, page, frame


def _shown_time(frame_locator) -> float:
    """The time the panel shows, read in one evaluation of the view's frame (the panel re-renders
    while playing, so an element found a moment ago may already be replaced)."""
    frame = frame_locator.owner.page.frame(url=re.compile(r"/viewer/\d+/"))
    deadline = time.monotonic() + 30
    while True:
        text = frame.evaluate("(document.body.innerText.match(/t = (\\d+\\.\\d\\d) s/) || [null, null])[1]")
        if text is not None:
            return float(text)
        assert time.monotonic() < deadline, "the 3D panel shows no time"
        time.sleep(0.05)


def _wait_time(frame, value: str, timeout_ms=30_000) -> None:
    from playwright.sync_api import expect

    expect(frame.get_by_text(f"t = {value} s")).to_be_visible(timeout=timeout_ms)


def _canvas_png(frame, min_share=0.005, timeout_s=90) -> bytes:
    canvas = frame.locator("canvas").first
    canvas.wait_for(state="visible", timeout=60_000)
    deadline = time.monotonic() + timeout_s
    png = b""
    while time.monotonic() < deadline:
        png = canvas.screenshot()
        if _drawn_share(png) > min_share:
            return png
        time.sleep(0.5)
    raise AssertionError(f"the 3D canvas stayed blank ({_drawn_share(png):.4f} of its pixels drawn)")


def _rgb(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _drawn_share(png: bytes) -> float:
    flat = _rgb(png).reshape(-1, 3)
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    return float((np.abs(flat - colours[counts.argmax()]).max(axis=1) > 30).mean())


def _share_near(png: bytes, rgb: tuple[int, int, int], tol: int = 40) -> float:
    flat = _rgb(png).reshape(-1, 3)
    return float((np.abs(flat - np.array(rgb)).max(axis=1) <= tol).mean())


def test_two_browsers_on_one_trial_have_their_own_timelines(browser, lab_server, trials):
    from playwright.sync_api import expect

    a_ctx, a_page, a = _open(browser, lab_server, trials["synth"])
    b_ctx, b_page, b = _open(browser, lab_server, trials["synth"])
    try:
        for f in (a, b):
            _wait_time(f, "0.00", 60_000)
        screenshot(a_page, "viewer_two_browsers_a_start")
        box = a.locator(".mantine-NumberInput-input").first
        box.wait_for(state="visible", timeout=60_000)
        box.fill("12.5")
        box.press("Enter")
        _wait_time(a, "12.50")
        time.sleep(1.0)
        assert _shown_time(b) == 0.0, "typing a time in one browser moved the other"
        a.get_by_role("button", name="Play").click()
        expect(a.get_by_role("button", name="Pause")).to_be_visible(timeout=15_000)
        expect(a.get_by_text(re.compile(r"t = (?!12\.50)\d+\.\d\d s"))).to_be_visible(timeout=15_000)
        time.sleep(1.5)
        assert _shown_time(b) == 0.0, "Play in one browser moved the other"
        expect(b.get_by_role("button", name="Play")).to_be_visible()
        expect(b.get_by_role("button", name="Pause")).to_have_count(0)
        # a third visitor while the first is playing: at t = 0, paused
        c_ctx, c_page, c = _open(browser, lab_server, trials["synth"])
        try:
            _wait_time(c, "0.00", 60_000)
            expect(c.get_by_role("button", name="Play")).to_be_visible()
            time.sleep(1.5)
            assert _shown_time(c) == 0.0
            expect(a.get_by_role("button", name="Pause")).to_be_visible()  # the first one still plays
            ta = _shown_time(a)
            time.sleep(0.5)
            assert _shown_time(a) != ta
            screenshot(c_page, "viewer_third_visitor_at_zero")
        finally:
            c_ctx.close()
        # B plays on its own clock, from its own 0
        b.get_by_role("button", name="Play").click()
        expect(b.get_by_role("button", name="Pause")).to_be_visible(timeout=30_000)
        t1 = _shown_time(b)
        time.sleep(1.0)
        assert _shown_time(b) > t1
        assert csp_violations(a_page) == [] and csp_violations(b_page) == []
    finally:
        a_ctx.close()
        b_ctx.close()


def test_playback_at_1x_keeps_real_time(browser, lab_server, trials):
    from playwright.sync_api import expect

    ctx, page, f = _open(browser, lab_server, trials["synth"])
    try:
        _wait_time(f, "0.00", 60_000)
        f.get_by_role("button", name="Play").click()
        expect(f.get_by_role("button", name="Pause")).to_be_visible(timeout=15_000)
        samples = []
        start = time.monotonic()
        while time.monotonic() - start < 6.0:
            shown = _shown_time(f)
            samples.append((time.monotonic(), shown))
            time.sleep(0.1)
        wall = np.array([w for w, _ in samples])
        shown = np.array([s for _, s in samples])
        assert np.all(np.diff(shown) >= 0), "the trial's 20 s did not wrap in 5 s of play"
        keep = shown > 0  # the clock starts when Play reaches the server
        rate = np.polyfit(wall[keep] - wall[keep][0], shown[keep], 1)[0]
        span = (shown[keep][-1] - shown[keep][0]) / (wall[keep][-1] - wall[keep][0])
        print(f"1x playback: {rate:.4f} s of trial per s of wall clock (fit), {span:.4f} end to end, "
              f"{len(samples)} readings over {wall[-1] - wall[0]:.2f} s")
        assert wall[keep][-1] - wall[keep][0] >= 3.0
        assert abs(rate - 1.0) <= 0.05 and abs(span - 1.0) <= 0.05
    finally:
        ctx.close()


def test_a_real_capture_shows_a_stick_figure_in_left_and_right_colours(browser, lab_server, trials):
    from playwright.sync_api import expect

    from frontend.viewer.scene import LEFT, RIGHT

    ctx, page, f = _open(browser, lab_server, trials["pig"])
    try:
        _wait_time(f, "0.00", 60_000)
        expect(f.get_by_text("blue: left leg")).to_be_visible()
        expect(f.get_by_text("orange: right leg")).to_be_visible()
        box = f.locator(".mantine-NumberInput-input").first
        box.fill("1.5")
        box.press("Enter")
        _wait_time(f, "1.50")
        png = b""
        deadline = time.monotonic() + 60
        left = right = 0.0
        while time.monotonic() < deadline:  # the scene fades in; wait for both legs
            png = _canvas_png(f)
            left, right = _share_near(png, LEFT), _share_near(png, RIGHT)
            if left > 0.0003 and right > 0.0003:
                break
            time.sleep(0.5)
        Path(screenshot(page, "viewer_pig_stick_figure")).with_name("viewer_pig_canvas.png").write_bytes(png)
        print(f"stick figure pixels: left (blue) {left:.4f}, right (orange) {right:.4f} of the canvas")
        assert left > 0.0003 and right > 0.0003, (left, right)  # 0 without the figure: no other blue or orange
        # the notice about software WebGL (SwiftShader here) is kept off the scene
        notices = f.get_by_text("Software WebGL rendering detected").all()
        print(f"software-rendering notices in the page: {len(notices)}, visible: {sum(n.is_visible() for n in notices)}")
        assert not any(n.is_visible() for n in notices)
    finally:
        ctx.close()


def test_on_a_phone_the_panel_starts_collapsed_and_opens_on_a_tap(browser, lab_server, trials):
    from playwright.sync_api import expect

    ctx = browser.new_context(viewport={"width": 390, "height": 844}, device_scale_factor=2, is_mobile=True,
                              has_touch=True)
    ctx.add_init_script(CSP_WATCH)
    ctx.set_default_timeout(30_000)
    page = ctx.new_page()
    try:
        page.goto(lab_server.url + "/login")
        page.fill("#email", "clinician@browser.test")
        page.fill("#password", PASSWORDS["clinician"])
        page.click("button[type=submit]")
        page.wait_for_url(lab_server.url + "/")
        page.goto(f"{lab_server.url}/trials/{trials['synth']}")
        iframe = page.locator("iframe#viewer")
        iframe.scroll_into_view_if_needed()
        f = page.frame_locator("iframe#viewer")
        expect(f.locator("html[data-gse-panel=collapsed]")).to_have_count(1, timeout=60_000)
        _canvas_png(f)
        expect(f.get_by_text(TIME)).to_be_hidden()  # the panel's contents are folded away
        frame_box = iframe.bounding_box()
        handle = f.locator('div[style*="height: 3.5em"][style*="cursor: pointer"]').first
        hb = handle.bounding_box()
        assert hb["height"] < 0.15 * frame_box["height"], (hb, frame_box)  # a bar, not a sheet over the scene
        screenshot(page, "viewer_phone_collapsed")
        # a full-page capture of this long page leaves the scroll where the iframe's contents are not
        # clickable: bring the view back on screen as the user would before tapping
        page.evaluate("window.scrollTo(0, 0)")
        iframe.scroll_into_view_if_needed()
        handle.click()
        expect(f.get_by_text(TIME)).to_be_visible(timeout=15_000)
        screenshot(page, "viewer_phone_open")
        assert csp_violations(page) == []
    finally:
        ctx.close()
