"""The Python face of TS Studio: open, synthesise, verify, simulate, export.

Five functions and one small type carry a script or a notebook from a thesis
preset (or a project file) to a verified design, a simulated run and a bundle
that others can reproduce. They call the same engine as the ``tsstudio``
command and the studio, and raise the same errors (:mod:`tsstudio.errors`).
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from tsstudio.errors import SpecError
from tsstudio.lmi.setpoint import DASolution
from tsstudio.presets import get_preset, preset_names
from tsstudio.setpoint.scenario import Scenario, run_scenario
from tsstudio.setpoint.scenario import summarize as summarize_run
from tsstudio.sim.integrate import simulate as _simulate_free
from tsstudio.sim.trace import Trace
from tsstudio.storage import bundle as _bundle
from tsstudio.storage.schema import decode_project
from tsstudio.storage.validate import (
    MC_RUNS,
    load_project,
    project_to_spec,
    spec_from_json,
    spec_to_json,
)
from tsstudio.synthesis.design import Design, DesignSpec, Progress, Verification
from tsstudio.synthesis.nested import NestedDesign, NestedSpec, synthesize_nested
from tsstudio.synthesis.pipeline import synthesize as _synthesize
from tsstudio.synthesis.solve import build_loop, solve_da

__all__ = [
    "Project",
    "export_bundle",
    "open_project",
    "preset_names",
    "simulate",
    "summarize",
    "synthesize",
    "verify",
    "verify_bundle",
]


@dataclass(frozen=True, slots=True)
class Project:
    """What to design and what to run: a preset or a project file, opened.

    Not the file schema (:class:`tsstudio.storage.schema.Project`): the
    engine's view of it, validated field by field.
    """

    spec: DesignSpec
    """The design settings (plant, UoD, limits, decay rate, gains, checks)."""
    scenario: Scenario | None = None
    """The set-point change with its GINA strategy (Ch. 6), or None."""
    source: str = ""
    """The preset name or the file path it was opened from."""
    title: str = ""
    """One line: the thesis experiment or the project's own title."""
    note: str = ""
    """What it shows (the thesis's numbers for a preset)."""

    def replace(self, **changes: Any) -> Project:
        """A copy with fields changed (``spec=...``, ``scenario=...``)."""
        return dataclasses.replace(self, **changes)


def open_project(source: str | os.PathLike[str] | Mapping[str, Any]) -> Project:
    """Open a thesis preset, a project file or a project JSON object.

    Parameters
    ----------
    source : str, path or mapping
        A preset name (``tsstudio.preset_names()``, e.g. ``"pendulum/exp-1"``),
        a ``.tsproj.json`` / project JSON file (schema 1 or 2, README "Project
        JSON"), or the same JSON as a dict.

    Returns
    -------
    Project
        ``.spec`` (DesignSpec) and ``.scenario`` (Scenario or None).

    Raises
    ------
    SpecError
        Not a preset nor a readable file, a file over 10 MB, malformed JSON, an
        unknown field, or a value out of range; the message names the field
        (``design.u_max[0]``) and what is allowed.

    Examples
    --------
    >>> import tsstudio as ts
    >>> p = ts.open_project("textbook/ex-3.2.2")
    >>> p.spec.udot_max
    array([50.])
    >>> q = ts.open_project({"preset": "pendulum/exp-1", "design": {"u_max": 12}})
    >>> float(q.spec.u_max[0]), q.scenario.governor
    (12.0, 'fuzzy')
    """
    if isinstance(source, Mapping):
        where = "project"
        try:
            text = json.dumps(dict(source))
        except (TypeError, ValueError) as err:
            raise SpecError(f"project: not JSON data ({err})") from None
        spec, scenario = project_to_spec(decode_project(text, where=where))
        return Project(spec, scenario, "", spec.title, spec.note)
    if not isinstance(source, str | os.PathLike):
        raise SpecError(
            f"source = {source!r}: must be a preset name, a file path or a dict"
        )
    name = os.fspath(source)
    if name in preset_names():
        p = get_preset(name)
        return Project(p.spec, p.scenario, name, p.title, p.note)
    if not Path(name).is_file():
        raise SpecError(
            f"source {name!r}: not a preset ({', '.join(preset_names())}) "
            "nor a readable file"
        )
    spec, scenario = load_project(name)
    return Project(spec, scenario, name, spec.title, spec.note)


