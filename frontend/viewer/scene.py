"""A trial's 3D scene in a viser server: the stick figure (captures) or the robot and the
prosthetic leg (simulated runs), the pelvic paths, the treadmill belt, GRF arrows, and a timeline
(slider, play/pause, speed) with the current time's values in the panel beside the canvas.

Every browser that connects gets a view of its own (viser's per-client ``client.gui`` and
``client.scene``): its own timeline, play state, speed and path scale, and its own copy of the
moving parts. A new visitor starts at t = 0, paused. Only the floor and the belt are shared.
Playback runs on the wall clock: the time shown is where the clock says it should be (frames are
dropped when updates are slow, never slowed down), so 1× is real time."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np
import viser

from frontend.viewer.motion import GRF_M_PER_N, GRF_MIN_N, Motion

# Colours (RGB) of the Okabe–Ito palette, chosen to stay distinct for the common colour-vision deficiencies.
REFERENCE = (0, 114, 178)  # blue: the reference pelvic path
TRACKED = (230, 159, 0)  # orange: what the robot did
LEFT = (0, 114, 178)  # blue: the left leg of a capture (and its GRF)
RIGHT = (230, 159, 0)  # orange: the right leg of a capture (and its GRF)
PELVIS = (60, 60, 60)  # dark grey: the pelvis of the stick figure
PELVIS_PATH = (204, 121, 167)  # reddish purple: a capture's pelvic path
ROBOT = (90, 90, 100)
COLUMN = (150, 150, 160)
LEG = (204, 121, 167)  # reddish purple: the prosthetic leg
GRF = (0, 158, 115)  # green: a simulated run's GRF
GRF_RIGHT = (86, 180, 233)  # sky blue
MARKERS = (110, 110, 110)
BELT = (70, 72, 78)

SPEEDS = ("0.25×", "0.5×", "1×", "2×")
PATH_FACTORS = (1, 2, 5, 10, 20)
PATH_AUTO_M = 0.4  # the automatic path scale magnifies a path to at most this size (display only)
PATH_LIFT_M = 0.45  # a capture's magnified path is drawn this far above the pelvis, clear of the figure
FRAME_S = 1 / 25  # the playback scheduler's tick: at most 25 scene updates a second per viewer
PANEL_S = 0.1  # while playing, the panel (slider, time, values) is refreshed at most this often

# Kept off the scene and out of report snapshots: viser's notice that WebGL runs in software
# (SwiftShader on machines without a GPU). It says nothing about the trial and covers the scene.
HIDE_SOFTWARE_NOTICE_JS = """(function () {
  function hide() {
    document.querySelectorAll('.mantine-Notification-root').forEach(function (n) {
      if (/Software WebGL rendering/.test(n.textContent || '')) { n.style.display = 'none'; n.setAttribute('aria-hidden', 'true'); }
    });
  }
  new MutationObserver(hide).observe(document.documentElement, {childList: true, subtree: true});
})();"""


# On a narrow screen (viser's mobile layout below Mantine's xs breakpoint, 36em) the control panel is
# a bottom sheet that opens expanded over most of the scene: it starts collapsed there, one tap on
# its handle opens it.
COLLAPSE_ON_NARROW_JS = """(function () {
  if (!window.matchMedia('(max-width: 36em)').matches) return;
  var obs = new MutationObserver(function () {
    var handle = document.querySelector('div[style*="height: 3.5em"][style*="cursor: pointer"]');
    if (handle && (document.body.textContent || '').indexOf('Time (s)') >= 0) {
      obs.disconnect();
      handle.click();
      document.documentElement.setAttribute('data-gse-panel', 'collapsed');
    }
  });
  obs.observe(document.documentElement, {childList: true, subtree: true});
})();"""


def _segments(poly: np.ndarray) -> np.ndarray:
    """(k, 3) polyline → (k-1, 2, 3) segments."""
    return np.stack([poly[:-1], poly[1:]], axis=1).astype(np.float32)


def _arrow(cop: np.ndarray, force: np.ndarray) -> np.ndarray:
    if not np.all(np.isfinite(force)) or np.linalg.norm(force) < GRF_MIN_N:
        return np.zeros((1, 2, 3), dtype=np.float32)
    return np.array([[cop, cop + force * GRF_M_PER_N]], dtype=np.float32)


def _empty_segments() -> np.ndarray:
    return np.zeros((1, 2, 3), dtype=np.float32)


def auto_path_factor(motion: Motion) -> int:
    """The largest of PATH_FACTORS that keeps every pelvic path's largest extent within
    PATH_AUTO_M (1 for a path already that large, e.g. walking overground)."""
    sizes = [float(np.nanmax(np.ptp(p, axis=0))) for p in motion.paths.values() if len(p) > 1]
    size = max(sizes) if sizes else 0.0
    if not np.isfinite(size) or size <= 0:
        return 1
    fitting = [f for f in PATH_FACTORS if size * f <= PATH_AUTO_M]
    return max(fitting) if fitting else 1


def path_scale_label(f: int) -> str:
    return "1× (true size)" if f == 1 else f"{f}×"


def camera_framing(motion: Motion, path_factor: int = 1) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(position, look_at) that frame what is drawn: looking at the middle of its robust bounds from
    the right side and a little ahead and above (walking goes across the picture), from far enough
    for the whole walk and the figure's height to fit viser's 75° view."""
    lo, hi = motion.extent()
    lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    lo[2] = min(lo[2], 0.0)  # the floor is part of the picture
    if path_factor != 1 and motion.figure is not None and "pelvis" in motion.paths:  # the lifted path too
        p = motion.paths["pelvis"]
        hi[2] = max(hi[2], float(np.nanmean(p[:, 2]) + PATH_LIFT_M + np.ptp(p[:, 2]) * path_factor / 2))
    look = (lo + hi) / 2
    size = hi - lo
    distance = max(1.0, 0.6 * float(max(size[0], size[1])), 1.1 * float(size[2])) + 0.6
    direction = np.array([0.3, -1.0, 0.25])
    direction /= np.linalg.norm(direction)
    pos = look + direction * distance
    return tuple(float(x) for x in pos), tuple(float(x) for x in look)


