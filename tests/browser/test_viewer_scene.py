"""The 3D view's scene without a browser: the stick figure joined from a real capture's markers
(left and right in their own colours), a graceful fall-back to points, the treadmill belt, the
path scale, and the playback clock (wall-clock time, frames dropped rather than slowed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.conftest import need

DATA = Path("/work/shared/data")
PIG = DATA / "c3d" / "btk_PiG_Motion3_FF.c3d"  # Plug-in Gait markers, walking overground (BTK's sample)
RAJAGOPAL = DATA / "gait" / "rajagopal_motion_capture_walk.trc"  # OpenSim's example, other marker names


def _read(path: Path):
    from gse.io import read

    need(path.exists(), f"{path} is not here")
    rec = read(path)
    return rec if hasattr(rec, "streams") else rec[0]


def _connected(segments) -> bool:
    """The segments form one connected piece (a figure, not loose sticks)."""
    nodes = {p for seg in segments for p in seg}
    if not nodes:
        return False
    seen, todo = set(), [next(iter(nodes))]
    while todo:
        n = todo.pop()
        if n in seen:
            continue
        seen.add(n)
        todo += [b if a == n else a for a, b in segments if n in (a, b)]
    return seen == nodes


@pytest.mark.parametrize("path", [PIG, RAJAGOPAL], ids=["plug-in-gait-c3d", "opensim-trc"])
def test_a_real_capture_becomes_a_connected_stick_figure_in_two_colours(path):
    import viser

    from frontend.viewer.motion import capture_motion
    from frontend.viewer.scene import LEFT, RIGHT, SceneParts

    m = capture_motion(_read(path))
    fig = m.figure
    assert fig is not None, "no stick figure from a Plug-in Gait / OpenSim marker set"
    for side in ("left", "right"):
        names = {b for _, b in fig.segments[side]} | {a for a, _ in fig.segments[side]}
        assert {(side, "hip"), (side, "knee"), (side, "ankle"), (side, "heel"), (side, "toe")} <= names
        # thigh, shank and foot joined into one leg, and the leg joined to the pelvis
        assert _connected(fig.segments[side])
        assert _connected(fig.segments[side] + fig.segments["pelvis"])
        k = m.n // 2
        thigh = np.linalg.norm(fig.joints[(side, "hip")][k] - fig.joints[(side, "knee")][k])
        shank = np.linalg.norm(fig.joints[(side, "knee")][k] - fig.joints[(side, "ankle")][k])
        assert 0.3 < thigh < 0.55 and 0.3 < shank < 0.55  # adult segment lengths, m
    assert fig.joints[("left", "hip")][:, 1].mean() > fig.joints[("right", "hip")][:, 1].mean()  # y is left
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        parts = SceneParts(server.scene, m, 1)
        left, right = parts._figure["left"], parts._figure["right"]
        assert left.name == "/figure/left" and right.name == "/figure/right"
        assert tuple(np.asarray(left.colors).reshape(-1, 3)[0]) == LEFT
        assert tuple(np.asarray(right.colors).reshape(-1, 3)[0]) == RIGHT
        assert LEFT != RIGHT
        assert left.points.shape == (len(fig.segments["left"]), 2, 3)
        parts.show(m.n - 1)
        assert np.allclose(left.points, fig.lines("left", m.n - 1))
    finally:
        server.stop()


def test_an_unusual_marker_set_falls_back_to_points():
    """A valid file whose markers name no leg landmarks still opens: markers as points, no figure."""
    from frontend.viewer.motion import capture_motion
    from frontend.viewer.scene import legend_markdown, scene_snapshot_html

    m = capture_motion(_read(DATA / "c3d" / "ezc3d_Vicon.c3d"))  # an upper-limb marker set
    assert m.figure is None and m.markers is not None and m.markers.shape[1] > 10
    assert "no stick figure" in legend_markdown(m, 1)
    html = scene_snapshot_html(m, "Vicon sample")
    assert "<html" in html.lower() and len(html) > 100_000


def test_a_treadmill_walk_gets_a_belt_and_a_visible_pelvic_path():
    from gse.synth import demo_subject, synth_walk
    from frontend.viewer.motion import capture_motion
    from frontend.viewer.scene import auto_path_factor, camera_framing

    treadmill = capture_motion(synth_walk(demo_subject("H1"), 1.0, 6.0, seed=3))
    overground = capture_motion(_read(PIG))
    assert treadmill.treadmill and not overground.treadmill
    feet = treadmill.feet_xy()
    assert np.ptp(feet[:, 0]) > 0.5  # the belt spans the stride
    # a treadmill pelvis moves a few centimetres: magnified to be seen; overground it spans metres
    f = auto_path_factor(treadmill)
    size = np.ptp(treadmill.paths["pelvis"], axis=0).max()
    assert f >= 2 and 0.1 < size * f <= 0.4
    assert auto_path_factor(overground) == 1
    pos, look = camera_framing(overground)
    lo, hi = overground.extent()
    assert all(lo[i] - 0.01 <= look[i] <= hi[i] + 0.01 for i in range(2))
    assert np.linalg.norm(np.subtract(pos, look)) > np.linalg.norm(hi - lo) / 2  # far enough to see it all


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


def test_the_playback_clock_runs_on_wall_time_and_drops_frames():
    from frontend.viewer.scene import PlaybackClock, nearest_frame

    now = FakeClock()
    c = PlaybackClock(end_s=10.0, now=now)
    assert c.time() == 0.0 and not c.playing  # a new view: t = 0, paused
    c.play()
    now.t += 3.0
    assert c.time() == pytest.approx(3.0)
    # updates that take 0.3 s each (a slow browser): the clock does not wait for them
    times = []
    for _ in range(10):
        now.t += 0.3
        times.append(c.time())
    assert times[-1] == pytest.approx(6.0)
    c.set_speed(0.5)
    now.t += 2.0
    assert c.time() == pytest.approx(7.0)
    c.pause()
    now.t += 5.0
    assert c.time() == pytest.approx(7.0)
    c.seek(9.5)
    c.set_speed(1.0)
    c.play()
    now.t += 1.0
    assert c.time() == pytest.approx(0.5)  # wraps at the end
    t = np.arange(0, 10.0001, 0.02)
    assert nearest_frame(t, 3.009) == 150 and nearest_frame(t, 3.011) == 151


def test_each_client_gets_its_own_view_and_a_new_one_starts_paused_at_zero():
    """Two websocket clients of one trial server: each has its own ClientView; one playing leaves
    the other at t = 0; a client that goes away is dropped."""
    import time

    import msgspec
    import viser
    from viser._messages import ViewerCameraMessage
    from websockets.sync.client import connect

    from gse.synth import demo_subject, synth_walk
    from frontend.viewer.motion import capture_motion
    from frontend.viewer.scene import TrialScene

    m = capture_motion(synth_walk(demo_subject("H1"), 1.0, 6.0, seed=3))
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    scene = TrialScene(server, m, "test")
    url = f"ws://127.0.0.1:{server.get_port()}/"

    def wait(pred, s=10.0):
        end = time.monotonic() + s
        while time.monotonic() < end:
            if pred():
                return True
            time.sleep(0.05)
        return False

    def hello(ws) -> None:
        """What a browser sends first (viser counts a client as connected on its first camera)."""
        ws.send(msgspec.msgpack.encode(ViewerCameraMessage(
            wxyz=(1.0, 0.0, 0.0, 0.0), position=(3.0, 3.0, 1.0), fov=1.3, near=0.01, far=1000.0, image_height=600,
            image_width=800, look_at=(0.0, 0.0, 0.8), up_direction=(0.0, 0.0, 1.0)).as_serializable_dict()))

    from frontend.viewer.pool import SECRET_HEADER, VIEW_SECRET

    # what the lab's proxy adds (the guard refuses any other caller once the pool has installed it)
    secret = {SECRET_HEADER: VIEW_SECRET}
    try:
        with connect(url, subprotocols=["viser-v1.1.1"], additional_headers=secret) as a:
            hello(a)
            assert wait(lambda: len(scene.views) == 1)
            va = next(iter(scene.views.values()))
            with connect(url, subprotocols=["viser-v1.1.1"], additional_headers=secret) as b:
                hello(b)
                assert wait(lambda: len(scene.views) == 2)
                vb = [v for v in scene.views.values() if v is not va][0]
                assert va.slider is not vb.slider and va.parts is not vb.parts
                va.toggle_play()
                assert wait(lambda: va.clock.time() > 0.5)
                assert wait(lambda: va.k > 10)
                assert vb.clock.time() == 0.0 and not vb.clock.playing and vb.k == 0
                assert vb.slider.value == 0.0 and vb.play.label == "Play" and va.play.label == "Pause"
            assert wait(lambda: len(scene.views) == 1)
            a.recv(timeout=5)
    finally:
        scene.close()
        server.stop()
