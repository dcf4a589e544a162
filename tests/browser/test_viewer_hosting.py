"""The 3D viewer's hosting without a browser: one viser server per opened trial behind the
backend's own port (/viewer/{id}/, HTTP and WebSocket with the viser subprotocol), only for a
logged-in session, stopped when idle and at shutdown; the motion it draws from a trial's streams."""

from __future__ import annotations

import re
import socket
import time

import numpy as np
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect


@pytest.fixture
def capture_id(client, users, sqlite_lab) -> int:
    from gse.io import write_c3d
    from gse.synth import demo_subject, synth_walk

    path = sqlite_lab.data_dir / "H2.c3d"
    write_c3d(synth_walk(demo_subject("H2"), 1.2, 6.0, seed=2), path)
    sid = client.get("/api/v1/subjects?code=H2", headers=users.h("viewer")).json()["items"][0]["id"]
    r = client.post("/api/v1/trials", data={"subject_id": str(sid), "speed_mps": "1.2"},
                    files=[("file", ("H2.c3d", path.read_bytes(), "application/octet-stream"))], headers=users.h("clinician"))
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _log_in(client, role="viewer"):
    token = re.search(r'name="login_csrf" value="([^"]+)"', client.get("/login").text).group(1)
    r = client.post("/login", data={"email": f"{role}@test.lab", "password": f"{role}-password", "next": "/trials",
                                    "login_csrf": token},
                    follow_redirects=False)
    assert r.status_code == 303 and r.headers["location"] == "/trials"
    assert "gse_session" in client.cookies


def test_the_viewer_is_served_through_the_backend_port_to_a_session_only(client, users, capture_id):
    assert client.get(f"/viewer/{capture_id}/").status_code == 401
    with pytest.raises(WebSocketDisconnect):
        with client.websocket_connect(f"/viewer/{capture_id}", subprotocols=["viser-v1.1.1"]) as ws:
            ws.receive_bytes()
    assert client.app.state.viewer_pool.running() == []  # nothing started for an anonymous caller

    _log_in(client)
    page = client.get(f"/viewer/{capture_id}/", headers={"Accept-Encoding": "gzip"})
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    assert '<div id="root">' in page.text  # the viser client, decompressed by the test client as a browser would
    assert client.get("/viewer/999999/").status_code == 404
    pool = client.app.state.viewer_pool
    assert pool.running() == [capture_id]
    with client.websocket_connect(f"/viewer/{capture_id}", subprotocols=["viser-v1.1.1"]) as ws:
        assert ws.accepted_subprotocol == "viser-v1.1.1"
        first = ws.receive_bytes()  # viser's scene and GUI messages (msgpack)
        assert len(first) > 10
        assert pool.peek(capture_id).connections == 1
        pool.idle_s = 0.0
        assert pool.reap() == []  # a connected browser keeps it alive
    entry = pool.peek(capture_id)
    for _ in range(100):  # the proxy notices the closed websocket a moment later
        if entry.connections == 0:
            break
        time.sleep(0.05)
    assert pool.reap() == [capture_id]
    assert pool.running() == []



def test_a_view_server_answers_only_the_proxy(client, users, capture_id):
    """Issue 15: the view servers answered anyone who connected to their loopback ports."""
    import httpx
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    from frontend.viewer.pool import SECRET_HEADER, VIEW_SECRET

    _log_in(client)
    assert client.get(f"/viewer/{capture_id}/").status_code == 200  # through the proxy, with a session
    port = client.app.state.viewer_pool.peek(capture_id).port
    direct = httpx.get(f"http://127.0.0.1:{port}/", timeout=10)
    assert direct.status_code == 403 and "<div id=\"root\">" not in direct.text
    with pytest.raises(InvalidStatus) as refused:
        with connect(f"ws://127.0.0.1:{port}/", subprotocols=["viser-v1.1.1"], open_timeout=10) as ws:
            ws.recv(timeout=5)
    assert refused.value.response.status_code == 403
    with connect(f"ws://127.0.0.1:{port}/", subprotocols=["viser-v1.1.1"], open_timeout=10,
                 additional_headers={SECRET_HEADER: VIEW_SECRET}) as ws:  # what the proxy sends
        assert len(ws.recv(timeout=10)) > 10


def test_the_viewer_page_has_a_strict_csp_with_a_nonce(client, users, capture_id):
    _log_in(client)
    page = client.get(f"/viewer/{capture_id}/", headers={"Accept-Encoding": "gzip"})
    csp = page.headers["content-security-policy"]
    nonce = re.search(r"'nonce-([^']+)'", csp).group(1)
    assert "object-src 'none'" in csp and "base-uri 'none'" in csp and "frame-ancestors 'self'" in csp
    assert "unsafe-inline" not in csp.split("style-src")[0] and "unsafe-eval'" not in csp.replace("wasm-unsafe-eval", "")
    scripts = re.findall(r"<script[^>]*>", page.text)
    assert scripts and all(f'nonce="{nonce}"' in s for s in scripts)
    again = client.get(f"/viewer/{capture_id}/").headers["content-security-policy"]
    assert nonce not in again  # one nonce per response


