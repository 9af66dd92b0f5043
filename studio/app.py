"""The studio: a viser server with one Session per browser client.

``Studio(host, port)`` starts it; each client gets its own Session, GUI
(``client.gui``) and scene (``client.scene``), so two browser tabs never see
each other's changes. Long work runs in the session's job runner; results
arrive as notifications and in the panels.
"""

from __future__ import annotations

import logging
import threading
import time

import numpy as np
import viser

from tsstudio.errors import InfeasibleError, TSStudioError
from tsstudio.jobs import Cancelled
from tsstudio.panels import governor, limits, plant, project, simulate, synthesis, view
from tsstudio.panels.units import display_unit, to_display
from tsstudio.scene.da import DAScene
from tsstudio.scene.plant import OFFSET, PendulumView
from tsstudio.session import Session
from tsstudio.sim.trace import Trace
from tsstudio.storage.store import Store
from tsstudio.synthesis.design import Design, DesignSpec

__all__ = ["Player", "Studio", "StudioUI"]

log = logging.getLogger(__name__)


class Player:
    """Plays a trace at 30 frames per second (times ``speed``), looping."""

    fps = 30

    def __init__(self, ui: StudioUI) -> None:
        self.ui = ui
        self.trace: Trace | None = None
        self.t = 0.0
        self.speed = 1.0
        self.playing = False
        self.frame = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._run, daemon=True, name="tsstudio-player"
        )
        self._thread.start()

    def load(self, trace: Trace) -> None:
        self.trace = trace
        self.seek(0.0)

    def toggle(self) -> None:
        self.playing = not self.playing and self.trace is not None

    def seek(self, t: float) -> None:
        if self.trace is None:
            return
        tr = self.trace
        self.t = float(np.clip(t, tr.t[0], tr.t[-1]))
        self.frame = int(np.searchsorted(tr.t, self.t - 1e-12))
        self.ui.show_frame(self.frame)

    def _run(self) -> None:
        period = 1.0 / self.fps
        while not self._stop.wait(period):
            if not self.playing or self.trace is None:
                continue
            t = self.t + self.speed * period
            if t > self.trace.t[-1]:
                t = 0.0  # loop (teacher's demo)
            try:
                self.seek(t)
            except Exception:  # a frame lost (e.g. a closing client) must not stop it
                log.debug("player frame skipped", exc_info=True)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)


