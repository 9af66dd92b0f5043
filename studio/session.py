"""One studio session: the project state of one browser client.

Plain Python (no viser): the settings (a DesignSpec with its undo / redo
history), the project's name in the store, its stored designs and traces, the
GUI layout kept with it, and the latest results (design, trace, Monte-Carlo
paths) that the compute side (``tsstudio.compute``) delivers. Every change goes
through the project JSON validation (``tsstudio.storage.validate``), so a bad
value raises SpecError and changes nothing. Nothing here runs long.
"""

from __future__ import annotations

import logging
import re
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.presets import AccScene, get_preset, preset_names
from tsstudio.setpoint.scenario import Scenario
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
    design_record,
    project_to_spec,
    scenario_to_json,
    spec_from_json,
    spec_to_json,
)
from tsstudio.synthesis.design import Design, DesignSpec
from tsstudio.synthesis.solve import build_model, lyapunov_pairs

if TYPE_CHECKING:
    from tsstudio.setpoint import Equilibria

__all__ = [
    "MCPaths",
    "PlantInfo",
    "Session",
    "acc_kind",
    "ballbot_variant",
    "tracking_scene",
    "trajectory_scene",
    "preset_spec",
    "rules_rows",
    "split_spec",
    "synthesis_takes_rules",
]

log = logging.getLogger(__name__)

ABSENT_WHEN_NONE = frozenset({"tau", "controller_uod"})
"""Design fields the project JSON leaves out when unset (``update(tau=None)``
removes the field; ``udot_max`` is written as null instead)."""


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
    bounds: tuple[tuple[str, str, float, float, float, float, bool], ...]
    """(name, expression, lo, hi, sampled lo, sampled hi, proven) per nonlinearity."""
    vertices: int


@dataclass(frozen=True, slots=True)
class MCPaths:
    """Sampled closed-loop paths for the scene (``tsstudio.compute`` records them)."""

    x: Array
    """(K, N, n_hat) states at K times of N runs, plant units."""
    ok: Array
    """(N,) bool: the run stayed in the DA."""


def preset_spec(name: str) -> tuple[Any, Any | None]:
    """A preset's spec and the scenario of its switched run (or None), from
    the preset registry (``tsstudio.presets``)."""
    pre = get_preset(name)
    return pre.spec, pre.switched_scenario


def acc_kind(name: str | None) -> str | None:
    """The scene's kind, "automaton" or "rfs", if preset ``name`` is a
    car-distance scene of Sec. 7.3 (an ``AccScene`` in the registry), else None."""
    if name is None or name not in preset_names():
        return None
    spec = get_preset(name).spec
    return spec.kind if isinstance(spec, AccScene) else None


def ballbot_variant(name: str | None) -> str | None:
    """The variant, "linear" or "ts", if preset ``name`` is a Ballbot scene of
    Sec. 7.2 (a ``BallbotScene`` in the registry, with ``variant`` and
    ``set_points``), else None."""
    if name is None or name not in preset_names():
        return None
    spec = get_preset(name).spec
    if type(spec).__name__ != "BallbotScene":
        return None
    return str(spec.variant)


def trajectory_scene(name: str | None) -> Any | None:
    """The ``TrajectoryScene`` of preset ``name`` (a waypoint trajectory of
    Ch. 8/12, ``tsstudio.tracking.plan``), else None."""
    if name is None or name not in preset_names():
        return None
    spec = get_preset(name).spec
    return spec if type(spec).__name__ == "TrajectoryScene" else None


def tracking_scene(name: str | None) -> Any | None:
    """The ``TrackingScene`` of preset ``name`` (a LISA-GINA tracking case of
    Ch. 12, ``tsstudio.tracking.lisa_gina``), else None."""
    if name is None or name not in preset_names():
        return None
    spec = get_preset(name).spec
    return spec if type(spec).__name__ == "TrackingScene" else None


FLOOR_HALF = 10.0
"""The Ballbot's floor: |x|, |y| <= 10 m (``tsstudio.scene.ballbot``)."""


