"""The studio: a viser server with one Session per browser client.

``Studio(host, port)`` starts it; each client gets its own Session and Compute,
GUI (``client.gui``) and scene (``client.scene``), so two browser tabs never see
each other's changes. Long work (synthesis, simulation, set-point run) runs as
jobs of the client's Compute with a progress bar and Cancel; results arrive in
the panels, the plot panel and the scene, and as notifications.

The studio starts a dask LocalCluster of worker processes or joins a running
scheduler (``scheduler``, ``tsstudio serve --scheduler ADDRESS``); every
client's synthesis jobs and sweeps run there, so several clients share both
cores and the server's threads stay free for the GUI. The LocalCluster has two
lanes (``compute.Lanes``) of ``workers`` processes each (2 by default): a
single design is solved and proven on the proof lane at once (its DA and its
proof's verdict show within a fraction of a second, whatever else runs), then
its sampled checks and the scene's paths run on the checks lane, one job per
worker process, first come first served (``FairGate``); on a running
scheduler's cluster each job is one task through the gate. ``workers=0`` (or a
cluster that does not start) keeps the jobs in threads. The proof lane runs at
niceness ``worker_nice`` (``compute.WORKER_NICE``), the checks lane
``compute.CHECKS_NICE`` nicer: the server's threads, which answer the GUI, come
first on a full machine, then the proofs. A single design whose spec equals
one in flight in another client joins that job (``jobs.Shared``): a class
pressing Run on the same preset computes it once.
``StudioUI`` is the panels' ``StudioContext`` (``tsstudio.panels.context``).
"""

from __future__ import annotations

import logging
import threading

import numpy as np
import viser

from tsstudio.compute import (
    CHECKS_NICE,
    WORKER_NICE,
    Compute,
    Lanes,
    columns,
    level_rows,
    warm_worker,
)
from tsstudio.jobs import FairGate, Shared
from tsstudio.panels import (
    acc,
    ballbot,
    governor,
    limits,
    plant,
    plots,
    project,
    rules,
    simulate,
    sweep,
    switching,
    synthesis,
    tracking,
    trajectory,
    view,
)
from tsstudio.panels.playback import slider_end
from tsstudio.panels.progress import JobView
from tsstudio.presets import get_preset
from tsstudio.scene.ballbot import OFFSET as BALLBOT_OFFSET
from tsstudio.scene.ballbot import BallbotView, camera_targets
from tsstudio.scene.cars import OFFSET as CARS_OFFSET
from tsstudio.scene.cars import CarsView
from tsstudio.scene.da import DAScene
from tsstudio.scene.nested import NestedScene
from tsstudio.scene.plant import OFFSET, PendulumView
from tsstudio.session import Session
from tsstudio.sim.trace import Trace
from tsstudio.storage.store import Store
from tsstudio.synthesis.design import DesignSpec

__all__ = ["JOBS", "TABS", "Player", "Studio", "StudioUI"]

log = logging.getLogger(__name__)

TABS = (
    ("Model", viser.Icon.CUBE),
    ("Design", viser.Icon.MATH_FUNCTION),
    ("Run", viser.Icon.PLAYER_PLAY),
    ("View", viser.Icon.EYE),
    ("Project", viser.Icon.FOLDER),
)
"""Tabs of the main control panel, in workflow order."""

JOBS = {
    "synthesis": "Synthesis",
    "simulation": "Simulation",
    "set-point run": "Set-point run",
    "export": "Export",
    "sweep": "Sweep",
}
"""The jobs a client runs (one at a time), and their titles in notifications."""

CONTROLS_WIDTH = 380
"""Width of the main control panel, docked left, px."""