class StudioUI:
    """GUI and scene of one client, bound to its Session."""

    def __init__(self, client: viser.ClientHandle, session: Session) -> None:
        self.client = client
        self.session = session
        self.gui_lock = threading.RLock()
        self.da = DAScene(client.scene)
        self.pendulum: PendulumView | None = None
        self.player = Player(self)
        self.root: viser.GuiFolderHandle | None = None
        self.plots: dict[str, viser.GuiUplotHandle] = {}
        self.solved_after: float | None = None
        self.delete_modal: tuple | None = None
        self.project_open = False
        """Seconds from Run to the DA mesh in the scene (last synthesis)."""
        self.build()

    # -- building ----------------------------------------------------------------
    def build(self) -> None:
        with self.gui_lock:  # the player must not touch handles being replaced
            self._build()

    def _build(self) -> None:
        gui = self.client.gui
        if self.root is not None:
            self.root.remove()
        self.plots = {}
        with gui.add_folder("TS Studio") as root:
            self.root = root
            self.project = project.build(gui, self)
            self.plant = plant.build(gui, self)
            self.limits = limits.build(gui, self)
            self.synthesis = synthesis.build(gui, self)
            self.sim = simulate.build(gui, self)
            self.governor = governor.build(gui, self)
            self.view = view.build(gui, self)
            self.plots_folder = gui.add_folder("Plots", expand_by_default=False)
        scene_plant = self.session.spec.plant
        if scene_plant == "pendulum" and self.pendulum is None:
            self.pendulum = PendulumView(self.client.scene)
        self.refresh_scene()
        if self.client.camera is not None:
            self.camera("Both")

    def equilibrium_labels(self) -> list[tuple[str, float, float, float]]:
        """(label, lo, hi, initial) of each equilibrium coordinate z (x* = N z)."""
        eq = self.session.equilibria()
        info = self.session.plant_info()
        sc = self.session.scenario()
        z0 = (
            eq.coordinate(sc.x_d)
            if sc is not None and sc.x_d.shape[0] == eq.N.shape[0]
            else np.zeros(eq.N.shape[1])
        )
        out = []
        for k in range(eq.N.shape[1]):
            i = int(np.argmax(np.abs(eq.N[:, k])))
            scale = float(eq.N[i, k])
            unit = info.state_units[i] if i < len(info.state_units) else ""
            name = info.state_names[i]
            val = float(z0[k] * scale)
            span = max(1.0, 2 * abs(val))
            out.append((f"{name} [{display_unit(unit)}]", -span, span, round(val, 2)))
        return out

    def send_file(self, name: str, data: bytes) -> None:
        """A download for this client (browser) or, headless, a record."""
        send = getattr(self.client, "send_file_download", None)
        if send is not None:
            send(name, data, save_immediately=True)

    def notify(self, title: str, body: str, color: str = "blue") -> None:
        self.client.add_notification(title, body, color=color, auto_close_seconds=8.0)

    # -- engine calls ------------------------------------------------------------
    def choose(self, preset: str) -> None:
        self.session.choose(preset)
        self.player.playing = False
        self.player.trace = None
        self.da.clear()
        self.build()

    def settings_changed(self) -> None:
        s = self.session
        if s.design is not None:
            self.synthesis.results.content = synthesis.describe(s.design, stale=s.stale)
        self.plant.info.content = plant.describe(self)
        self.refresh_scene()

    def run_synthesis(self) -> None:
        h = self.synthesis
        h.run.disabled = True
        h.cancel.disabled = False
        h.progress.visible = True
        h.progress.value = 0.0
        h.phase.content = "starting…"
        started = time.perf_counter()

        def on_progress(phase: str, frac: float) -> None:
            h.progress.value = float(np.clip(100 * frac, 0, 100))
            h.phase.content = f"{phase}…"

        def finish() -> None:
            h.run.disabled = False
            h.cancel.disabled = True
            h.progress.visible = False

        def on_done(design: Design) -> None:
            finish()
            wall = time.perf_counter() - started
            h.phase.content = f"done in {wall:.2f} s"
            self.refresh_scene()
            h.results.content = synthesis.describe(design)
            ver = design.verification
            ok = ver is not None and ver.ok
            self.notify(
                "Synthesis " + ("verified" if ok else "NOT verified"),
                f"det Q = {design.det_Q:.4g}",
                "green" if ok else "red",
            )

        def on_error(err: BaseException) -> None:
            finish()
            if isinstance(err, Cancelled):
                h.phase.content = "cancelled"
                self.notify("Synthesis cancelled", "nothing changed", "yellow")
            elif isinstance(err, InfeasibleError):
                h.phase.content = f"⚠ infeasible: {err}"
                self.notify("Infeasible", str(err), "red")
            elif isinstance(err, TSStudioError):
                h.phase.content = f"⚠ {err}"
                self.notify("Synthesis failed", str(err), "red")
            else:
                log.exception("synthesis failed", exc_info=err)
                h.phase.content = f"⚠ internal error: {type(err).__name__}: {err}"
                self.notify("Internal error", f"{type(err).__name__}: {err}", "red")

        def on_solved(design: Design) -> None:
            self.solved_after = time.perf_counter() - started
            self.da.draw(design, None, stale=False)
            h.results.content = "verifying…\n\n" + synthesis.describe(design)

        self.session.jobs.submit(
            "synthesis",
            lambda progress: self.session.run_design(progress, on_solved),
            on_progress=on_progress,
            on_done=on_done,
            on_error=on_error,
        )

    # -- scene ---------------------------------------------------------------------
    def refresh_scene(self) -> None:
        s = self.session
        if s.design is None:
            self.da.clear()
            return
        self.da.draw(s.design, s.paths, stale=s.stale)

    def camera(self, which: str) -> None:
        cam = self.client.camera
        targets = {
            "DA": ((3.0, -3.0, 2.0), (0, 0, 0)),
            "Plant": ((0.0, OFFSET[1] - 2.5, 0.8), OFFSET),
            "Both": ((5.0, -4.0, 4.0), (0.0, OFFSET[1] / 2, 0.0)),
        }
        pos, look = targets[which]
        cam.position = pos
        cam.look_at = look

    def show_trace(self, trace: Trace) -> None:
        if trace.x_t is not None:
            self.da.set_points(trace.x_t[0], trace.x_t[-1])
        else:
            self.da.move_to(np.zeros(trace.x.shape[1]))
        sim = self.sim
        sim.time.max = float(trace.t[-1])
        sim.time.disabled = False
        sim.play.disabled = False
        self._plots(trace)
        self.player.load(trace)
        self.player.playing = True

    def show_frame(self, k: int) -> None:
        with self.gui_lock:
            self._show_frame(k)

    def _show_frame(self, k: int) -> None:
        tr = self.player.trace
        if tr is None:
            return
        x = tr.x[k]
        if self.pendulum is not None:
            self.pendulum.show(x)
        self.da.show_state(x)
        if tr.x_t is not None:
            self.da.move_to(tr.x_t[k])
        self.sim.clock.content = f"frame {k}, t = {tr.t[k]:.3f} s"
        if self.player.playing:
            self.sim.time.value = float(tr.t[k])

    def _plots(self, trace: Trace) -> None:
        for hdl in self.plots.values():
            hdl.remove()
        s = self.session
        info = s.plant_info()
        t = trace.t
        colors = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
        n_plant = len(info.state_names) - (1 if s.spec.udot_max is not None else 0)
        states = tuple(
            to_display(1.0, info.state_units[i]) * trace.x[:, i] for i in range(n_plant)
        )
        series = ({"label": "t [s]"},) + tuple(
            {
                "label": f"{info.state_names[i]} [{display_unit(info.state_units[i])}]",
                "stroke": colors[i % len(colors)],
                "width": 1.5,
            }
            for i in range(n_plant)
        )
        u_max = float(s.spec.u_max[0])
        u = trace.u[:, 0]
        udot = np.gradient(u, t) if len(t) > 1 else np.zeros_like(u)
        lvl = s.level_along(trace)
        dashed = {"stroke": "#d62728", "dash": [4, 4]}
        plots = {
            "states": ("states", states, series[1:]),
            "input": (
                "input",
                (u, trace.v[:, 0], np.full_like(t, u_max), np.full_like(t, -u_max)),
                (
                    {"label": "u", "stroke": "#1f77b4", "width": 2},
                    {"label": "v (command)", "stroke": "#aaaaaa", "width": 1},
                    {"label": "+u_max", **dashed},
                    {"label": "-u_max", **dashed},
                ),
            ),
            "rate": (
                "input rate",
                (udot,),
                ({"label": "u_dot", "stroke": "#9467bd", "width": 1.5},),
            ),
            "level": (
                "V(x(t) - x_t*) / eta",
                (lvl,),
                ({"label": "V/eta", "stroke": "#2ca02c", "width": 2},),
            ),
        }
        if trace.c is not None:
            plots["c"] = (
                "GINA c(t)",
                (trace.c,),
                ({"label": "c", "stroke": "#ff7f0e", "width": 2},),
            )
        with self.plots_folder:
            for key, (title, ys, ser) in plots.items():
                self.plots[key] = self.client.gui.add_uplot(
                    (t, *ys), ({"label": "t [s]"}, *ser), title=title, aspect=1.6
                )

    def close(self) -> None:
        self.player.stop()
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
    ) -> None:
        self.preset = preset
        self.spec = spec
        self.store = store
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.server.gui.configure_theme(
            show_share_button=False, control_width="large", dark_mode=False
        )
        self.server.scene.set_up_direction("+z")
        self._lock = threading.Lock()
        self.uis: dict[int, StudioUI] = {}
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    @property
    def port(self) -> int:
        return self.server.get_port()

    def _connect(self, client: viser.ClientHandle) -> None:
        ui = StudioUI(client, Session(self.preset, self.spec, self.store))
        with self._lock:
            self.uis[client.client_id] = ui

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