def test_a_user_may_run_a_bounded_number_of_view_servers(client, users, capture_id, monkeypatch):
    _log_in(client)
    pool = client.app.state.viewer_pool
    monkeypatch.setattr(pool, "max_per_user", 1)
    assert client.get(f"/viewer/{capture_id}/").status_code == 200
    sid = client.get("/api/v1/subjects?code=H2", headers=users.h("viewer")).json()["items"][0]["id"]
    body = client.get(f"/api/v1/trials/{capture_id}/files/H2.c3d", headers=users.h("viewer"))
    if body.status_code != 200:
        pytest.fail(f"cannot read the capture back to upload a second trial: {body.status_code}")
    second = client.post("/api/v1/trials", data={"subject_id": str(sid), "speed_mps": "1.0"}, headers=users.h("clinician"),
                         files=[("file", ("H2b.c3d", body.content, "application/octet-stream"))]).json()["id"]
    r = client.get(f"/viewer/{second}/")
    assert r.status_code == 429 and "3D views open" in r.text
    assert pool.running() == [capture_id]
    assert client.get(f"/viewer/{capture_id}/").status_code == 200  # the one already running stays open

def test_viewers_stop_with_the_app(sqlite_lab, users, capture_id, client):
    from backend.app import create_app

    with TestClient(create_app()) as c:
        _log_in(c)
        assert c.get(f"/viewer/{capture_id}/").status_code == 200
        pool = c.app.state.viewer_pool
        entry = pool.peek(capture_id)
        assert entry is not None and pool.shutdown in c.app.state.shutdown_hooks
    assert pool.running() == []
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", entry.port), timeout=1).close()


def test_a_capture_motion_has_its_pelvis_markers_and_forces(sqlite_lab, capture_id):
    from frontend.viewer import load_motion

    motion, title = load_motion(capture_id)
    assert "H2" in title and "1.2 m/s" in title
    assert motion.robot is None and set(motion.paths) == {"pelvis"}
    assert motion.markers.shape[1] >= 4 and set(motion.forces) == {"left", "right"}
    assert 0.8 < np.nanmean(motion.paths["pelvis"][:, 2]) < 1.2  # pelvis height, m
    grf = motion.forces["left"][1][:, 2]
    assert grf.max() > 500  # a loaded foot, N
    assert motion.time_s[0] == 0 and 5.5 < motion.time_s[-1] <= 6.0


def test_the_robot_and_leg_follow_the_simulated_joints():
    """Leg geometry against the contact model: in stance the sole is on the belt and the COP
    lies between heel and toe."""
    from frontend.viewer.motion import leg_geometry, simulated_motion
    from gse.catalogue import prosthesis
    from gse.sim import simulate
    from gse.synth import demo_subject, synth_walk

    capture = synth_walk(demo_subject("H1"), 1.0, 12.0, seed=3)
    run = simulate(capture, prosthesis("otto-7e7"), 1.0, "position", duration_s=9.5, seed=1, subject_mass_kg=72.5)
    leg = run.metrics["leg"]
    m = simulated_motion(run.recording, column_height_m=leg["column_height_m"],
                         geometry=leg_geometry(prosthesis("otto-7e7"), leg_length_m=leg["leg_length_m"]))
    assert m.robot.shape == (m.n, 8, 3) and m.leg.shape == (m.n, 7, 3)
    assert {"reference", "tracked"} <= set(m.paths)
    cop, force = m.forces["left"]
    stance = force[:, 2] > 100
    assert stance.sum() > 10
    sole_z = m.leg[stance][:, 5:7, 2]
    assert np.abs(sole_z).min() < 0.01 and np.median(sole_z.min(axis=1)) < 0.03  # on the belt, m
    heel_x, toe_x = m.leg[stance, 5, 0], m.leg[stance, 6, 0]
    inside = (cop[stance, 0] > np.minimum(heel_x, toe_x) - 0.03) & (cop[stance, 0] < np.maximum(heel_x, toe_x) + 0.03)
    assert inside.mean() > 0.9
    err = m.paths["reference"] - m.paths["tracked"]
    assert np.sqrt((err ** 2).mean()) < 0.02  # the tracked path follows the reference within centimetres
    labels = [r.label for r in m.readouts]
    assert "prosthetic hip angle" in labels and "tracking error z" in labels