def _checked(spec: DesignSpec, changes: Mapping[str, Any]) -> DesignSpec:
    """``spec`` with ``changes``, validated as a project file is (one code path)."""
    fields = DesignSpec.__dataclass_fields__
    unknown = sorted(set(changes) - set(fields))
    if unknown:
        raise SpecError(
            f"DesignSpec: unknown field(s) {', '.join(unknown)}; "
            f"allowed: {', '.join(sorted(fields))}"
        )
    if changes:
        spec = spec.replace(**changes)
    try:
        checked = spec_from_json(spec_to_json(spec))
    except (TypeError, AttributeError) as err:
        raise SpecError(f"DesignSpec: a field has the wrong type ({err})") from None
    # a vertex family's groups and symmetry are not project-file fields: keep
    # them (solve_da checks both)
    return checked.replace(vertex_groups=spec.vertex_groups, symmetry=spec.symmetry)


def synthesize(
    spec: DesignSpec | NestedSpec | Project,
    *,
    progress: Progress | None = None,
    **changes: Any,
) -> Design | NestedDesign:
    """Synthesise a set-point design and verify it independently.

    Builds the T-S model on the UoD (SE-NL (2.5)-(2.14), actuator (3.10)-(3.12)),
    the gains (fixed, LQR per vertex (7.4) or co-designed), solves the DA LMIs
    (Thm 3.2.2 / 3.2.3, Prop. 3.2.1, boxes (3.5a)) by MAXDET (2.42), optionally
    runs Algorithm 3.2.1 (UoD search, level enlargement), then verifies: every
    LMI re-evaluated with numpy, V' sampled on the nonlinear plant, Monte-Carlo
    runs.

    Parameters
    ----------
    spec : DesignSpec, NestedSpec or Project
        What to synthesise (a Project's ``.spec``). A NestedSpec (the preset
        ``textbook/table-4.1``) runs Algorithm 4.2.1 and returns a NestedDesign
        (``.levels``, innermost first, each a verified Design; ``.verdict``;
        ``.nesting_margins``); ``changes`` then apply to its outermost level.
    progress : callable (phase: str, fraction: float) -> None, optional
        Called as the pipeline advances.
    **changes
        DesignSpec fields to change first, e.g. ``mc_runs=100``,
        ``samples=20_000``, ``u_max=[12.0]``, ``alpha=1.0``; validated as a
        project file's ``design`` object is.

    Returns
    -------
    Design or NestedDesign
        P, eta (DA = {x : x^T P x <= eta}), ``det_Q`` (det of Q = eta P^-1),
        gains F_j, solver info and ``verification`` (``.verdict``: certified,
        sample-backed or refuted; ``.reasons``, ``.summary()``).

    Raises
    ------
    SpecError
        An unknown field or a value out of range, named with its allowed range
        (``design.mc_runs = -1: must be in [0, 1000000]``).
    InfeasibleError
        The LMIs have no solution (proven: a checked Farkas ray or a fixed gain
        that cannot reach alpha); the message names the LMI family and a next
        step (lower alpha, shrink the UoD). Its subclass NumericallyHardError:
        every solver path stalled, "numerically hard, not shown infeasible",
        with what was tried.

    Notes
    -----
    A refuted design is returned, not raised: check
    ``design.verification.verdict`` (the CLI's ``--require`` and exit code 4).

    References
    ----------
    Thesis Ch. 2-3: (2.42), Thm 3.2.2 / 3.2.3, Algorithm 3.2.1; Sec. 7.1 for
    the pendulum presets.

    Examples
    --------
    >>> import tsstudio as ts
    >>> d = ts.synthesize(ts.open_project("textbook/ex-3.2.2"), mc_runs=50)
    >>> round(d.det_Q, 1)  # Table 3.1: 580.33
    583.1
    >>> d.verification.verdict
    'certified'
    """
    if isinstance(spec, Project):
        spec = spec.spec
    if isinstance(spec, NestedSpec):
        return synthesize_nested(
            spec.replace(outer=_checked(spec.outer, changes)), progress=progress
        )
    if not isinstance(spec, DesignSpec):
        raise SpecError(
            "spec: expected a DesignSpec or a Project (or a NestedSpec), got "
            f"{type(spec).__name__}"
        )
    return _synthesize(_checked(spec, changes), progress=progress)