class Player:
    """Plays a trace at 30 frames per second (times ``speed``), looping."""

    fps = 30

    def __init__(self, ui: StudioUI) -> None:
        self.ui = ui
        self.trace: Trace | None = None
        self.t = 0.0
        self.speed = 1.0
        self._playing = False
        self.frame = 0
        self._stop = threading.Event()
        self._tick = threading.Lock()
        """Held by the player's thread while it shows one frame."""
        self._thread = threading.Thread(
            target=self._run, daemon=True, name="tsstudio-player"
        )
        self._thread.start()

    @property
    def playing(self) -> bool:
        return self._playing

    @playing.setter
    def playing(self, value: bool) -> None:
        """Play or pause; a pause returns after the frame in flight (if any) is
        shown, so no frame of the player follows it (waits at most 0.2 s)."""
        self._playing = bool(value)
        waits = not value and threading.current_thread() is not self._thread
        if waits and self._tick.acquire(timeout=0.2):
            self._tick.release()

    def load(self, trace: Trace) -> None:
        """Play ``trace`` from its start."""
        self.trace = trace
        self.seek(0.0)

    def toggle(self) -> None:
        """Play or pause (nothing to play without a trace)."""
        self.playing = not self.playing and self.trace is not None

    def seek(self, t: float) -> None:
        """Show the frame at time ``t`` (s), clipped to the trace."""
        if self.trace is None:
            return
        tr = self.trace
        self.t = float(np.clip(t, tr.t[0], tr.t[-1]))
        self.frame = int(np.searchsorted(tr.t, self.t - 1e-12))
        self.ui.show_frame(self.frame)

    def _run(self) -> None:
        period = 1.0 / self.fps
        while not self._stop.wait(period):
            with self._tick:
                if not self._playing or self.trace is None:
                    continue
                t = self.t + self.speed * period
                if t > self.trace.t[-1]:
                    t = 0.0  # loop (teacher's demo)
                try:
                    self.seek(t)
                except Exception:  # a lost frame (a closing client) must not stop it
                    log.debug("player frame skipped", exc_info=True)

    def stop(self) -> None:
        """Stop the player's thread."""
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)


