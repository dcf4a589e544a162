"""One viser server per opened trial: created on demand, cached, stopped when idle and at shutdown.

A viser client cannot tell the server which trial it wants (it sees no URL or cookie), so each
trial gets its own small server on a loopback port; the backend proxies ``/viewer/{trial_id}/``
to it. A server is idle when no browser is connected and nothing touched it for
``settings.viewer_idle_s`` seconds.
"""

from __future__ import annotations

import hmac
import logging
import secrets
import threading
import time
from dataclasses import dataclass, field

import viser

from frontend.viewer.motion import Motion, capture_motion, leg_geometry, simulated_motion
from frontend.viewer.scene import TrialScene, scene_snapshot_html

log = logging.getLogger("gse.viewer")

NEEDED_STREAMS = ("pelvis_position", "pelvis_position_reference", "robot_joint_positions", "robot_joint_reference",
                  "joint_angles", "joint_moments", "grf_left", "grf_right", "cop_left", "cop_right", "markers",
                  "interface_force", "interface_torque")


class TrialNotFound(LookupError):
    pass


class TooManyViewers(RuntimeError):
    pass


# --- the view servers answer only the backend's proxy -----------------------------------------
#
# A viser server has no authentication and listens on a loopback port, where any local process
# could reach it. Every request to one (its page and its WebSocket) must carry this process's
# secret in a header that only the proxy adds, after it has checked the browser's session.

SECRET_HEADER = "X-GSE-View-Secret"
VIEW_SECRET = secrets.token_urlsafe(32)
_guard_installed = False


def _install_secret_guard() -> None:
    """Wrap the ``process_request`` hook viser gives ``websockets.asyncio.server.serve`` so that
    requests without the secret are refused with 403 before viser sees them."""
    global _guard_installed
    if _guard_installed:
        return
    import websockets.asyncio.server as ws_server

    original = ws_server.serve

    def serve(handler, *args, process_request=None, **kwargs):
        if getattr(handler, "__module__", "").startswith("viser."):
            inner = process_request

            def guarded(connection, request):
                given = request.headers.get(SECRET_HEADER, "")
                if not hmac.compare_digest(given, VIEW_SECRET):
                    return connection.respond(403, "only the lab's backend may open this view\n")
                return inner(connection, request) if inner is not None else None

            process_request = guarded
        return original(handler, *args, process_request=process_request, **kwargs)

    ws_server.serve = serve
    import viser.infra._infra as viser_infra  # it calls websockets.asyncio.server.serve by attribute

    assert viser_infra.websockets.asyncio.server is ws_server
    _guard_installed = True


def trial_title(trial) -> str:
    parts = [f"Trial {trial.id}"]
    if trial.subject is not None:
        parts.append(trial.subject.code)
    parts.append(trial.source)
    if trial.prosthesis is not None:
        parts.append(trial.prosthesis.name)
    if trial.speed_mps is not None:
        parts.append(f"{trial.speed_mps:g} m/s")
    if trial.controller:
        parts.append({"ann": "ANN control", "position": "position control"}.get(trial.controller, trial.controller))
    return " · ".join(parts)


def load_motion(trial_id: int) -> tuple[Motion, str]:
    """Read a trial's rows (the session closed at once), then its streams from the store, and turn
    them into a Motion (in a worker thread)."""
    from backend.services.errors import NotFound
    from backend.services.streams import load_recording
    from backend.services.viewer import trial_for_view
    from backend.storage import get_store

    try:
        view = trial_for_view(trial_id)
    except NotFound as exc:
        raise TrialNotFound(exc.detail) from None
    trial = view.trial
    title = trial_title(trial)
    recording = load_recording(get_store(), trial, names=list(NEEDED_STREAMS))
    if trial.source != "simulated" or "robot_joint_positions" not in recording.streams:
        return capture_motion(recording, kind=trial.source), title
    leg = view.result.get("leg") or (trial.meta or {}).get("leg") or {}
    column, length = _leg_sizes(recording, leg)
    knee_free = "knee_flexion_l" in (recording.streams["joint_angles"].channels
                                     if "joint_angles" in recording.streams else [])
    geometry = leg_geometry(view.prosthesis, leg_length_m=length, knee_free=knee_free) if view.prosthesis else None
    return simulated_motion(recording, column_height_m=column, geometry=geometry), title