class SceneParts:
    """The parts of the scene that move with time, built on one scene API (the server's for a
    snapshot, one client's for a live view); ``show(k)`` puts them at frame k."""

    def __init__(self, scene: viser.SceneApi, motion: Motion, path_factor: int):
        self.motion = m = motion
        self.path_factor = int(path_factor)
        allp = np.concatenate(list(m.paths.values())) if m.paths else np.zeros((1, 3))
        self._path_centre = np.nanmean(allp, axis=0)
        # a capture's pelvis is covered by the figure's pelvis: magnified, its path is drawn above it
        self._lift = np.array([0.0, 0.0, PATH_LIFT_M]) if m.figure is not None else np.zeros(3)
        colours = {"reference": REFERENCE, "tracked": TRACKED, "pelvis": PELVIS_PATH}
        self._lines, self._cursors = {}, {}
        for name, path in m.paths.items():
            colour = colours.get(name, TRACKED)
            if len(path) > 1:
                self._lines[name] = scene.add_line_segments(f"/paths/{name}", _segments(self._scaled(path)), colour,
                                                            thickness=4.0 if name == "reference" else 3.0,
                                                            thickness_units="screen")
            self._cursors[name] = scene.add_icosphere(f"/paths/{name}_now", radius=0.012 if name != "reference" else 0.009,
                                                      color=colour, position=tuple(self._scaled(path[0])))
        self._robot = self._column = self._joints = self._leg = self._leg_joints = self._markers = None
        if m.robot is not None:
            self._column = scene.add_line_segments("/robot/column", _segments(m.robot[0, :2]), COLUMN,
                                                   thickness=0.09, thickness_units="world")
            self._robot = scene.add_line_segments("/robot/links", _segments(m.robot[0, 1:]), ROBOT,
                                                  thickness=0.05, thickness_units="world")
            self._joints = scene.add_point_cloud("/robot/joints", m.robot[0, 1:].astype(np.float32), (40, 40, 48),
                                                 point_size=0.07, point_shape="circle")
        if m.leg is not None:
            self._leg = scene.add_line_segments("/leg/links", _segments(m.leg[0]), LEG, thickness=0.035,
                                                thickness_units="world")
            self._leg_joints = scene.add_point_cloud("/leg/joints", m.leg[0, [2, 3, 4]].astype(np.float32),
                                                     (120, 40, 90), point_size=0.05, point_shape="circle")
        self._figure, self._figure_joints = {}, {}
        if m.figure is not None:
            for group, colour in (("pelvis", PELVIS), ("left", LEFT), ("right", RIGHT)):
                if m.figure.segments.get(group):
                    self._figure[group] = scene.add_line_segments(f"/figure/{group}", m.figure.lines(group, 0), colour,
                                                                  thickness=0.03 if group != "pelvis" else 0.022,
                                                                  thickness_units="world")
                    if group != "pelvis":
                        self._figure_joints[group] = scene.add_point_cloud(
                            f"/figure/{group}_joints", m.figure.points(group, 0), colour, point_size=0.045,
                            point_shape="circle")
        if m.markers is not None:  # all markers, small: the figure's and the others (arms, head, clusters)
            self._markers = scene.add_point_cloud("/markers", m.markers[0].astype(np.float32),
                                                  MARKERS if m.figure is not None else (213, 94, 0),
                                                  point_size=0.015 if m.figure is not None else 0.02,
                                                  point_shape="circle")
        self._arrows = {}
        for side, (cop, force) in m.forces.items():
            if m.kind == "simulated":
                colour = GRF if side == "left" else GRF_RIGHT
            else:
                colour = LEFT if side == "left" else RIGHT
            self._arrows[side] = scene.add_arrows(f"/grf/{side}", _arrow(cop[0], force[0]), colour,
                                                  shaft_radius=0.008, head_radius=0.02, head_length=0.05)

    def _scaled(self, path: np.ndarray) -> np.ndarray:
        lift = self._lift if self.path_factor != 1 else 0.0
        return self._path_centre + lift + (path - self._path_centre) * self.path_factor

    def set_path_factor(self, factor: int, k: int) -> None:
        self.path_factor = int(factor)
        for name, line in self._lines.items():
            line.points = _segments(self._scaled(self.motion.paths[name]))
        self.show(k)

    def show(self, k: int) -> None:
        m = self.motion
        for name, path in m.paths.items():
            self._cursors[name].position = tuple(float(x) for x in self._scaled(path[k]))
        if self._robot is not None:
            self._column.points = _segments(m.robot[k, :2])
            self._robot.points = _segments(m.robot[k, 1:])
            self._joints.points = m.robot[k, 1:].astype(np.float32)
        if self._leg is not None:
            self._leg.points = _segments(m.leg[k])
            self._leg_joints.points = m.leg[k, [2, 3, 4]].astype(np.float32)
        for group, handle in self._figure.items():
            handle.points = m.figure.lines(group, k)
        for group, handle in self._figure_joints.items():
            handle.points = m.figure.points(group, k)
        if self._markers is not None:
            self._markers.points = m.markers[k].astype(np.float32)
        for side, (cop, force) in m.forces.items():
            self._arrows[side].points = _arrow(cop[k], force[k])