class StudioUI:
    """GUI and scene of one client, bound to its Session (a StudioContext).

    The main control panel holds one tab per workflow step (Model, Design,
    Run, View, Project); the time plots have a panel of their own, docked on
    the right. Rebuilds (after a project change) replace the tabs' contents and
    keep the tabs, the plots and the state of running jobs.
    """

    def __init__(
        self,
        client: viser.ClientHandle,
        session: Session,
        cluster: object | None = None,
        gate: FairGate | None = None,
        build: bool = True,
        lanes: Lanes | None = None,
        shared: Shared | None = None,
    ) -> None:
        self.client = client
        self.session = session
        self.compute = Compute(
            session, cluster=cluster, gate=gate, lanes=lanes, shared=shared
        )
        self.gui_lock = threading.RLock()
        self.da = DAScene(client.scene)
        self.nested = NestedScene(client.scene, self.da)
        """The levels of a nested / switched design (over the DA view)."""
        self.pendulum: PendulumView | None = None
        self.cars: CarsView | None = None
        """The car-distance scene of an ACC preset."""
        self.ballbot: BallbotView | None = None
        """The Ballbot scene of a Ballbot preset (``tsstudio.panels.ballbot``)."""
        self.ballbot_da: viser.GuiDropdownHandle | None = None
        """The View tab's choice of the unit whose DA is drawn (Ballbot)."""
        self.ballbot_follow: viser.GuiCheckboxHandle | None = None
        """The View tab's "camera follows the robot" (Ballbot)."""
        self.ballbot_units: ballbot.UnitsHandles | None = None
        """The Design tab of a Ballbot scene (yaw models, Design units)."""
        self.trajectory_view: object | None = None
        """The scene of a trajectory preset (``tsstudio.panels.trajectory``)."""
        self.tracking_view: object | None = None
        """The scene of a tracking preset (``tsstudio.panels.tracking``)."""
        self._axes_kept = self.da.options.axes
        self.active: np.ndarray | None = None
        """(K,) the active level per frame of the played trace (switched runs)."""
        self.cols: np.ndarray | None = None
        """The played trace's columns of the design's states (None: the same)."""
        self.levels: switching.SwitchingHandles | None = None
        self.rules: rules.RulesHandles | None = None
        self.player = Player(self)
        self.solved_after: float | None = None
        """Seconds from Run to the DA mesh in the scene (last synthesis)."""
        self.delete_modal: tuple | None = None
        self.project_message = ""
        """Shown in the Project panel's status after its rebuild."""
        self._views = {
            name: JobView(title, self.gui_lock, self.notify)
            for name, title in JOBS.items()
        }
        gui = client.gui
        session.on_autosave_error = self._autosave_failed
        self.tabs = gui.add_tab_group()
        self.tab = {label: self.tabs.add_tab(label, icon) for label, icon in TABS}
        self._holders: dict[str, viser.GuiFolderHandle] = {}
        self.plot_panel = plots.build(gui)
        if build:  # else the caller builds (after registering the UI)
            self.build()

    @property
    def plots(self) -> dict[str, viser.GuiUplotHandle]:
        """The time plots shown (keyed "states", "input", "rate", "level", "c")."""
        return self.plot_panel.plots

    # -- building ----------------------------------------------------------------
    def build(self) -> None:
        """(Re)build every panel from the session."""
        with self.gui_lock:  # the player and jobs must not touch handles meanwhile
            self._build()

    def _build(self) -> None:
        gui = self.client.gui
        for holder in self._holders.values():
            holder.remove()
        self._holders = {}
        # the removed panels' widgets: no job view may draw into them (the new
        # panels bind their own; a view with none only keeps its state)
        for v in self._views.values():
            v.controls = None
        self.da.units = self.session.plant_info().state_units
        for label, _ in TABS:
            with self.tab[label]:
                holder = gui.add_folder(None)
            self._holders[label] = holder
            with holder:
                if self.session.trajectory is not None:
                    self._build_trajectory(label)
                elif self.session.tracking is not None:
                    self._build_tracking(label)
                elif self.session.ballbot is not None:
                    self._build_ballbot(label)
                elif self.session.acc is not None:
                    self._build_acc(label)
                elif label == "Model":
                    self.plant = plant.build(gui, self)
                    self.limits = limits.build(gui, self)
                elif label == "Design":
                    self.synthesis = synthesis.build(gui, self)
                    self.rules = rules.build(gui, self)
                    self.sweep = sweep.build(gui, self)
                elif label == "Run":
                    self.sim = simulate.build(gui, self)
                    self.levels = (
                        switching.build(gui, self)
                        if self.session.structured is not None
                        else None
                    )
                    self.governor = governor.build(gui, self)
                elif label == "View":
                    self.view = view.build(gui, self)
                else:
                    self.project = project.build(gui, self)
        bb = self.session.ballbot is not None
        traj = self.session.trajectory is not None
        trk = self.session.tracking is not None
        pendulum = (
            self.session.spec.plant == "pendulum"
            and self.session.acc is None
            and not bb
            and not traj
            and not trk
        )
        if pendulum and self.pendulum is None:
            self.pendulum = PendulumView(self.client.scene)
        elif not pendulum and self.pendulum is not None:
            self.pendulum.frame.remove()  # its meshes are under its frame
            self.pendulum = None
        acc = self.session.spec.plant == "acc" or self.session.preset.startswith("acc/")
        if acc and self.cars is None:
            self.cars = CarsView(self.client.scene)
        elif not acc and self.cars is not None:
            self.cars.remove()
            self.cars = None
        if bb and self.ballbot is None:
            self.ballbot = BallbotView(self.client.scene, self._floor_clicked)
            self._axes_kept = self.da.options.axes  # the units' DAs choose theirs
        elif not bb and self.ballbot is not None:
            self.ballbot.remove()
            self.ballbot = None
            self.da.options.axes = self._axes_kept
        if bb:
            ballbot.refresh_points(self, self.sim)
        trajectory.sync_scene(self)
        tracking.sync_scene(self)
        for (label, _, _), hint in zip(plots.TABS, self.plot_panel.hints, strict=True):
            hint.content = (
                tracking.PLOT_HINT
                if trk and label != "Switching"
                else trajectory.PLOT_HINT
                if traj
                else ballbot.PLOT_HINT
                if bb
                else plots.SWITCH_HINT
                if label == "Switching"
                else plots.HINT
            )
        self.refresh_scene()
        if trk:
            tracking.prepare(self)
        if self.client.camera is not None and not traj and not trk:
            self.camera(
                "Ballbot" if bb else "Cars" if self.session.acc is not None else "Both"
            )

    def _build_ballbot(self, label: str) -> None:
        """The tabs of a Ballbot scene (Sec. 7.2): its units, set points and run."""
        gui = self.client.gui
        if label == "Model":
            self.plant = plant.build(gui, self)
            scene = get_preset(self.session.preset).spec
            self.plant.info.content = ballbot.describe(
                self.session.ballbot or "ts",
                getattr(scene, "title", ""),
                getattr(scene, "note", ""),
            )
        elif label == "Design":
            self.rules = None
            self.ballbot_units = ballbot.build_design(gui, self)
        elif label == "Run":
            self.sim = ballbot.build(gui, self)
            self.levels = None
        elif label == "View":
            self.ballbot_da = ballbot.build_view(gui, self)
            self.ballbot_da.on_update(lambda _: self.refresh_scene())
            self.ballbot_follow = gui.add_checkbox(
                "camera follows the robot",
                initial_value=True,
                hint="the Ballbot camera moves with the robot during playback",
            )
        else:
            self.project = project.build(gui, self)

    def _build_trajectory(self, label: str) -> None:
        """The tabs of a trajectory scene (Ch. 8): its waypoints, plan and player."""
        gui = self.client.gui
        if label == "Model":
            self.plant = plant.build(gui, self)
            self.plant.info.content = trajectory.describe(self.session.trajectory)
        elif label == "Design":
            self.rules = None
            gui.add_markdown(
                "A trajectory has nothing to design: its waypoints, constraints "
                "and Generate are in the Run tab."
            )
        elif label == "Run":
            self.sim = trajectory.build(gui, self)
            self.levels = None
        elif label == "View":
            trajectory.build_view(gui, self)
        else:
            self.project = project.build(gui, self)

    def _build_tracking(self, label: str) -> None:
        """The tabs of a tracking scene (Ch. 10-12): its summary, run and player."""
        gui = self.client.gui
        if label == "Model":
            self.plant = plant.build(gui, self)
            self.plant.info.content = tracking.describe(self.session.tracking)
        elif label == "Design":
            self.rules = None
            gui.add_markdown(
                "A tracking case is prepared by the engine (the error gain, its "
                "DA with a verdict, the LISA level): its summary, allocation, "
                "GINA, e0 and Run are in the Run tab."
            )
        elif label == "Run":
            self.sim = tracking.build(gui, self)
            self.levels = None
        elif label == "View":
            tracking.build_view(gui, self)
        else:
            self.project = project.build(gui, self)

    def _floor_clicked(self, x: float, y: float) -> None:
        """A click on the Ballbot's floor at (x, y) m (the Run panel's set points)."""
        if self.session.ballbot is not None:
            ballbot.floor_clicked(self, self.sim, x, y)

    def show_ballbot(self, run: ballbot.BallbotRun) -> None:
        """Show a Ballbot run: its path, plots, the DA of the chosen unit; play."""
        with self.gui_lock:
            tr = run.trace
            self.sim.shown["run"] = run
            if self.ballbot is not None:
                self.ballbot.load(tr.x, step=max(1, len(tr.t) // 600))
            ballbot.show_plots(self.client.gui, self.plot_panel, tr)
            self.sim.time.max = slider_end(tr.t[-1])
            self.sim.time.disabled = False
            self.sim.play.disabled = False
            self.refresh_scene()
            self.player.load(tr)
            self.player.playing = True
            if self.client.camera is not None:
                self.camera("Ballbot")  # on the robot at its start

    def _build_acc(self, label: str) -> None:
        """The tabs of an ACC scene (Sec. 7.3): no limits, design or governor."""
        gui = self.client.gui
        if label == "Model":
            self.plant = plant.build(gui, self)
        elif label == "Design":
            self.rules = rules.build(gui, self)
            if self.rules is None:
                gui.add_markdown(
                    "The hybrid automaton has nothing to design: its switches are "
                    "its guards (Model tab). acc/rfs smooths it by a switched RFS."
                )
        elif label == "Run":
            self.sim = acc.build(gui, self)
            self.levels = None
        elif label == "View":
            gui.add_markdown("The car scene: camera presets below.")
            cams = gui.add_button_group("Camera", options=("Cars", "Both"))
            cams.on_click(lambda _: self.camera(cams.value))
        else:
            self.project = project.build(gui, self)

    def job_view(self, name: str) -> JobView:
        """The GUI state of job ``name`` (see ``JOBS``)."""
        return self._views[name]

    def send_file(self, name: str, data: bytes) -> None:
        """A download for this client (browser) or, headless, a record."""
        send = getattr(self.client, "send_file_download", None)
        if send is not None:
            send(name, data, save_immediately=True)

    def notify(self, title: str, body: str, color: str = "blue") -> None:
        """A notification in this client's browser (closes after 8 s)."""
        self.client.add_notification(title, body, color=color, auto_close_seconds=8.0)

    def _autosave_failed(self, err: Exception) -> None:
        """A failed autosave (on the autosaver's thread): a red notification."""
        why = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        name = self.session.name or "project"
        self.client.add_notification(
            "Autosave failed",
            f"project {name!r} was not saved: {why} ({type(err).__name__}); "
            "your changes are kept here, save again when the store is writable",
            color="red",
            auto_close_seconds=None,
        )

    # -- engine calls ------------------------------------------------------------
    def choose(self, preset: str) -> None:
        """Load a preset: the running job is cancelled, results and plots go."""
        self.compute.jobs.cancel()
        was_ballbot = self.session.ballbot is not None
        self.session.choose(preset)
        if was_ballbot or self.session.ballbot is not None:
            ballbot.clear_results(self)  # no Ballbot text on another scene
        self.player.playing = False
        self.player.trace = None
        self.active = None
        self.nested.clear()
        self.da.clear()
        self.plot_panel.clear()
        self.build()

    def settings_changed(self) -> None:
        """The spec changed: results are marked stale, texts and scene refreshed."""
        s = self.session
        if s.design is not None:
            self.job_view("synthesis").set_result(
                synthesis.result_text(self, s.design, stale=s.stale)
            )
        self.plant.info.content = plant.describe(self)
        if self.session.acc is not None:
            return
        self.refresh_scene()

    def run_synthesis(self) -> None:
        """Start the synthesis of the session's spec (as the Run button does)."""
        synthesis.start(self)

    # -- scene ---------------------------------------------------------------------
    def refresh_scene(self) -> None:
        """Redraw the DA view from the session's design (or clear it)."""
        s = self.session
        if s.trajectory is not None or s.tracking is not None:
            self.nested.clear()
            self.da.clear()
            return
        if s.ballbot is not None:
            self._ballbot_da()
            return
        if s.acc is not None:
            self.nested.clear()
            self.da.clear()
            return
        rows = level_rows(s.switched)
        if self.levels is not None:
            self.levels.table.content = switching.describe_levels(
                rows, s.switched, s.stale
            )
        if s.design is None:
            self.nested.clear()
            self.da.clear()
            return
        self.da.draw(s.design, s.paths, stale=s.stale)
        self.nested.draw(rows)

    def _ballbot_da(self, unit: str | None = None) -> None:
        """The DA of the unit chosen in the View tab (of the run shown), or none;
        ``unit`` the one to draw under the choice "active unit" (the PCU before
        the played sample's unit is known)."""
        self.nested.clear()
        h = getattr(self, "sim", None)
        if not isinstance(h, ballbot.BallbotHandles):
            self.da.clear()
            return
        run = h.shown.get("run")
        if unit is None:
            unit = self.ballbot_da.value if self.ballbot_da is not None else "PCU"
        if unit == ballbot.ACTIVE:
            unit = "PCU"
        h.shown["da_unit"] = unit
        if run is None or unit == "off":
            self.da.clear()
            h.shown.pop("da", None)
            return
        d = run.design.pcu if unit == "PCU" else run.design.vcu
        cols, axes = ballbot.da_columns(d, unit)
        from tsstudio.plants.ballbot import STATE_UNITS

        self.da.units = tuple(STATE_UNITS[c] for c in cols)
        self.da.options.axes = axes
        self.da.draw(d, None)
        h.shown["da"] = (d, cols)

    def camera(self, which: str) -> None:
        """Move the camera to a preset view: "DA", "Plant" or "Both"."""
        cam = self.client.camera
        targets = {
            "DA": ((3.0, -3.0, 2.0), (0, 0, 0)),
            "Plant": ((0.0, OFFSET[1] - 2.5, 0.8), OFFSET),
            "Both": ((5.0, -4.0, 4.0), (0.0, OFFSET[1] / 2, 0.0)),
            "Cars": (
                (CARS_OFFSET[0] + 2.5, CARS_OFFSET[1] - 3.5, 1.2),
                (CARS_OFFSET[0] + 2.5, CARS_OFFSET[1], CARS_OFFSET[2]),
            ),
        }
        if which in ("Ballbot", "Top", "DA") and self.session.ballbot is not None:
            pts = [(p.x, p.y) for p in self.session.ballbot_points]
            robot = None
            if self.ballbot is not None:  # the ball's floor point (its frame's)
                robot = tuple(float(v) for v in self.ballbot.ball.position[:2])
            targets.update(camera_targets(pts, robot))
        pos, look = targets[which]
        cam.position = pos
        cam.look_at = look

    def show_trace(self, trace: Trace) -> None:
        """Plot a trace, move the set points, and play it."""
        with self.gui_lock:
            d = self.session.design
            self.cols = None
            if d is not None and trace.x.shape[1] != d.P.shape[0]:
                self.cols = columns(tuple(trace.state_names), tuple(d.state_names))
            c = self.cols if self.cols is not None else slice(None)
            if trace.x_t is not None:
                self.da.set_points(trace.x_t[0][c], trace.x_t[-1][c])
            else:
                self.da.move_to(np.zeros(trace.x[0][c].shape[0]))
            sim = self.sim
            sim.time.max = slider_end(trace.t[-1])
            sim.time.disabled = False
            sim.play.disabled = False
            data = self.compute.plot_data(trace)
            plots.show(self.client.gui, self.plot_panel, data)
            shown = data.active_level if data.active_level is not None else data.mode
            self.active = None if shown is None else shown.astype(int)
            if self.levels is not None:
                s = self.session
                own = trace is s.trace
                checks = s.trace_checks if own else None
                ramps = s.trace_ramps if own else ()
                self.levels.checks.content = switching.checks_text(checks, trace, ramps)
            if self.cars is not None and len(trace.t):
                self.cars.fit(float(np.max(trace.x[:, 0])))
            self.player.load(trace)
            self.player.playing = True

    def show_frame(self, k: int) -> None:
        """Show frame ``k`` of the played trace (plant, state marker, set point)."""
        with self.gui_lock:
            self._show_frame(k)

    def _show_frame(self, k: int) -> None:
        tr = self.player.trace
        if tr is None:
            return
        if self.session.trajectory is not None:
            trajectory.show_frame(self, k)
            return
        if self.session.tracking is not None:
            tracking.show_frame(self, k)
            return
        if self.session.ballbot is not None:
            self._show_ballbot_frame(k)
            return
        x = tr.x[k] if self.cols is None else tr.x[k, self.cols]
        if self.pendulum is not None:
            self.pendulum.show(x)
        self.da.show_state(x)
        active = self.active
        if active is not None and k < len(active):
            a = int(active[k])
            if self.levels is not None and a != self.nested.active:  # on a change
                self.levels.active.content = switching.active_text(
                    self.nested.levels, a
                )
            self.nested.highlight(a)
        if self.cars is not None:
            names = tr.mode_names
            m = int(tr.mode[k]) if tr.mode is not None else -1
            self.cars.show(float(tr.x[k, 0]), names[m] if 0 <= m < len(names) else "")
        if tr.x_t is not None:
            x_t = tr.x_t[k] if self.cols is None else tr.x_t[k, self.cols]
            self.da.move_to(x_t)
            self.nested.move_to(x_t)
        self.sim.clock.content = f"frame {k}, t = {tr.t[k]:.3f} s"
        if self.player.playing:
            self.sim.time.value = float(tr.t[k])

    def _show_ballbot_frame(self, k: int) -> None:
        """Frame ``k`` of a Ballbot run: the robot, x_t*, read-outs, DA marker."""
        tr = self.player.trace
        h = self.sim
        if self.ballbot is not None:
            self.ballbot.show(k, tr.x_t[k])
            follow = self.ballbot_follow
            if follow is not None and follow.value and self.client.camera is not None:
                self._follow_robot()
        h.readout.content = ballbot.readout_text(tr, k)
        if self.ballbot_da is not None and self.ballbot_da.value == ballbot.ACTIVE:
            want = "PCU" if int(tr.unit[k]) == 2 else "VCU"  # UNITS: VCU, braking, PCU
            if h.shown.get("da_unit") != want:
                self._ballbot_da(want)
        da = h.shown.get("da")
        if da is not None:
            d, cols = da
            self.da.show_state(tr.x[k, cols] - tr.x_t[k, cols])
        h.clock.content = f"frame {k}, t = {tr.t[k]:.3f} s"
        if self.player.playing:
            h.time.value = float(tr.t[k])

    def _follow_robot(self) -> None:
        """Move the camera with the robot (its offset to the look-at point kept,
        so the user's orbit and zoom stay); only when it moved 5 cm or more."""
        cam = self.client.camera
        bx, by = (float(v) for v in self.ballbot.ball.position[:2])
        look = np.array(
            [bx + BALLBOT_OFFSET[0], by + BALLBOT_OFFSET[1], BALLBOT_OFFSET[2] + 0.4]
        )
        now = np.asarray(cam.look_at, dtype=float)
        if np.linalg.norm(look[:2] - now[:2]) < 0.05:
            return
        off = np.asarray(cam.position, dtype=float) - now
        cam.position = tuple(float(v) for v in look + off)
        cam.look_at = tuple(float(v) for v in look)

    def close(self) -> None:
        """Stop the player and the jobs, write a pending autosave."""
        self.player.stop()
        self.compute.close()
        self.session.close()


class Studio:
    """The viser server of TS Studio."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8080,
        preset: str = "pendulum/exp-1",
        spec: DesignSpec | None = None,
        store: Store | None = None,
        scheduler: str | None = None,
        workers: int = 2,
        worker_nice: int = WORKER_NICE,
        lanes: bool = True,
    ) -> None:
        self.preset = preset
        self.spec = spec
        self.store = store
        self.warmed = threading.Event()
        """Set once the workers have solved a preset's LMIs (or at once: none)."""
        self.cluster, self.gate, self.lanes = self._start_cluster(
            scheduler, workers, worker_nice, lanes
        )
        """The dask client, its gate and the local cluster's proof and checks
        lanes (``lanes`` None: a running scheduler's cluster, or threads)."""
        if self.cluster is None:
            self.warmed.set()
        self.shared = Shared()
        """Identical single designs in flight over the sessions: computed once."""
        try:
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        except BaseException:  # e.g. the port is taken: the workers go too
            if self.cluster is not None:
                from tsstudio import cluster

                cluster.close(self.cluster)
            raise
        self.server.gui.configure_theme(
            show_share_button=False, control_width="large", dark_mode=False
        )
        main = self.server.gui.main_panel
        main.dock_left()
        main.set_width(CONTROLS_WIDTH)
        self.server.scene.set_up_direction("+z")
        self._lock = threading.Lock()
        self.uis: dict[int, StudioUI] = {}
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    def _start_cluster(
        self, scheduler: str | None, workers: int, nice: int, two_lanes: bool = True
    ) -> tuple[object | None, FairGate | None, Lanes | None]:
        """The dask client of the jobs, its gate and its lanes, or
        (None, None, None): threads.

        A ``scheduler`` that cannot be reached is an error (the user asked for
        it); a LocalCluster that does not start leaves the jobs in threads.
        """
        from tsstudio import cluster

        if scheduler is None and workers <= 0:
            return None, None, None
        # a local cluster: ``workers`` for the checks, as many for the proofs
        n = max(1, int(workers))
        two_lanes = two_lanes and scheduler is None
        try:
            size = 2 * n if two_lanes else n
            client = cluster.connect(scheduler, n_workers=size)
        except cluster.ClusterError:
            if scheduler is not None:
                raise
            log.warning("no local dask cluster: the jobs run in threads", exc_info=True)
            return None, None, None
        lanes = None
        if two_lanes:
            try:
                client.wait_for_workers(2 * n, timeout=120)  # type: ignore[attr-defined]
                info = client.scheduler_info(n_workers=-1)["workers"]  # type: ignore[attr-defined]
                lanes = Lanes.split([w["name"] for w in info.values()], n)
            except Exception:  # noqa: BLE001 - no lanes: one task per job, anywhere
                log.warning("the workers did not start in two lanes", exc_info=True)
        threading.Thread(
            target=_warm_workers,
            args=(client, self.warmed, nice if scheduler is None else 0, lanes),
            daemon=True,
            name="tsstudio-warm",
        ).start()
        # one job per checks worker (without lanes: per worker of a running
        # scheduler's cluster, or per ``workers`` of a local one)
        if lanes is not None:
            slots = len(lanes.checks)
        elif scheduler is None:
            slots = n
        else:
            slots = cluster.worker_count(client)
        return client, FairGate(slots), lanes

    @property
    def port(self) -> int:
        """The port the server listens on (viser may move to a free one)."""
        return self.server.get_port()

    def _connect(self, client: viser.ClientHandle) -> None:
        ui = StudioUI(
            client,
            Session(self.preset, self.spec, self.store),
            cluster=self.cluster,
            gate=self.gate,
            build=False,
            lanes=self.lanes,
            shared=self.shared,
        )
        with self._lock:  # registered before its panels appear in the browser
            self.uis[client.client_id] = ui
        ui.build()

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            ui = self.uis.pop(client.client_id, None)
        if ui is not None:
            ui.close()

    def stop(self) -> None:
        with self._lock:
            uis = list(self.uis.values())
            self.uis.clear()
        for ui in uis:
            ui.close()
        self.server.stop()
        if self.cluster is not None:
            from tsstudio import cluster

            cluster.close(self.cluster)
            self.cluster = None


def _warm_workers(
    client: object,
    done: threading.Event,
    nice: int,
    lanes: Lanes | None = None,
    preset: str = "pendulum/exp-1",
) -> None:
    """Warm every worker of ``client`` at niceness ``nice`` (in the background;
    failures only logged), then set ``done``. With ``lanes`` the checks lane
    runs ``CHECKS_NICE`` nicer still: where both lanes want a core, a proof
    (a fraction of a second) goes first."""
    try:
        if lanes is None:
            client.run(warm_worker, preset, nice)  # type: ignore[attr-defined]
        else:
            for lane, lane_nice in (
                ("proof", nice),
                ("checks", min(19, nice + CHECKS_NICE)),
            ):
                addrs = lanes.where(client, lane)
                if not addrs:
                    continue
                try:  # each lane on its own: one failing leaves the other warm
                    client.run(  # type: ignore[attr-defined]
                        warm_worker, preset, lane_nice, workers=addrs
                    )
                except Exception:  # noqa: BLE001 - logged, the studio goes on
                    log.debug("warming the %s lane failed", lane, exc_info=True)
    except Exception:  # noqa: BLE001 - a closing cluster, a missing preset
        log.debug("warming the workers failed", exc_info=True)
    finally:
        done.set()