def _leg_sizes(recording, leg: dict) -> tuple[float, float]:
    """Column height and leg length (m): the run's own when stored (every run stores them), else by the
    core's rule (``gse.sim.sized_leg_length_m``, ``gse.sim.column_height_m``) from the replayed pelvis's
    mean height, its rise at mid-stance taken as 0 (the streams do not carry it), and the default leg
    length where that is no pelvis height."""
    from gse.prosthesis import LEG_ASSUMPTIONS
    from gse.robot import PTSR
    from gse.sim import SIM_ASSUMPTIONS, column_height_m, sized_leg_length_m

    robot = PTSR()
    length = leg.get("leg_length_m")
    column = leg.get("column_height_m")
    if length is None:
        ref = recording.streams.get("pelvis_position_reference") or recording.streams.get("pelvis_position")
        zmean = float(ref.data[:, 2].mean()) if ref is not None else 0.0
        length = sized_leg_length_m(zmean, robot=robot)
        if length is None:
            length = LEG_ASSUMPTIONS["leg_length_m"]["value"]
    if column is None:
        preload = SIM_ASSUMPTIONS.get("preload_m", {}).get("value", 0.0)
        column = column_height_m(robot, length, preload_m=preload)
    return float(column), float(length)


@dataclass
class ViewerEntry:
    trial_id: int
    server: viser.ViserServer
    scene: TrialScene
    port: int
    connections: int = 0
    last_used: float = field(default_factory=time.monotonic)
    started_by: int | None = None

    def touch(self) -> None:
        self.last_used = time.monotonic()


class ViewerPool:
    def __init__(self, idle_s: float, max_per_user: int = 4):
        self.idle_s = float(idle_s)
        self.max_per_user = int(max_per_user)  # view servers one user may have running at once
        self._entries: dict[int, ViewerEntry] = {}
        self._creating: dict[int, threading.Lock] = {}
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._reaper: threading.Thread | None = None  # started with the first server

    # -- lookup / creation (blocking: call from a thread) -----------------------------------

    def get(self, trial_id: int, user_id: int | None = None) -> ViewerEntry:
        with self._lock:
            entry = self._entries.get(trial_id)
            if entry is not None:
                entry.touch()
                return entry
            if user_id is not None and self.max_per_user and \
                    sum(1 for e in self._entries.values() if e.started_by == user_id) >= self.max_per_user:
                raise TooManyViewers(f"you already have {self.max_per_user} 3D views open; close one (they stop "
                                     f"{self.idle_s:g} s after their last viewer leaves) and try again")
            lock = self._creating.setdefault(trial_id, threading.Lock())
        with lock:
            with self._lock:
                entry = self._entries.get(trial_id)
            if entry is not None:
                entry.touch()
                return entry
            if self._stopping.is_set():
                raise RuntimeError("the viewer is shutting down")
            motion, title = load_motion(trial_id)
            _install_secret_guard()
            server = viser.ViserServer(host="127.0.0.1", port=0, label=title, verbose=False)
            scene = TrialScene(server, motion, title)
            entry = ViewerEntry(trial_id, server, scene, server.get_port(), started_by=user_id)
            with self._lock:
                self._entries[trial_id] = entry
                self._creating.pop(trial_id, None)
                if self._reaper is None:
                    self._reaper = threading.Thread(target=self._reap_loop, daemon=True, name="viewer-reaper")
                    self._reaper.start()
            log.info("viewer for trial %s on port %s", trial_id, entry.port)
            return entry

    def peek(self, trial_id: int) -> ViewerEntry | None:
        with self._lock:
            return self._entries.get(trial_id)

    def running(self) -> list[int]:
        with self._lock:
            return sorted(self._entries)

    def connected(self, entry: ViewerEntry, delta: int) -> None:
        with self._lock:
            entry.connections += delta
            entry.touch()

    # -- stopping ---------------------------------------------------------------------------

    def stop(self, trial_id: int) -> None:
        with self._lock:
            entry = self._entries.pop(trial_id, None)
        if entry is not None:
            entry.scene.close()
            try:
                entry.server.stop()
            except Exception:  # a server that failed half-way must not block the others
                log.exception("stopping the viewer of trial %s", trial_id)
            log.info("viewer for trial %s stopped", trial_id)

    def reap(self, now: float | None = None) -> list[int]:
        now = time.monotonic() if now is None else now
        with self._lock:
            idle = [tid for tid, e in self._entries.items() if e.connections <= 0 and now - e.last_used >= self.idle_s]
        for tid in idle:
            self.stop(tid)
        return idle

    def _reap_loop(self) -> None:
        interval = max(0.2, min(30.0, self.idle_s / 4))
        while not self._stopping.wait(interval):
            try:
                self.reap()
            except Exception:
                log.exception("viewer reaper")

    def shutdown(self) -> None:
        self._stopping.set()
        for tid in self.running():
            self.stop(tid)


def snapshot_html(trial_id: int) -> str:
    """A static, self-contained HTML snapshot of a trial's scene (for reports)."""
    motion, title = load_motion(trial_id)
    return scene_snapshot_html(motion, title)