def verify(
    design: Design,
    *,
    samples: int | None = None,
    mc_runs: int | None = None,
    seed: int | None = None,
) -> Verification:
    """Verify a design again, independently of the solver that produced it.

    The three checks of ``synthesize`` on the design's own P, eta and gains:
    (a) every LMI re-evaluated with numpy (all pairs (i, j) where the controller
    blends on another UoD), (b) V' sampled on the DA boundary and interior
    shells of the nonlinear plant, (c) Monte-Carlo runs from the DA. Use it
    with more samples or runs than the synthesis used, or on a changed design
    (``dataclasses.replace(design, eta=...)``).

    Parameters
    ----------
    design : Design
        From :func:`synthesize` (possibly changed with ``dataclasses.replace``).
    samples : int, optional
        Boundary samples of (b), in [100, 5000000] (default: the spec's).
    mc_runs : int, optional
        Monte-Carlo runs of (c), in [0, 1000000] (default: the spec's).
    seed : int, optional
        Seed of the samples and runs, in [0, 2**32 - 1] (default: the spec's).

    Returns
    -------
    Verification
        ``.verdict`` with its ``.reasons``, ``.certified_level``,
        ``.counterexample``, ``.min_margin`` and ``.binding`` (the
        tightest LMI), ``.vdot_ok``, ``.mc_violations`` and ``.summary()``.

    Raises
    ------
    SpecError
        ``design`` is not a Design, or a count out of range.

    Notes
    -----
    The LMI data (vertices, pairs, boxes) come from the design's own solved
    problem (``design.synthesis``), solved again only for a design that lacks it;
    only the design's own numbers (P, eta, gains) are checked.

    Examples
    --------
    >>> import dataclasses
    >>> import tsstudio as ts
    >>> d = ts.synthesize(ts.open_project("textbook/ex-3.2.2"), mc_runs=50)
    >>> ts.verify(d, mc_runs=200).verdict
    'certified'
    >>> ts.verify(dataclasses.replace(d, eta=4.0), mc_runs=50).verdict  # too high
    'refuted'
    """
    from tsstudio.synthesis import verify as verify_mod

    if not isinstance(design, Design):
        raise SpecError(f"design: expected a Design, got {type(design).__name__}")
    changes = {
        k: v
        for k, v in (("samples", samples), ("mc_runs", mc_runs), ("seed", seed))
        if v is not None
    }
    spec = _checked(design.spec, changes)
    design = dataclasses.replace(design, spec=spec)
    syn = design.synthesis or solve_da(spec, uod=design.uod)
    Q = design.level.eta0 * np.linalg.inv(design.P)
    own = DASolution(Q=Q, F=design.gains, H=design.H, J=design.J)
    syn = dataclasses.replace(syn, sol=own)
    return verify_mod.verify(design, syn, design.loop or build_loop(syn, spec))


def _state(
    value: ArrayLike | Mapping[str, float], names: tuple[str, ...], field: str
) -> np.ndarray:
    n = len(names)
    if isinstance(value, Mapping):
        out = np.zeros(n)
        for k, v in value.items():
            if k not in names:
                raise SpecError(f"{field}.{k}: unknown; choose from {', '.join(names)}")
            out[names.index(k)] = float(v)
    else:
        try:
            out = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            msg = f"{field}: must be {n} numbers ({', '.join(names)})"
            raise SpecError(msg) from None
        if out.shape != (n,):
            raise SpecError(
                f"{field} has shape {list(out.shape)}; expected [{n}] "
                f"({', '.join(names)})"
            )
    if not np.all(np.isfinite(out)):
        raise SpecError(f"{field}: values must be finite numbers")
    return out