def add_floor(scene: viser.SceneApi, motion: Motion) -> None:
    """The floor grid under what is drawn and, for a walk in place, the treadmill belt under the feet."""
    lo, hi = motion.extent()
    centre = (lo + hi) / 2
    size = float(max(3.0, np.ceil(max(hi[0] - lo[0], hi[1] - lo[1]) + 1.0)))
    scene.add_grid("/floor", width=size, height=size, cell_size=0.25, section_size=1.0,
                   position=(float(centre[0]), float(centre[1]), -0.001))
    feet = motion.feet_xy()
    if motion.treadmill and feet is not None:
        # the belt covers where the feet go, 15 cm beyond them each way (fore-aft and sideways)
        a, b = np.percentile(feet, 1, axis=0) - 0.15, np.percentile(feet, 99, axis=0) + 0.15
        thickness = 0.02
        scene.add_box("/belt", color=BELT, dimensions=(float(b[0] - a[0]), float(b[1] - a[1]), thickness),
                      opacity=0.85, position=(float(a[0] + b[0]) / 2, float(a[1] + b[1]) / 2, -thickness / 2 - 0.002),
                      cast_shadow=False)


def legend_markdown(motion: Motion, path_factor: int) -> str:
    m = motion
    lines = ["**Key**"]
    if m.figure is not None:
        lines += ["- **blue: left leg**", "- **orange: right leg**",
                  "- dark grey: pelvis" + (" (hip centres estimated from the pelvis markers, Bell et al. 1990)"
                                           if m.figure.estimated_hips else ""),
                  "- small grey dots: all markers"]
    elif m.markers is not None:
        lines.append("- red dots: markers (this marker set names no leg landmarks the view knows, so no stick figure)")
    if "reference" in m.paths:
        lines.append("- blue line: reference pelvic path (the healthy capture)")
    if "tracked" in m.paths:
        lines.append("- orange line: pelvic path the robot tracked")
    if "pelvis" in m.paths:
        lines.append("- purple line: pelvic path")
    if m.paths:
        lines.append("- dots on the paths: the pelvis now; *Pelvic path scale* magnifies the paths only"
                     + (f" (shown {path_factor}× to make its shape visible" if path_factor != 1 else "")
                     + (f", {PATH_LIFT_M * 100:.0f} cm above the pelvis)" if path_factor != 1 and m.figure is not None
                        else ")" if path_factor != 1 else ""))
    if m.robot is not None:
        lines.append("- grey: robot (PTSR) on its column")
    if m.leg is not None:
        lines.append("- purple: prosthetic leg")
    if m.treadmill:
        lines.append("- dark slab: treadmill belt")
    if m.forces:
        if m.kind == "simulated":
            sides = " (left; light blue: right)" if "right" in m.forces and "left" in m.forces else ""
            lines.append(f"- green arrow{sides}: ground reaction force at the centre of pressure (1 mm per N)")
        else:
            lines.append("- arrows: ground reaction force at the centre of pressure (1 mm per N), in the side's colour")
    return "\n".join(lines)