def ballbot_set_point(
    index: int, x: float, y: float, gamma: float, after: float | None = None
) -> Any:
    """A checked Ballbot set point (7.33), ``tsstudio.setpoint.ballbot.SetPoint``.

    Raises
    ------
    SpecError
        Naming the field (``ballbot.set_points[index].x`` ...) if a value is not
        finite, (x, y) is off the 20 m floor, or ``after`` is not positive.
    """
    from tsstudio.setpoint.ballbot import SetPoint

    where = f"ballbot.set_points[{index}]"
    for field, v, unit in (("x", x, "m"), ("y", y, "m")):
        v = float(v)
        if not (abs(v) <= FLOOR_HALF):  # also NaN
            raise SpecError(
                f"{where}.{field} = {v:g} {unit}: must be in "
                f"[-{FLOOR_HALF:g}, {FLOOR_HALF:g}] m (the floor)"
            )
    if not np.isfinite(float(gamma)) or abs(float(gamma)) > 4 * np.pi:
        raise SpecError(
            f"{where}.gamma = {float(gamma):g} rad: must be finite, in [-4 pi, 4 pi]"
        )
    if after is not None and not (0.0 < float(after) <= 3600.0):
        raise SpecError(
            f"{where}.after = {float(after):g} s: must be in (0, 3600] s "
            "(or none: when the previous one is reached)"
        )
    return SetPoint(
        float(x), float(y), float(gamma), None if after is None else float(after)
    )


def split_spec(spec: Any) -> tuple[DesignSpec, Any | None]:
    """The DesignSpec the panels edit, and the structured spec around it.

    A preset's spec is a DesignSpec, or a nested / switched spec (a
    ``NestedSpec`` of Alg. 4.2.1, a ``SwitchedSpec`` of experiment III) whose
    ``outer`` (``base``) DesignSpec is the level the Model and Design panels edit; the
    structured spec is kept beside it and synthesised with the edited outer.

    Raises
    ------
    SpecError
        If ``spec`` is neither.
    """
    if isinstance(spec, DesignSpec):
        return spec, None
    outer = getattr(spec, "outer", getattr(spec, "base", None))
    if isinstance(outer, DesignSpec):
        return outer, spec
    raise SpecError(
        f"preset spec: a {type(spec).__name__} has no outer DesignSpec to edit"
    )