def simulate(
    design: Design,
    x0: ArrayLike | Mapping[str, float] | None = None,
    *,
    scenario: Scenario | Project | None = None,
    governor: str | None = None,
    t_end: float | None = None,
    w: ArrayLike | None = None,
) -> Trace:
    """Simulate the design's nonlinear closed loop, with or without GINA.

    Two uses: from ``x0`` to the origin (LSODA, plant with both saturations and
    the actuator (3.10)), or a set-point change, the project's ``scenario``,
    with the GINA reference governor (Ch. 6: ``optimal`` = Alg. 6.3.1,
    ``single-level`` = Thm 6.4.2, ``fuzzy`` = Alg. 6.4.1 with (7.5), ``curve`` =
    Alg. 6.5.1, ``none``).

    Parameters
    ----------
    design : Design
        From :func:`synthesize`.
    x0 : (n_hat,) float or dict state -> value, optional
        The start in the loop's states ``design.state_names`` (the actuator
        state u last); a dict leaves missing states at 0. With ``scenario`` it
        replaces the scenario's start.
    scenario : Scenario or Project, optional
        The set-point change (a Project's ``.scenario``).
    governor : str, optional
        Overrides the scenario's strategy: optimal, single-level, fuzzy, curve
        or none.
    t_end : float, optional
        Simulated time in (0, 600] s (default: the scenario's, else 10 s).
    w : (r,) float, optional
        Convex vertex weights of a ``ts-vertices`` plant with r > 1 vertices
        (default: equal weights); unused otherwise.

    Returns
    -------
    Trace
        ``t`` (K,), ``x`` (K, n_hat), ``u`` (K, m), ``v`` (K, m) the command;
        with a scenario also ``x_t`` the temporary set point, ``c`` and events.

    Raises
    ------
    SpecError
        Neither ``x0`` nor ``scenario``, a state of the wrong size or name, an
        unknown strategy, or ``t_end`` out of range.

    Examples
    --------
    >>> import tsstudio as ts
    >>> p = ts.open_project("textbook/gina-2in")
    >>> d = ts.synthesize(p, mc_runs=50)
    >>> tr = ts.simulate(d, scenario=p)
    >>> bool(tr.c[-1] == 1.0), round(float(tr.x[-1, 0]), 2)
    (True, 1.5)
    >>> free = ts.simulate(d, {"p1": 0.5}, t_end=5.0)
    """
    if not isinstance(design, Design):
        raise SpecError(f"design: expected a Design, got {type(design).__name__}")
    if isinstance(scenario, Project):
        if scenario.scenario is None:
            raise SpecError(
                f"scenario: project {scenario.source!r} has no scenario "
                "(add a 'scenario' object, or give x0)"
            )
        scenario = scenario.scenario
    if t_end is not None and not 0 < t_end <= 600:
        raise SpecError(f"t_end = {t_end:g} s: must be in (0, 600] s")
    names = design.state_names
    if scenario is None:
        if governor is not None:
            raise SpecError("governor: needs a scenario (the set point to reach)")
        if x0 is None:
            raise SpecError("simulate: give x0 or a scenario")
        start = _state(x0, names, "x0")
        loop = design.loop
        wb = None
        if loop.controller_weights is None and loop.gains.shape[0] > 1:
            r = loop.gains.shape[0]
            wb = np.full(r, 1.0 / r) if w is None else np.asarray(w, dtype=float)
            if wb.shape != (r,) or np.any(wb < 0) or not np.isclose(wb.sum(), 1.0):
                raise SpecError(
                    f"w: must be {r} weights >= 0 that sum to 1 (one per vertex)"
                )
        te = 10.0 if t_end is None else float(t_end)
        return _simulate_free(loop, start, te, names, w=wb, n_points=int(te * 100) + 1)
    if not isinstance(scenario, Scenario):
        raise SpecError(
            f"scenario: expected a Scenario or a Project, got {type(scenario).__name__}"
        )
    changes: dict[str, Any] = {}
    if x0 is not None:
        changes["x0"] = _state(x0, names, "x0")
    if governor is not None:
        changes["governor"] = governor
    if t_end is not None:
        changes["t_end"] = float(t_end)
    return run_scenario(design, scenario.replace(**changes) if changes else scenario)


