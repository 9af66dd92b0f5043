"""Set-point scenarios (Ch. 6-7): a start, a desired equilibrium and a governor.

``run_scenario(design, scenario)`` simulates the original nonlinear loop with
the GINA temporary set point (or without it, ``governor="none"``), and
``summarize`` gives what the thesis reports: the time until x_t* = x_d*, the
settling time, the input and rate peaks, the largest premise states, any
limit or UoD violation, and the intervals without a certificate (x outside
every DA the governor can reach, Sec. 6.3).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tsstudio.arrays import Array
from tsstudio.ellipsoid import level_values
from tsstudio.errors import SpecError
from tsstudio.setpoint.gina import STRATEGIES, equilibria_of, governor_for
from tsstudio.setpoint.governor import CERTIFICATE_RESTORED, NO_REFERENCE
from tsstudio.sim.governed import simulate_governed
from tsstudio.sim.integrate import stable_step
from tsstudio.sim.trace import Trace
from tsstudio.synthesis.design import Design

__all__ = ["Scenario", "run_scenario", "summarize", "uncertified_intervals"]



@dataclass(frozen=True, slots=True)
class Scenario:
    """A set-point change: start x0, desired x_d (loop states), governor, horizon.

    ``governor`` is one of studio.governor.STRATEGIES or "none"; ``sample_time``
    is the governor's period (held in between), ``iterations`` its inner
    iterations per sample (Alg. 6.4.1 / 6.5.1).
    """

    x0: Array
    x_d: Array
    governor: str = "optimal"
    t_end: float = 6.0
    sample_time: float = 1e-3
    iterations: int = 10

    def __post_init__(self) -> None:
        if self.governor not in (*STRATEGIES, "none"):
            raise SpecError(
                f"scenario.governor = {self.governor!r}: use one of "
                f"{', '.join(STRATEGIES)}, none"
            )
        if not 0 < self.t_end <= 600:
            raise SpecError(f"scenario.t_end = {self.t_end:g} s: must be in (0, 600] s")
        if not 0 < self.sample_time <= 1:
            raise SpecError(
                f"scenario.sample_time = {self.sample_time:g} s: must be in (0, 1] s"
            )

    def replace(self, **changes: Any) -> Scenario:
        import dataclasses

        return dataclasses.replace(self, **changes)


def run_scenario(
    design: Design,
    scenario: Scenario,
    progress: Callable[[str, float], None] | None = None,
) -> Trace:
    """Simulate the scenario on the design's nonlinear closed loop.

    ``progress(phase, fraction)``, if given, is called when the governor is
    set up and along the run; an exception it raises (a job's Cancel) stops it.
    """
    loop = design.loop
    n = design.P.shape[0]
    x0 = np.asarray(scenario.x0, dtype=float)
    x_d = np.asarray(scenario.x_d, dtype=float)
    if x0.shape != (n,) or x_d.shape != (n,):
        raise SpecError(
            f"scenario.x0 and scenario.x_d need {n} values "
            f"({', '.join(design.state_names)})"
        )
    if progress is not None:
        progress("governor", 0.0)
    dt = stable_step(loop, design.model.A, design.model.B)
    every = max(1, int(round(scenario.sample_time / dt)))
    if scenario.governor == "none":
        gov = None
        eq = equilibria_of(design.model)
        u_d = eq.at(eq.coordinate(x_d))[1]
    else:
        gov = governor_for(
            design, x_d, scenario.governor, iterations=scenario.iterations
        )
        u_d = gov.u_d
    return simulate_governed(
        loop,
        x0,
        scenario.t_end,
        dt,
        design.state_names,
        governor=gov,
        x_d=x_d,
        u_d=u_d,
        every=every,
        progress=progress,
    )


def uncertified_intervals(trace: Trace) -> list[tuple[float, float | None]]:
    """[t_start, t_end) of each stretch without a certificate, from the events.

    The governor logs :data:`NO_REFERENCE` when (6.4) fails at every point it
    can reach (Sec. 6.3: V_{x_r*}(x) <= eta_{u_r*} not met) and
    :data:`CERTIFICATE_RESTORED` when it holds again; t_end is None while the
    stretch lasts to the end of the run.
    """
    out: list[tuple[float, float | None]] = []
    start: float | None = None
    for t, text in trace.events:
        parts = text.split("; ")
        if NO_REFERENCE in parts and start is None:
            start = float(t)
        if CERTIFICATE_RESTORED in parts and start is not None:
            out.append((start, float(t)))
            start = None
    if start is not None:
        out.append((start, None))
    return out


def summarize(design: Design, scenario: Scenario, trace: Trace) -> dict[str, Any]:
    """The scenario's figures of merit (what Sec. 7.1 reports), with the
    stretches without a certificate (``uncertified``, :func:`uncertified_intervals`)."""
    names = design.state_names
    spec = design.spec
    peaks = trace.peaks or {"x": np.max(np.abs(trace.x), axis=0), "udot": None}
    finite = bool(np.all(np.isfinite(peaks["x"])))
    c = trace.c if trace.c is not None else np.ones(len(trace.t))
    reach = np.flatnonzero(c >= 1.0)
    t_reach = (
        float(trace.t[reach[0]]) if reach.size and scenario.governor != "none" else None
    )
    x_d = np.asarray(scenario.x_d, dtype=float)
    lvl = level_values(design.P, trace.x, x_d) / design.eta
    unsettled = np.flatnonzero(~(lvl <= 0.01))
    settle = (
        float(trace.t[min(unsettled[-1] + 1, len(trace.t) - 1)])
        if unsettled.size
        else 0.0
    )
    if unsettled.size and unsettled[-1] == len(trace.t) - 1:
        settle = None
    n0 = design.loop.n
    if design.loop.tau is not None:
        u_peak = np.asarray(peaks["x"][n0:], dtype=float)
        udot_peak = np.asarray(peaks["udot"], dtype=float)
    else:
        u_peak = np.max(np.abs(trace.u), axis=0)
        udot_peak = np.max(np.abs(np.diff(trace.u, axis=0)), axis=0) / np.min(
            np.diff(trace.t)
        )
    violations: list[str] = []
    if not finite:
        violations.append("diverged")
    for i in np.flatnonzero(~(u_peak <= spec.u_max * (1 + 1e-6))):
        violations.append(f"|u[{i}]| = {u_peak[i]:.4g} > u_max = {spec.u_max[i]:g}")
    if spec.udot_max is not None:
        for i in np.flatnonzero(~(udot_peak <= spec.udot_max * (1 + 1e-3))):
            violations.append(
                f"|u_dot[{i}]| = {udot_peak[i]:.4g} > u_dot_max = {spec.udot_max[i]:g}"
            )
    premise = {}
    if design.model is not None:
        for i, b in design.model.premise_state_bounds().items():
            premise[names[i]] = float(peaks["x"][i])
            if not peaks["x"][i] <= b * (1 + 1e-9):
                violations.append(
                    f"UoD left: max |{names[i]}| = {peaks['x'][i]:.4g} > {b:.4g}"
                )
    for k, b in spec.x_max.items():
        i = names.index(k)
        if not peaks["x"][i] <= b * (1 + 1e-9):
            violations.append(f"state limit: max |{k}| = {peaks['x'][i]:.4g} > {b:.4g}")
    final = float(np.max(np.abs(trace.x[-1] - x_d))) if finite else float("inf")
    return {
        "governor": scenario.governor,
        "t_reach": t_reach,
        "settling_time": settle,
        "max_abs_u": u_peak.tolist(),
        "max_abs_udot": udot_peak.tolist(),
        "max_abs_premise": premise,
        "max_level_x_d": float(np.nanmax(lvl)) if finite else float("inf"),
        "violations": violations,
        "final_error": final,
        "converged": bool(finite and lvl[-1] <= 0.01),
        "events": [list(e) for e in trace.events],
        "uncertified": [list(iv) for iv in uncertified_intervals(trace)],
    }
