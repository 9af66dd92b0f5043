"""One studio session: a project being designed by one browser client.

Plain Python (no viser): the panels translate widgets into these calls and the
results into the scene. Every change goes through the project JSON validation
(studio.spec), so a bad value raises SpecError and changes nothing.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tsstudio.arrays import Array
from tsstudio.ellipsoid import boundary_samples, level_values
from tsstudio.errors import SpecError
from tsstudio.jobs import JobRunner, Progress
from tsstudio.presets import get_preset, preset_names
from tsstudio.setpoint.scenario import Scenario
from tsstudio.sim.integrate import simulate, simulate_batch, stable_step
from tsstudio.sim.trace import Trace
from tsstudio.storage.schema import (
    Project,
    StoredDesign,
    StoredTrace,
    decode_project,
    encode_project,
)
from tsstudio.storage.store import Autosaver, Store, sanitize_name
from tsstudio.storage.validate import (
    design_to_json,
    project_to_spec,
    scenario_to_json,
    spec_from_json,
    spec_to_json,
)
from tsstudio.synthesis.design import Design, DesignSpec
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.solve import build_model

__all__ = ["MCPaths", "PlantInfo", "Session"]



@dataclass(frozen=True, slots=True)
class PlantInfo:
    """What the Plant panel shows."""

    title: str
    source: str
    note: str
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    params: tuple[tuple[str, float, str, str], ...]
    premises: tuple[str, ...]
    bounds: tuple[tuple[str, str, float, float], ...]
    vertices: int


@dataclass(frozen=True, slots=True)
class MCPaths:
    """Sampled closed-loop paths for the scene: x (K, N, n_hat), ok (N,)."""

    x: Array
    ok: Array


class Session:
    """Project state of one client, behind a lock; long work goes through ``jobs``."""

    def __init__(
        self,
        preset: str = "pendulum/exp-1",
        spec: DesignSpec | None = None,
        store: Store | None = None,
    ) -> None:
        self.lock = threading.RLock()
        self.store = store
        self.name: str | None = None
        """The project's name in the store (None: not saved yet)."""
        self.undo_stack: list[DesignSpec] = []
        self.redo_stack: list[DesignSpec] = []
        self.stored: list[StoredDesign] = []
        self.traces: list[StoredTrace] = []
        self._scenario: Scenario | None = None
        self.layout: dict[str, Any] = {}
        """GUI layout kept with the project: DA view axes (state names), layers."""
        self.autosaver = Autosaver(self._autosave, delay=1.0)
        self.jobs = JobRunner()
        self.preset = preset
        self.spec: DesignSpec = spec if spec is not None else get_preset(preset).spec
        self.design: Design | None = None
        self.stale = False
        self.trace: Trace | None = None
        self.paths: MCPaths | None = None
        self._info: PlantInfo | None = None

    # -- project ---------------------------------------------------------------
    @staticmethod
    def presets() -> list[str]:
        return preset_names()

    def choose(self, preset: str) -> None:
        """Load a preset (plant, limits, design settings)."""
        if preset not in preset_names():
            raise SpecError(
                f"preset {preset!r}: choose one of {', '.join(preset_names())}"
            )
        with self.lock:
            self._push()
            self.preset = preset
            self.spec = get_preset(preset).spec
            self._scenario = None
            self._reset_results()
        self.changed()

    def project(self) -> dict[str, Any]:
        """The project JSON of the current settings."""
        with self.lock:
            return spec_to_json(self.spec)

    def update(self, **design_fields: Any) -> DesignSpec:
        """Change design fields (JSON names and units); validated, all or nothing."""
        with self.lock:
            obj = spec_to_json(self.spec)
            obj["design"].update(design_fields)
            spec = spec_from_json(obj)
            build_model(spec)  # the UoD must give a valid T-S model
            self._push()
            self.spec = spec
            self._info = None
            if self.design is not None:
                self.stale = True
        self.changed()
        return spec

    # -- plant -----------------------------------------------------------------
    def plant_info(self) -> PlantInfo:
        with self.lock:
            if self._info is not None:
                return self._info
            spec = self.spec
            model = build_model(spec)
            pre = get_preset(self.preset)
            title = spec.title or pre.title
            note = spec.note or pre.note
            plant = model.plant
            n0 = plant.n if plant is not None else model.n
            units = plant.state_units if plant is not None else ("",) * n0
            if model.actuator is not None and plant is not None:
                units = units + plant.input_units
            info = PlantInfo(
                title=title,
                source=plant.source if plant is not None else "vertex model",
                note=note,
                state_names=model.state_names,
                state_units=units,
                input_names=plant.input_names
                if plant is not None
                else model.input_names,
                input_units=plant.input_units if plant is not None else ("",) * model.m,
                params=tuple(
                    (k, p.value, p.unit, p.source)
                    for k, p in (plant.params.items() if plant else [])
                ),
                premises=tuple(model.uod),
                bounds=tuple(
                    (b.name, nl.expression, b.lo, b.hi)
                    for b, nl in zip(model.bounds, plant.nonlinearities, strict=True)
                )
                if plant is not None
                else (),
                vertices=model.r,
            )
            self._info = info
            return info

    # -- synthesis -------------------------------------------------------------
    def run_design(
        self,
        progress: Progress | None = None,
        on_solved: Callable[[Design], None] | None = None,
    ) -> Design:
        """Synthesise and verify the current spec (call from a job).

        ``on_solved`` gets the design as soon as the LMIs are solved, before
        its verification (the studio shows the DA at once).
        """
        with self.lock:
            spec = self.spec
        design = synthesize(
            spec, progress=progress, on_solved=on_solved
        )
        paths = self._paths(design, progress)
        with self.lock:
            if spec is self.spec:  # not changed meanwhile
                self.design = design
                self.stale = False
                self.paths = paths
                self.trace = None
        return design

    def _paths(
        self,
        design: Design,
        progress: Progress | None,
        count: int = 40,
        t_end: float = 6.0,
    ) -> MCPaths:
        """A few Monte-Carlo paths, recorded, for the scene (green in DA, red not)."""
        rng = np.random.default_rng(design.spec.seed + 7)
        loop = design.loop
        x0 = boundary_samples(design.P, 0.98 * design.eta, 4 * count, rng)
        if loop.tau is not None:
            x0 = x0[np.all(np.abs(x0[:, loop.n :]) <= loop.u_max, axis=1)]
        x0 = x0[:count]
        dt = stable_step(loop, design.model.A, design.model.B)
        every = max(1, int(round(0.05 / dt)))
        rec: list[Array] = []

        def observe(t: float, x: Array, xdot: Array) -> bool:
            rec.append(x.copy())
            return False

        w = None
        if loop.controller_weights is None:
            from tsstudio.sim.loop import random_weights

            w = random_weights(loop.gains.shape[0], len(x0), rng)
        simulate_batch(loop, x0, t_end, dt, w=w, observe=observe, every=every)
        X = np.array(rec)
        V = level_values(design.P, X.reshape(-1, X.shape[-1])).reshape(X.shape[:2])
        ok = np.all(design.eta * (1 + 1e-6) >= V, axis=0)
        return MCPaths(X, ok)

    # -- simulation ------------------------------------------------------------
    def initial_state(
        self, kind: str, typed: list[float] | None = None, seed: int = 0
    ) -> Array:
        """A start point: "inside" (level 0.5), "boundary", "outside" (1.5), "typed"."""
        with self.lock:
            d = self.design
        if d is None:
            raise SpecError("simulate: run the synthesis first (no design yet)")
        n = d.P.shape[0]
        if kind == "typed":
            if typed is None or len(typed) != n:
                raise SpecError(
                    f"simulate.x0: need {n} values ({', '.join(d.state_names)})"
                )
            x0 = np.array(typed, dtype=float)
            if not np.all(np.isfinite(x0)):
                raise SpecError("simulate.x0: values must be finite numbers")
            return x0
        levels = {"inside": 0.5, "boundary": 1.0, "outside": 1.5}
        if kind not in levels:
            raise SpecError(
                f"simulate.start = {kind!r}: use inside, boundary, outside, typed"
            )
        rng = np.random.default_rng(seed)
        cand = boundary_samples(d.P, levels[kind] * d.eta, 200, rng)
        loop = d.loop
        if loop.tau is not None:
            ok = np.all(np.abs(cand[:, loop.n :]) <= loop.u_max, axis=1)
            cand = cand[ok] if ok.any() else cand
        return cand[0]

    def simulate(self, x0: Array, t_end: float = 5.0, fps: int = 30) -> Trace:
        with self.lock:
            d = self.design
        if d is None:
            raise SpecError("simulate: run the synthesis first (no design yet)")
        if not 0 < t_end <= 120:
            raise SpecError(f"simulate.t_end = {t_end:g} s: must be in (0, 120] s")
        tr = simulate(d.loop, x0, t_end, d.state_names, n_points=int(t_end * fps) + 1)
        with self.lock:
            self.trace = tr
        return tr

    def equilibria(self):  # noqa: ANN201
        """The design's equilibrium subspace (Assumption 6.1.1) and its coordinates."""
        from tsstudio.setpoint.gina import equilibria_of

        with self.lock:
            spec = self.spec
        return equilibria_of(build_model(spec))

    def scenario(self) -> Scenario | None:
        """The project's set-point scenario (or its preset's), if any."""
        return (
            self._scenario
            if self._scenario is not None
            else get_preset(self.preset).scenario
        )

    # -- history and project files ----------------------------------------------------
    def _reset_results(self) -> None:
        self.design = None
        self.trace = None
        self.paths = None
        self._info = None
        self.stale = False

    def _push(self) -> None:
        self.undo_stack.append(self.spec)
        del self.undo_stack[:-100]
        self.redo_stack.clear()

    def undo(self) -> bool:
        """Back to the settings before the last change (False: nothing to undo)."""
        return self._travel(self.undo_stack, self.redo_stack)

    def redo(self) -> bool:
        """Forward again after an undo (False: nothing to redo)."""
        return self._travel(self.redo_stack, self.undo_stack)

    def _travel(self, source: list[DesignSpec], target: list[DesignSpec]) -> bool:
        with self.lock:
            if not source:
                return False
            target.append(self.spec)
            self.spec = source.pop()
            self._info = None
            self.stale = self.design is not None
        self.changed()
        return True

    def changed(self) -> None:
        """After each change: a debounced autosave of a named project."""
        if self.store is not None and self.name is not None:
            self.autosaver.touch()

    def _autosave(self) -> None:
        if self.store is not None and self.name is not None:
            self.store.save(self.name, self.to_project())

    def to_project(self) -> Project:
        """The project file of this session (settings, scenario, stored designs)."""
        import msgspec

        with self.lock:
            obj = spec_to_json(self.spec)
            obj["schema_version"] = 2
            obj["name"] = self.name or ""
            if self.preset:
                obj["preset"] = self.preset
            sc = self._scenario
            if sc is not None:
                obj["scenario"] = scenario_to_json(
                    sc, build_model(self.spec).state_names
                )
            obj["designs"] = [msgspec.to_builtins(d) for d in self.stored]
            obj["traces"] = [msgspec.to_builtins(t) for t in self.traces]
            if self.layout:
                obj["gui"] = dict(self.layout)
        return msgspec.convert(obj, Project)

    def load_project(self, project: Project, name: str | None = None) -> None:
        """Open a project (validated as the CLI does); the current one is replaced."""
        import msgspec

        spec, scenario = project_to_spec(project)
        with self.lock:
            self._push()
            if project.preset:
                self.preset = project.preset
            self.spec = spec
            self._scenario = scenario
            self.stored = list(project.designs)
            self.traces = list(project.traces)
            self.layout = msgspec.to_builtins(project.gui) if project.gui else {}
            self.name = name
            self._reset_results()

    def new_project(self, preset: str = "pendulum/exp-1") -> None:
        self.autosaver.flush()
        with self.lock:
            self.name = None
            self.stored = []
            self.traces = []
            self.undo_stack.clear()
            self.redo_stack.clear()
        self.choose(preset)

    def _need_store(self) -> Store:
        if self.store is None:
            raise SpecError(
                "project store: none configured (tsstudio serve --store DIR)"
            )
        return self.store

    def save(self, name: str | None = None) -> str:
        """Save (as ``name``, or under the current name)."""
        st = self._need_store()
        target = name if name is not None else self.name
        if target is None:
            raise SpecError("project name: give a name to save the project")
        self.autosaver.flush()
        with self.lock:
            self.name = sanitize_name(target)
        st.save(self.name, self.to_project())
        return self.name

    def open(self, name: str) -> None:
        st = self._need_store()
        self.autosaver.flush()
        self.load_project(st.load(name), name=sanitize_name(name))

    def rename(self, new: str) -> None:
        st = self._need_store()
        if self.name is None:
            raise SpecError("project: save it before renaming")
        self.autosaver.flush()
        st.rename(self.name, new)
        self.name = sanitize_name(new)

    def delete(self) -> None:
        st = self._need_store()
        if self.name is None:
            raise SpecError("project: not saved, nothing to delete")
        self.autosaver.flush()
        st.delete(self.name)
        self.name = None

    def upload(self, filename: str, data: bytes) -> None:
        """Open an uploaded project file (the store keeps it under its name)."""
        project = decode_project(data, where=f"upload {filename!r}")
        stem = filename.rsplit("/", 1)[-1].removesuffix(".json").removesuffix(".tsproj")
        self.load_project(project, name=None)
        if self.store is not None:
            self.save(sanitize_name(stem or "uploaded"))

    def download(self) -> tuple[str, bytes]:
        """(file name, bytes) of the project file."""
        return f"{self.name or 'project'}.tsproj.json", encode_project(
            self.to_project()
        )

    # -- stored designs ---------------------------------------------------------------
    def store_design(self, name: str, note: str = "") -> StoredDesign:
        """Keep the current design in the project under ``name``."""
        from datetime import UTC, datetime

        with self.lock:
            d = self.design
            if d is None:
                raise SpecError("store design: run the synthesis first (no design yet)")
            if not name.strip() or len(name) > 64:
                raise SpecError("design name: 1 to 64 characters")
            if any(x.name == name for x in self.stored):
                raise SpecError(f"design name {name!r}: already stored")
            entry = StoredDesign(
                name=name,
                note=note,
                design=design_to_json(d),
                created=datetime.now(UTC).isoformat(timespec="seconds"),
            )
            self.stored.append(entry)
            tr = self.trace
            if tr is not None:  # the run shown with it is kept too
                self.traces.append(
                    StoredTrace(
                        name=name,
                        t=tr.t.tolist(),
                        x=tr.x.tolist(),
                        state_names=list(tr.state_names),
                        u=tr.u.tolist(),
                        x_t=None if tr.x_t is None else tr.x_t.tolist(),
                        c=None if tr.c is None else tr.c.tolist(),
                    )
                )
        self.changed()
        return entry

    def stored_design(self, name: str) -> StoredDesign:
        for d in self.stored:
            if d.name == name:
                return d
        raise SpecError(f"design {name!r}: not stored in this project")

    def run_set_point(
        self, z_d: list[float], strategy: str, t_end: float, x0: Array | None = None
    ) -> tuple[Trace, dict]:
        """A set-point change to x_d* = N z_d with a GINA strategy (or "none").

        Starts from ``x0``, else the preset scenario's start, else the origin.
        """
        from tsstudio.setpoint.scenario import Scenario, run_scenario, summarize

        eq = self.equilibria()
        with self.lock:
            d = self.design
        if d is None:
            raise SpecError("governor: run the synthesis first (no design yet)")
        z = np.asarray(z_d, dtype=float)
        if z.shape != (eq.N.shape[1],) or not np.all(np.isfinite(z)):
            raise SpecError(f"governor.x_d: need {eq.N.shape[1]} finite coordinates")
        x_d = eq.at(z)[0]
        if x0 is None:
            sc = self.scenario()
            x0 = (
                sc.x0
                if sc is not None and sc.x0.shape == x_d.shape
                else np.zeros_like(x_d)
            )
        scen = Scenario(
            x0=np.asarray(x0, dtype=float), x_d=x_d, governor=strategy, t_end=t_end
        )
        trace = run_scenario(d, scen)
        summary = summarize(d, scen, trace)
        with self.lock:
            self.trace = trace
        return trace, summary

    def level_along(self, trace: Trace) -> Array:
        """V(x(t)) / eta of a trace."""
        d = self.design
        center = trace.x_t if trace.x_t is not None else None
        if center is None:
            return level_values(d.P, trace.x) / d.eta
        e = trace.x - center
        return np.einsum("ki,ij,kj->k", e, d.P, e) / d.eta

    def close(self) -> None:
        self.autosaver.flush()
        self.jobs.shutdown()