def summarize(
    design: Design, scenario: Scenario | Project, trace: Trace
) -> dict[str, Any]:
    """The figures of merit of a set-point run, as Sec. 7.1 reports them.

    Parameters
    ----------
    design : Design
        The design that ran.
    scenario : Scenario or Project
        The scenario of the run (a Project's ``.scenario``).
    trace : Trace
        From :func:`simulate` with that scenario.

    Returns
    -------
    dict
        ``t_reach`` (s until x_t* = x_d*, i.e. c = 1, or None), ``settling_time``
        (s until V_x_d / eta <= 1 % for good, or None), ``max_abs_u``,
        ``max_abs_udot`` (per input), ``max_abs_premise`` (state -> peak),
        ``violations`` (list of str: limits, UoD left, "diverged"),
        ``final_error``, ``converged`` (bool) and ``events``.

    Raises
    ------
    SpecError
        A Project without a scenario.

    Examples
    --------
    >>> import tsstudio as ts
    >>> p = ts.open_project("textbook/gina-2in")
    >>> d = ts.synthesize(p, mc_runs=50)
    >>> s = ts.summarize(d, p, ts.simulate(d, scenario=p))
    >>> s["converged"], s["violations"]
    (True, [])
    """
    if isinstance(scenario, Project):
        if scenario.scenario is None:
            raise SpecError(f"scenario: project {scenario.source!r} has no scenario")
        scenario = scenario.scenario
    return summarize_run(design, scenario, trace)


def export_bundle(
    folder: str | os.PathLike[str],
    design: Design,
    scenario: Scenario | Project | None = None,
    *,
    trace: Trace | None = None,
) -> Path:
    """Write a bundle folder that others can open and reproduce.

    project.json (schema 2), design.json, gains.csv / gains.npz, trace.csv
    (with a scenario), a self-contained report.html, reproduce.py and
    manifest.json with SHA-256 hashes (README "Projects and bundles").

    Parameters
    ----------
    folder : str or path
        A new or empty folder.
    design : Design
        From :func:`synthesize`.
    scenario : Scenario or Project, optional
        Runs the set-point scenario and adds its trace and figures of merit.
    trace : Trace, optional
        The scenario's run, if already simulated (else it is run here).

    Returns
    -------
    Path
        The bundle folder.

    Raises
    ------
    SpecError
        The folder exists and is not empty, or cannot be created.

    Examples
    --------
    >>> import tsstudio as ts
    >>> d = ts.synthesize(ts.open_project("textbook/ex-3.2.2"), mc_runs=50)
    >>> out = ts.export_bundle("ex322-bundle", d)  # doctest: +SKIP
    >>> ts.verify_bundle(out)  # doctest: +SKIP
    []
    """
    if not isinstance(design, Design):
        raise SpecError(f"design: expected a Design, got {type(design).__name__}")
    if isinstance(scenario, Project):
        scenario = scenario.scenario
    summary = None
    if scenario is not None:
        if trace is None:
            trace = run_scenario(design, scenario)
        summary = summarize_run(design, scenario, trace)
    elif trace is not None:
        raise SpecError("trace: needs its scenario (give scenario=...)")
    return _bundle.export_bundle(folder, design, scenario, trace, summary)


def verify_bundle(
    folder: str | os.PathLike[str], *, mc_runs: int | None = None
) -> list[str]:
    """Re-run a bundle's design and list every difference beyond tolerance.

    Checks the manifest's SHA-256 hashes, synthesises the bundle's project.json
    again and compares det Q and P (relative 1e-4) and eta, and the verdict.

    Parameters
    ----------
    folder : str or path
        A bundle written by :func:`export_bundle` or ``tsstudio export``.
    mc_runs : int, optional
        Monte-Carlo runs of the re-run's verification (default: the bundle's).

    Returns
    -------
    list of str
        Empty when the bundle reproduces; else one line per difference.

    Raises
    ------
    SpecError
        No manifest.json, an unreadable manifest, or a file outside the bundle.

    Examples
    --------
    >>> import tsstudio as ts
    >>> ts.verify_bundle("ex322-bundle")  # doctest: +SKIP
    []
    """
    lo, hi = MC_RUNS
    if mc_runs is not None and (
        isinstance(mc_runs, bool) or not isinstance(mc_runs, int)
        or not lo <= mc_runs <= hi
    ):
        raise SpecError(f"mc_runs = {mc_runs!r}: must be in [{lo}, {hi}]")
    return _bundle.verify_bundle(folder, mc_runs=mc_runs)