@dataclass
class PlaybackClock:
    """Where playback is on the trial's clock: ``anchor_t`` at wall time ``anchor_wall``, moving at
    ``speed`` while playing, wrapping at ``end_s``. ``now`` is ``time.monotonic`` (a test may pass its own)."""

    end_s: float
    playing: bool = False
    speed: float = 1.0
    anchor_t: float = 0.0
    anchor_wall: float = 0.0
    now: callable = field(default=time.monotonic, repr=False)

    def time(self) -> float:
        if not self.playing:
            return self.anchor_t
        t = self.anchor_t + (self.now() - self.anchor_wall) * self.speed
        if self.end_s > 0 and t > self.end_s:
            t = t % self.end_s
            self.anchor_t, self.anchor_wall = t, self.now()
        return t

    def seek(self, t: float) -> None:
        self.anchor_t, self.anchor_wall = float(min(max(t, 0.0), self.end_s)), self.now()

    def play(self) -> None:
        t = self.time()
        if t >= self.end_s:
            t = 0.0
        self.playing = True
        self.seek(t)

    def pause(self) -> None:
        t = self.time()
        self.playing = False
        self.seek(t)

    def set_speed(self, speed: float) -> None:
        self.seek(self.time())
        self.speed = float(speed)


class ClientView:
    """One browser's view: its GUI, its moving parts, its clock."""

    def __init__(self, owner: TrialScene, client: viser.ClientHandle):
        self.owner = owner
        self.client = client
        m = owner.motion
        self.lock = threading.RLock()
        self.clock = PlaybackClock(end_s=float(m.time_s[-1]))
        self.k = -1
        self.closed = False
        self._panel_at = -1.0  # when the panel was last refreshed (monotonic s)
        with client.atomic():
            self.parts = SceneParts(client.scene, m, owner.path_factor)
            self._build_gui()
            self.show_time(0.0)

    def _build_gui(self) -> None:
        m, gui = self.owner.motion, self.client.gui
        gui.add_markdown(f"**{self.owner.title}**")
        duration = float(m.time_s[-1])
        step = float(np.round(np.median(np.diff(m.time_s)), 4)) if m.n > 1 else 0.02
        self.slider = gui.add_slider("Time (s)", min=0.0, max=round(duration, 3), step=step, initial_value=0.0,
                                     hint="Move through the trial; the scene and the values below follow.")
        self.play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY, hint="Play or pause the animation")
        self.speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1×", hint="Playback speed relative to real time")
        self.scale = None
        if m.paths:
            options = tuple(path_scale_label(f) for f in PATH_FACTORS)
            self.scale = gui.add_dropdown("Pelvic path scale", options,
                                          initial_value=path_scale_label(self.owner.path_factor),
                                          hint="Magnify the pelvic paths about their mean to see their shape")
        self.values = gui.add_markdown(self._values_markdown(0))
        self.legend = gui.add_markdown(legend_markdown(m, self.owner.path_factor))

        @self.slider.on_update
        def _(event) -> None:
            if event.client is not None:  # not the scheduler moving it
                self.seek(float(self.slider.value))

        @self.play.on_click
        def _(_event) -> None:
            self.toggle_play()

        @self.speed.on_update
        def _(_event) -> None:
            with self.lock:
                self.clock.set_speed(float(self.speed.value.rstrip("×")))

        if self.scale is not None:
            @self.scale.on_update
            def _(_event) -> None:
                with self.lock:
                    factor = int(self.scale.value.split("×")[0])
                    with self.client.atomic():
                        self.parts.set_path_factor(factor, max(self.k, 0))
                        self.legend.content = legend_markdown(self.owner.motion, factor)

    def seek(self, t: float) -> None:
        with self.lock:
            self.clock.seek(t)
            self.show_time(self.clock.time(), move_slider=False)

    def toggle_play(self) -> None:
        with self.lock:
            if self.clock.playing:
                self.clock.pause()
                self.play.label, self.play.icon = "Play", viser.Icon.PLAYER_PLAY
            else:
                self.clock.play()
                self.play.label, self.play.icon = "Pause", viser.Icon.PLAYER_PAUSE
            self.show_time(self.clock.time())

    def _values_markdown(self, k: int) -> str:
        m = self.owner.motion
        rows = [f"**t = {m.time_s[k]:.2f} s**", "", "| quantity | value |", "|---|---:|"]
        for r in m.readouts:
            v = r.values[k]
            rows.append(f"| {r.label} | {v:.{r.digits}f} {r.unit} |" if np.isfinite(v) else f"| {r.label} | – |")
        return "\n".join(rows)

    def show_time(self, t: float, move_slider: bool = True, panel: bool = True) -> None:
        """Show the frame nearest time t (nothing is sent when it is the frame already shown); the
        panel's slider and values follow unless ``panel`` is False (a playing tick between panel
        refreshes: re-rendering the panel costs the browser more than moving the scene)."""
        m = self.owner.motion
        with self.lock:
            if self.closed:
                return
            k = nearest_frame(m.time_s, t)
            if panel:
                self._panel_at = time.monotonic()
                if move_slider:
                    self.slider.value = round(float(m.time_s[k]), 3)
            if k == self.k and not panel:
                return
            with self.client.atomic():
                if k != self.k:
                    self.parts.show(k)
                if panel:
                    self.values.content = self._values_markdown(k)
            self.k = k

    def tick(self) -> None:
        with self.lock:
            if self.clock.playing and not self.closed:
                self.show_time(self.clock.time(), panel=time.monotonic() - self._panel_at >= PANEL_S)