class Session:
    """Project state of one client, behind a lock (no long work, no threads
    except the autosaver's timer)."""

    def __init__(
        self,
        preset: str = "pendulum/exp-1",
        spec: DesignSpec | None = None,
        store: Store | None = None,
    ) -> None:
        self.lock = threading.RLock()
        self.store = store
        self.choices = 0
        """How many presets were chosen: a job's result is shown only in the
        choice it was started in (a preset left and chosen again is a new one)."""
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
        self.on_autosave_error: Callable[[Exception], None] | None = None
        """Called (on the autosaver's thread) with the error of a failed autosave
        (a full disk, a read-only store); the Autosaver keeps it too."""
        self.acc: str | None = None
        """"automaton" or "rfs" while an ACC scene is loaded (``acc_kind``)."""
        if acc_kind(preset) is not None:
            self.acc = acc_kind(preset)
            if spec is None:
                spec = get_preset("pendulum/exp-1").spec  # kept, not shown
        self.ballbot: str | None = ballbot_variant(preset)
        """"linear" or "ts" while a Ballbot scene is loaded (``ballbot_variant``)."""
        self.ballbot_points: list[Any] = []
        """The Ballbot run's set points (``SetPoint``), edited in its panel."""
        self.ballbot_models: int | None = None
        """Yaw models of the T-S variant (None: the engine's 360, one a degree)."""
        if self.ballbot is not None:
            self.ballbot_points = list(get_preset(preset).spec.set_points)
            if spec is None:
                spec = get_preset("pendulum/exp-1").spec  # kept, not shown
        self.trajectory: Any | None = trajectory_scene(preset)
        """The ``TrajectoryScene`` edited in the Trajectory panel (waypoints,
        constraints) while a trajectory preset is loaded, else None."""
        self.trajectory_plan: Any | None = None
        """The last ``tsstudio.tracking.plan.Plan`` of it, or None."""
        if self.trajectory is not None and spec is None:
            spec = get_preset("pendulum/exp-1").spec  # kept, not shown
        self.tracking: Any | None = tracking_scene(preset)
        """The ``TrackingScene`` shown in the Tracking panel while a tracking
        preset is loaded, else None."""
        self.tracking_scenario: Any | None = None
        """Its prepared ``TrackingScenario`` (built once, 1-5 s), or None."""
        self.tracking_trace: Any | None = None
        """The last ``TrackingTrace`` of it, or None."""
        if self.tracking is not None and spec is None:
            spec = get_preset("pendulum/exp-1").spec  # kept, not shown
        self.preset = preset
        self.structured: Any | None = None
        """The preset's nested / switched spec (its ``outer`` is replaced by
        ``spec`` at synthesis), or None: a single design."""
        if spec is None:
            spec, self.structured = split_spec(preset_spec(preset)[0])
        self.spec: DesignSpec = spec
        self.rule_base: Any | None = self._preset_rules()
        if self.acc is not None:
            self.rule_base = _acc_rules(self.acc)
        """The rule base of a switched-RFS preset (a ``tsstudio.model.rfs.RuleBase``,
        edited in the Rules panel), or None."""
        self.switched: Any | None = None
        """The nested / switched design of the last synthesis (its ``levels``),
        or None."""
        self.smoothing_dt: float | None = None
        """delta_t (s) of the smoothing (5.1)-(5.4) of a switched run; 0: hard
        switching; None: the preset's (experiment III's scenario, else hard)."""
        self.design: Design | None = None
        self.trace_levels: Array | None = None
        """(K,) the active level per sample of ``trace`` (see accept_trace)."""
        self.trace_ratio: Array | None = None
        """(K,) V / eta of the active level along ``trace``."""
        self.trace_checks: list[str] | None = None
        """Violations of Thm 4.3.1 / (4.9) at the switches of ``trace`` ([]: all
        hold; None: not a switched run)."""
        self.trace_ramps: list[str] = []
        """The smoothed switches of ``trace`` without a bridge (Thm 5.2.1), each
        a plain ramp (5.4) without its guarantee; []: none."""
        self.stale = False
        self.trace: Trace | None = None
        self.paths: MCPaths | None = None
        self._info: PlantInfo | None = None
        self.ballbot_trace: Any | None = None
        """The last Ballbot run (a ``BallbotTrace``), or None."""

    # -- project ---------------------------------------------------------------
    @staticmethod
    def presets() -> list[str]:
        """The preset names, one per thesis example or experiment, and the
        ACC scenes (the registry's ``AccScene`` presets)."""
        return preset_names()

    def choose(self, preset: str) -> None:
        """Load a preset (plant, limits, design settings) or an ACC scene."""
        if preset not in self.presets():
            raise SpecError(
                f"preset {preset!r}: choose one of {', '.join(self.presets())}"
            )
        with self.lock:
            self._push()
            self.choices += 1
            self.preset = preset
            kind = acc_kind(preset)
            self.ballbot = ballbot_variant(preset)
            self.trajectory = trajectory_scene(preset)
            self.tracking = tracking_scene(preset)
            if self.trajectory is not None or self.tracking is not None:
                # the settings stay, the path shows
                self.acc = None
                self.structured = None
                self.rule_base = None
            elif self.ballbot is not None:  # the settings stay, the robot shows
                self.acc = None
                self.structured = None
                self.rule_base = None
                self.ballbot_points = list(get_preset(preset).spec.set_points)
            elif kind is not None:  # the settings stay, the ACC scene shows
                self.acc = kind
                self.structured = None
                self.rule_base = _acc_rules(self.acc)
            else:
                self.acc = None
                self.spec, self.structured = split_spec(preset_spec(preset)[0])
                self.rule_base = self._preset_rules()
            self._scenario = None
            self._reset_results()
        self.changed()

    def _preset_rules(self) -> Any | None:
        """The rule base of the structured spec (``rule_base``), if it has one;
        experiment III's switched RFS (``tsstudio.setpoint.exp3.rule_base``, Table
        D.1 rebuilt) for its switched spec (the run takes it, not the synthesis)."""
        rb = getattr(self.structured, "rule_base", None)
        if rb is None and hasattr(self.structured, "lyapunov"):  # experiment III
            from tsstudio.setpoint.exp3 import rule_base

            rb = rule_base()
        return rb

    def set_rule_base(self, text: str) -> Any:
        """Replace the rule base by ``text``: one rule a line, "mode | terms -> then
        | weight" (see ``tsstudio.panels.rules``), parsed through
        ``RuleBase.from_rows``. All or nothing: a malformed rule raises the
        engine's SpecError naming its row and cell, and the old rule base stays.
        """
        with self.lock:
            old = self.rule_base
            if old is None:
                raise SpecError("rule base: this preset has none")
            rows = rules_rows(text)
            lines = _rule_lines(text)
            try:
                new = type(old).from_rows(
                    old.modes, old.inputs, rows, title=old.title, note=old.note
                )
            except SpecError as err:
                msg = str(err)
                row = re.match(r"row (\d+)\b", msg)
                if row is not None:
                    k = int(row.group(1))
                    if 1 <= k <= len(lines) and lines[k - 1] != k:
                        msg = f"{msg} (line {lines[k - 1]} of the text)"
                        raise SpecError(msg) from err
                raise
            self.rule_base = new
            if self.switched is not None and synthesis_takes_rules(self.structured):
                self.stale = True
        self.changed()
        return new

    def project(self) -> dict[str, Any]:
        """The project JSON of the current settings."""
        with self.lock:
            return spec_to_json(self.spec)

    def update(self, **design_fields: Any) -> DesignSpec:
        """Change design fields (JSON names and units); validated, all or nothing.

        A field of ``ABSENT_WHEN_NONE`` given as None is removed. The Lyapunov
        pairs are checked against the model too: "diagonal" is refused (by the
        engine's message) where the input matrices differ between vertices.
        """
        with self.lock:
            obj = spec_to_json(self.spec)
            design = obj["design"]
            for k, v in design_fields.items():
                if v is None and k in ABSENT_WHEN_NONE:
                    design.pop(k, None)
                else:
                    design[k] = v
            spec = spec_from_json(obj)
            model = build_model(spec)  # the UoD must give a valid T-S model
            lyapunov_pairs(spec, model)  # "diagonal" where B_i differ: SpecError
            self._push()
            self.spec = spec
            self._info = None
            if self.design is not None:
                self.stale = True
        self.changed()
        return spec

    # -- plant -----------------------------------------------------------------
    def plant_info(self) -> PlantInfo:
        """States, inputs, parameters and T-S structure of the current spec."""
        with self.lock:
            if self._info is not None:
                return self._info
            spec = self.spec
            model = build_model(spec)
            known = self.preset in preset_names()  # not an ACC scene
            pre = get_preset(self.preset) if known else None
            st = self.structured
            title = spec.title or getattr(st, "title", "")
            title = title or (pre.title if pre is not None else "")
            note = spec.note or getattr(st, "note", "")
            note = note or (pre.note if pre is not None else "")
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
                    (b.name, nl.expression, b.lo, b.hi, *b.sampled, b.proven)
                    for b, nl in zip(model.bounds, plant.nonlinearities, strict=True)
                )
                if plant is not None
                else (),
                vertices=model.r,
            )
            self._info = info
            return info

    # -- results -----------------------------------------------------------
    def accept_design(
        self,
        spec: DesignSpec,
        design: Design,
        paths: MCPaths | None,
        switched: Any | None = None,
    ) -> bool:
        """Keep a synthesised design unless the settings changed meanwhile.

        Returns
        -------
        bool
            False if ``spec`` is no longer the session's spec (nothing kept).
        """
        with self.lock:
            if spec is not self.spec:
                return False
            self.design = design
            self.switched = switched
            self.stale = False
            self.paths = paths
            self.trace = None
        return True

    def load_design(self, design: Design, paths: MCPaths | None = None) -> DesignSpec:
        """Make a computed design (a sweep's point) the session's: its spec
        becomes the settings (undoable), the design the current result.

        Raises
        ------
        SpecError
            If the design is of another plant than the session's.
        """
        with self.lock:
            if design.spec.plant != self.spec.plant:
                raise SpecError(
                    f"load design: it is of plant {design.spec.plant!r}, "
                    f"the project's is {self.spec.plant!r}"
                )
            self._push()
            self.spec = design.spec
            self._info = None
            self.design = design
            self.switched = None
            self.stale = False
            self.paths = paths
            self.trace = None
        self.changed()
        return design.spec

    def accept_trace(
        self,
        design: Design,
        trace: Trace,
        levels: Array | None = None,
        ratio: Array | None = None,
        checks: list[str] | None = None,
        ramps: list[str] | None = None,
    ) -> bool:
        """Keep a run of ``design`` unless another design came meanwhile.

        ``levels`` (K,) the active level / Lyapunov function per sample where
        it is not the trace's mode (a switched design whose controllers share
        Lyapunov functions), ``ratio`` (K,) its V / eta along the run,
        ``checks`` the violations of Thm 4.3.1 at its switches ([]: all hold),
        ``ramps`` the smoothed switches left without a bridge (Thm 5.2.1): plain
        ramps (5.4) without the guarantee (``compute.unbridged_switches``).
        """
        with self.lock:
            if design is not self.design:
                return False
            self.trace = trace
            self.trace_levels = levels
            self.trace_ratio = ratio
            self.trace_checks = checks
            self.trace_ramps = list(ramps or [])
        return True

    def equilibria(self) -> Equilibria:
        """The design's equilibrium subspace (Assumption 6.1.1) and its coordinates."""
        from tsstudio.setpoint.gina import equilibria_of

        with self.lock:
            spec = self.spec
        return equilibria_of(build_model(spec))

    def acc_start(self) -> tuple[tuple[float, float], float]:
        """The ACC scene's start [x m, v_r m/s] and t_end (s): the preset's
        (``AccScene``), else 3750 m from rest for 1200 s (Sec. 7.3)."""
        sc = None
        if self.preset in preset_names():
            sc = get_preset(self.preset).spec
        x0 = getattr(sc, "x0", (3750.0, 0.0))
        return (float(x0[0]), float(x0[1])), float(getattr(sc, "t_end", 1200.0))

    def set_ballbot_point(
        self,
        index: int,
        x: float,
        y: float,
        gamma: float | None = None,
        after: float | None = None,
    ) -> Any:
        """Replace set point ``index`` of the Ballbot run, or append one (index =
        its length); ``gamma`` None keeps the previous set point's yaw (0 for
        the first). Checked by ``ballbot_set_point``: a bad value raises
        SpecError naming the field and nothing changes."""
        with self.lock:
            pts = self.ballbot_points
            if self.ballbot is None:
                raise SpecError("ballbot: load a Ballbot preset first")
            if not 0 <= index <= len(pts):
                raise SpecError(
                    f"ballbot.set_points index = {index}: must be in [0, {len(pts)}]"
                )
            if gamma is None:
                prev = pts[index - 1] if index > 0 else None
                gamma = float(prev.gamma) if prev is not None else 0.0
            sp = ballbot_set_point(index, x, y, gamma, after)
            if index == len(pts):
                pts.append(sp)
            else:
                pts[index] = sp
        return sp

    def set_ballbot_models(self, count: int | None) -> None:
        """The number of yaw models of the T-S variant (7.27), 6..360 (None:
        the engine's 360); a coarser grid designs faster (fewer LMIs)."""
        if count is not None:
            c = float(count)
            if not (np.isfinite(c) and c == int(c) and 6 <= c <= 360):
                raise SpecError(
                    f"ballbot.yaw_models = {c:g}: must be an integer in [6, 360]"
                )
            count = int(c)
        with self.lock:
            self.ballbot_models = count

    def delete_ballbot_point(self, index: int) -> None:
        """Remove set point ``index`` of the Ballbot run; ``index`` -1 removes
        every target and keeps the first set point (the start)."""
        with self.lock:
            if index < 0:
                del self.ballbot_points[1:]
            elif index < len(self.ballbot_points):
                del self.ballbot_points[index]
            else:
                raise SpecError(
                    f"ballbot.set_points index = {index}: there are "
                    f"{len(self.ballbot_points)}"
                )

    def switched_scenario(self) -> Any | None:
        """The scenario of the preset's switched run (experiment III), or None."""
        if self.structured is None or self.preset not in preset_names():
            return None
        return preset_spec(self.preset)[1]

    def scenario(self) -> Scenario | None:
        """The project's set-point scenario (or its preset's), if any."""
        if self._scenario is not None:
            return self._scenario
        if self.preset not in preset_names():  # an ACC scene
            return None
        return get_preset(self.preset).scenario

    # -- history and project files ----------------------------------------------------
    def _reset_results(self) -> None:
        self.ballbot_trace = None
        self.tracking_scenario = None
        self.tracking_trace = None
        self.trajectory_plan = None
        self.design = None
        self.switched = None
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
            try:
                self.store.save(self.name, self.to_project())
            except Exception as err:  # the Autosaver keeps it; the GUI shows it
                listener = self.on_autosave_error
                last = self.autosaver.error  # the previous save's (None: it worked)
                repeated = last is not None and str(last) == str(err)
                if listener is not None and not repeated:  # once per new failure
                    try:
                        listener(err)
                    except Exception:  # a closing client: the error stays kept
                        log.debug("autosave error not shown", exc_info=True)
                raise

    def to_project(self) -> Project:
        """The project file of this session (settings, scenario, stored designs)."""
        import msgspec

        with self.lock:
            # an ACC scene takes no design, plant or scenario (storage.validate)
            scene = (
                self.acc is not None
                or self.ballbot is not None
                or self.trajectory is not None
                or self.tracking is not None
            )
            obj = spec_to_json(self.spec) if not scene else {}
            obj["schema_version"] = 2
            obj["name"] = self.name or ""
            if self.preset:
                obj["preset"] = self.preset
            sc = self._scenario
            if sc is not None and not scene:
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
            self.acc = acc_kind(project.preset)
            self.ballbot = ballbot_variant(project.preset)
            self.trajectory = trajectory_scene(project.preset)
            self.tracking = tracking_scene(project.preset)
            if self.trajectory is not None or self.tracking is not None:
                self.structured = None
            elif self.ballbot is not None:
                self.ballbot_points = list(get_preset(project.preset).spec.set_points)
                self.structured = None
            elif self.acc is None:  # the project's (nested / switched) spec
                self.spec, self.structured = split_spec(spec)
            else:  # an ACC scene has no design: the settings stay, unshown
                self.structured = None
            self.rule_base = self._preset_rules()
            if self.acc is not None:
                self.rule_base = _acc_rules(self.acc)
            self._scenario = scenario
            self.stored = list(project.designs)
            self.traces = list(project.traces)
            self.layout = msgspec.to_builtins(project.gui) if project.gui else {}
            self.name = name
            self._reset_results()

    def new_project(self, preset: str = "pendulum/exp-1") -> None:
        """A new unsaved project from ``preset`` (history and stored designs go)."""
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
        """Open the stored project ``name``."""
        st = self._need_store()
        self.autosaver.flush()
        self.load_project(st.load(name), name=sanitize_name(name))

    def rename(self, new: str) -> None:
        """Rename the saved project to ``new``."""
        st = self._need_store()
        if self.name is None:
            raise SpecError("project: save it before renaming")
        self.autosaver.flush()
        st.rename(self.name, new)
        self.name = sanitize_name(new)

    def delete(self) -> None:
        """Delete the saved project (its last version stays in the history)."""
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
                design=design_record(d),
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
        """The stored design ``name`` (SpecError if there is none)."""
        for d in self.stored:
            if d.name == name:
                return d
        raise SpecError(f"design {name!r}: not stored in this project")

    def close(self) -> None:
        """Write a pending autosave."""
        self.autosaver.flush()