def nearest_frame(time_s: np.ndarray, t: float) -> int:
    k = int(np.clip(np.searchsorted(time_s, t), 0, len(time_s) - 1))
    if k > 0 and abs(time_s[k - 1] - t) <= abs(time_s[k] - t):
        k -= 1
    return k


class TrialScene:
    """The trial's scene on ``server``. With ``with_gui`` (a live view) every client that connects
    gets a ClientView of its own, ticked by one scheduler thread; without (a report snapshot) the
    moving parts are built once on the server's scene and ``show(t)`` moves them."""

    def __init__(self, server: viser.ViserServer, motion: Motion, title: str, *, with_gui: bool = True):
        self.server = server
        self.motion = motion
        self.title = title
        self.path_factor = auto_path_factor(motion)
        self.framing = camera_framing(motion, self.path_factor)
        self.views: dict[int, ClientView] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.parts: SceneParts | None = None
        sc = server.scene
        sc.set_up_direction("+z")
        add_floor(sc, motion)
        pos, look = self.framing
        server.initial_camera.look_at = look
        server.initial_camera.position = pos
        if with_gui:
            server.gui.configure_theme(control_width="medium", show_logo=False, show_share_button=False,
                                       brand_color=(0, 94, 150))
            server.gui.main_panel.dock_right()
            server.on_client_connect(self._connect)
            server.on_client_disconnect(self._disconnect)
            self._thread = threading.Thread(target=self._run, daemon=True, name="viewer-play")
            self._thread.start()
        else:
            self.parts = SceneParts(sc, motion, self.path_factor)
            self.show(0.0)

    def _connect(self, client: viser.ClientHandle) -> None:
        if self._stop.is_set():
            return
        view = ClientView(self, client)
        with self._lock:
            self.views[client.client_id] = view

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            view = self.views.pop(client.client_id, None)
        if view is not None:
            with view.lock:
                view.closed = True

    def _run(self) -> None:
        while not self._stop.wait(FRAME_S):
            with self._lock:
                views = list(self.views.values())
            for view in views:
                try:
                    view.tick()
                except Exception:  # one browser gone mid-update must not stop the others
                    pass

    def show(self, t: float) -> None:
        """Move the snapshot's parts to time t."""
        if self.parts is not None:
            self.parts.show(nearest_frame(self.motion.time_s, t))

    def close(self) -> None:
        self._stop.set()


def scene_snapshot_html(motion: Motion, title: str, t: float | None = None) -> str:
    """A self-contained HTML document of the scene at time t (default: the middle of the trial),
    without viser's software-rendering notice."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        scene = TrialScene(server, motion, title, with_gui=False)
        scene.show(float(motion.time_s[-1]) / 2 if t is None else t)
        html = server.scene.as_html()
    finally:
        server.stop()
    return with_notice_hidden(html)


def with_notice_hidden(html: str, *, live: bool = False) -> str:
    """``html`` (a viser client page) with the script that hides the software-rendering notice and,
    for a ``live`` view, the one that collapses the control panel on a narrow screen."""
    tag = f"<script>{HIDE_SOFTWARE_NOTICE_JS}</script>"
    if live:
        tag += f"<script>{COLLAPSE_ON_NARROW_JS}</script>"
    at = html.lower().find("</head>")
    return html[:at] + tag + html[at:] if at >= 0 else tag + html