def synthesis_takes_rules(structured: Any) -> bool:
    """Whether the structured spec carries its rule base into the synthesis (a
    dataclass field ``rule_base``); experiment III's run takes it instead."""
    import dataclasses

    return dataclasses.is_dataclass(structured) and any(
        f.name == "rule_base" for f in dataclasses.fields(structured)
    )


def _acc_rules(kind: str) -> Any | None:
    """The ACC rule base (Table 7.2 rebuilt) for the RFS scene, else None."""
    if kind != "rfs":
        return None
    from tsstudio.plants.acc import rule_base

    return rule_base()


def _rule_lines(text: str) -> list[int]:
    """The 1-based line number of each rule (``rules_rows``'s rows) in ``text``."""
    return [
        k
        for k, raw in enumerate(text.splitlines(), start=1)
        if raw.strip() and not raw.strip().startswith("#")
    ]


def rules_rows(text: str) -> list[list[str]]:
    """Rule lines "f1 | Z S -> f2 | 1.0" to rows [mode, term.., then, weight].

    Blank lines and lines starting with "#" are skipped; the weight may be
    left out (1.0). A line without "->" or "|" raises SpecError naming it (the
    cells are checked by ``RuleBase.from_rows``, which names row and cell).
    """
    rows: list[list[str]] = []
    for k, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if "->" not in line or "|" not in line.split("->", 1)[0]:
            raise SpecError(
                f"rule line {k} {line!r}: write "
                "'mode | term term -> next mode | weight'"
            )
        left, right = line.split("->", 1)
        mode, terms = left.split("|", 1)
        then, _, weight = right.partition("|")
        rows.append(
            [mode.strip(), *terms.split(), then.strip(), weight.strip() or "1.0"]
        )
    if not rows:
        raise SpecError("rule base: no rules given (one rule a line)")
    return rows
