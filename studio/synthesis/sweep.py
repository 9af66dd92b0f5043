"""Parameter sweeps: one verified design per grid point, each a dask task (issue 10).

``run_sweep(spec, name, values)`` synthesises and verifies (``synthesize``, Ch.
2-3) ``spec`` with one field set to each value and tabulates det Q, eta, the
verdict and the wall time per point. The sweepable fields (``parse_param``):

==================  ==========================================================
``alpha``           the decay rate, V' <= -alpha V, in [0, 1e6] 1/s
``u_max``           every input's amplitude limit (> 0)
``u_max[i]``        input i's amplitude limit (> 0), 0 <= i < m
``x_max.<state>``   the physical limit |x| <= b of a state (> 0), (3.5a)
``uod.<premise>``   a symmetric UoD bound |z| <= b (> 0), Def. 2.1.1
``uod.<premise>.lo`` / ``.hi``   one end of the premise's UoD interval (lo < hi)
==================  ==========================================================

A point that fails (an infeasible LMI problem, any error) is a row with its
error text, not a crash. Pure engine: no file is written here.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tsstudio.errors import InfeasibleError, SpecError
from tsstudio.synthesis.design import Design, DesignSpec

__all__ = [
    "ALPHA_RANGE",
    "MAX_POINTS",
    "Sweep",
    "SweepPoint",
    "apply_param",
    "parse_param",
    "run_sweep",
]

ALPHA_RANGE = (0.0, 1e6)
"""Allowed decay rates alpha [1/s] (as design.alpha of a project)."""
MAX_POINTS = 1000
"""The most points of one sweep (COUNT)."""

_NAME = re.compile(
    r"^(?:alpha|u_max(?:\[(?P<i>\d+)\])?|x_max\.(?P<state>[A-Za-z_][\w]*)"
    r"|uod\.(?P<premise>[A-Za-z_][\w]*?)(?:\.(?P<end>lo|hi))?)$"
)
_NAMES_HELP = (
    "alpha, u_max, u_max[i], x_max.<state>, uod.<premise>, uod.<premise>.lo, "
    "uod.<premise>.hi"
)


@dataclass(frozen=True, slots=True)
class SweepPoint:
    """One grid point: the design of ``spec`` with the swept field = ``value``.

    ``verdict`` is the design's ("certified", "sample-backed", "refuted"), or
    "infeasible" (the LMI problem has no solution; ``error`` names the family)
    or "error" (anything else; ``error`` says what). ``solve_s`` is the wall
    time of the whole point (synthesis and verification). ``design`` is the
    verified Design without its not-serialised parts (loop, model, synthesis),
    None when the point failed.
    """

    value: float
    det_Q: float
    eta: float
    verdict: str
    solve_s: float
    error: str | None = None
    design: Design | None = None

    def row(self) -> dict[str, Any]:
        """The table row: value, det_Q, eta, verdict, solve_s, error."""
        return {
            "value": self.value,
            "det_Q": self.det_Q,
            "eta": self.eta,
            "verdict": self.verdict,
            "solve_s": self.solve_s,
            "error": self.error,
        }


@dataclass(frozen=True, slots=True)
class Sweep:
    """A finished sweep: the parameter's name and one point per value, in order."""

    param: str
    points: tuple[SweepPoint, ...]
    wall_s: float = 0.0
    """Wall time of the whole sweep [s]."""

    COLUMNS = ("value", "det_Q", "eta", "verdict", "solve_s", "error")

    def rows(self) -> list[dict[str, Any]]:
        return [p.row() for p in self.points]


def _number(text: str, field: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise SpecError(f"{field} = {text!r}: not a number") from None
    if not math.isfinite(x):
        raise SpecError(f"{field} = {text!r}: must be finite")
    return x


def parse_param(
    text: str, spec: DesignSpec | None = None
) -> tuple[str, np.ndarray]:
    """``NAME=START:STOP:COUNT`` -> (NAME, COUNT values evenly from START to STOP).

    COUNT is a whole number in [1, MAX_POINTS] (1: START alone). Names: see the
    module docstring. With ``spec`` every value is checked against it
    (``apply_param``): the state, premise or input must exist and each value
    must be in range.

    Raises
    ------
    SpecError (a ValueError)
        Naming the field and the allowed form or range.
    """
    if not isinstance(text, str) or "=" not in text:
        raise SpecError(
            f"--param {text!r}: use NAME=START:STOP:COUNT, e.g. alpha=0.5:4:8"
        )
    name, _, rng = text.partition("=")
    name = name.strip()
    if not _NAME.match(name):
        raise SpecError(f"--param {name!r}: unknown name; use one of {_NAMES_HELP}")
    bits = rng.split(":")
    if len(bits) != 3:
        raise SpecError(
            f"--param {name}={rng}: the range is START:STOP:COUNT, e.g. 0.5:4:8"
        )
    start = _number(bits[0].strip(), f"{name} START")
    stop = _number(bits[1].strip(), f"{name} STOP")
    try:
        count = int(bits[2].strip())
    except ValueError:
        raise SpecError(
            f"{name} COUNT = {bits[2]!r}: must be a whole number in [1, {MAX_POINTS}]"
        ) from None
    if not 1 <= count <= MAX_POINTS:
        raise SpecError(f"{name} COUNT = {count}: must be in [1, {MAX_POINTS}]")
    values = np.linspace(start, stop, count)
    for v in (start, stop):
        _check_value(name, v)
    if spec is not None:
        for v in values:
            apply_param(spec, name, float(v))
    return name, values


def _check_value(name: str, v: float) -> None:
    """The range of a field that does not depend on the spec."""
    if name == "alpha":
        lo, hi = ALPHA_RANGE
        if not lo <= v <= hi:
            raise SpecError(f"alpha = {v:g} 1/s: must be in [{lo:g}, {hi:g}] 1/s")
        return
    positive = name.startswith(("u_max", "x_max.")) or (
        name.startswith("uod.") and not name.endswith((".lo", ".hi"))
    )
    if positive and not v > 0:
        raise SpecError(f"{name} = {v:g}: must be > 0")


def _state_names(spec: DesignSpec) -> tuple[str, ...]:
    if spec.plant == "ts-vertices":
        return tuple(spec.state_names)
    from tsstudio.plants.registry import get_plant

    try:
        return tuple(get_plant(spec.plant).state_names)
    except KeyError as err:
        raise SpecError(f"plant: {err.args[0]}") from None


def apply_param(spec: DesignSpec, name: str, value: float) -> DesignSpec:
    """``spec`` with the field ``name`` (see ``parse_param``) set to ``value``.

    Raises SpecError naming the field when it does not exist in ``spec`` or the
    value is out of its range.
    """
    m = _NAME.match(name)
    if m is None:
        raise SpecError(f"--param {name!r}: unknown name; use one of {_NAMES_HELP}")
    v = float(value)
    _check_value(name, v)
    if name == "alpha":
        return spec.replace(alpha=v)
    if name.startswith("u_max"):
        u = np.array(spec.u_max, dtype=float).copy()
        if m.group("i") is None:
            u[:] = v
        else:
            i = int(m.group("i"))
            if not 0 <= i < len(u):
                raise SpecError(
                    f"{name}: input index must be in [0, {len(u) - 1}] "
                    f"(the plant has {len(u)} input(s))"
                )
            u[i] = v
        return spec.replace(u_max=u)
    if name.startswith("x_max."):
        state = m.group("state")
        names = _state_names(spec)
        if state not in names:
            raise SpecError(
                f"{name}: {state!r} is not a state; use one of {', '.join(names)}"
            )
        return spec.replace(x_max={**spec.x_max, state: v})
    premise, end = m.group("premise"), m.group("end")
    if premise not in spec.uod:
        have = ", ".join(spec.uod) or "none (a vertex model has no premises)"
        raise SpecError(f"{name}: {premise!r} is not a premise; the UoD has {have}")
    if end is None:
        return spec.replace(uod={**spec.uod, premise: v})
    b = spec.uod[premise]
    lo, hi = (-float(b), float(b)) if np.isscalar(b) else (float(b[0]), float(b[1]))
    lo, hi = (v, hi) if end == "lo" else (lo, v)
    if not lo < hi:
        other = f"hi = {hi:g}" if end == "lo" else f"lo = {lo:g}"
        raise SpecError(
            f"{name} = {v:g}: must keep lo < hi (the other end is {other})"
        )
    return spec.replace(uod={**spec.uod, premise: (lo, hi)})


def _light(design: Design) -> Design:
    """The Design without its not-serialised parts (cheap to send back)."""
    return dataclasses.replace(design, loop=None, model=None, synthesis=None)


def _point(spec: DesignSpec, value: float, fan_out: bool = True) -> SweepPoint:
    """One grid point, timed; any failure becomes the row's error (a dask task)."""
    from tsstudio import cluster
    from tsstudio.synthesis.pipeline import synthesize

    t0 = time.perf_counter()
    try:
        if fan_out:
            design = synthesize(spec)
        else:  # the cluster's threads are busy with other points
            with cluster.use(None):
                design = synthesize(spec)
    except InfeasibleError as err:
        return SweepPoint(
            float(value), math.nan, math.nan, "infeasible",
            time.perf_counter() - t0, str(err),
        )
    except Exception as err:  # noqa: BLE001 - the row carries it
        return SweepPoint(
            float(value), math.nan, math.nan, "error",
            time.perf_counter() - t0, f"{type(err).__name__}: {err}",
        )
    ver = design.verification
    return SweepPoint(
        value=float(value),
        det_Q=design.det_Q,
        eta=float(design.eta),
        verdict=ver.verdict if ver is not None else "unverified",
        solve_s=time.perf_counter() - t0,
        error=None,
        design=_light(design),
    )


def run_sweep(
    spec: DesignSpec,
    param: str,
    values: Any,
    client: Any = None,
    progress: Callable[[float], None] | None = None,
) -> Sweep:
    """The verified design of ``spec`` at every value of ``param``.

    Parameters
    ----------
    spec : DesignSpec
        The base design; each point is ``apply_param(spec, param, value)``.
    param : str
        A sweepable field (``parse_param``).
    values : sequence of float
        The grid (at most ``MAX_POINTS``); all are checked before any work.
    client : distributed.Client, optional
        Runs one task per point. Default ``tsstudio.cluster.current()``; None
        there too: the points run here, one after the other.
    progress : callable, optional
        Receives the finished fraction as points complete (0 < f <= 1).

    Returns
    -------
    Sweep
        Points in the order of ``values``. A failing point is a row with its
        error (``verdict`` "infeasible" or "error"), not an exception.

    Raises
    ------
    SpecError
        A bad name or value, before anything runs.
    """
    from tsstudio import cluster

    vals = [float(v) for v in np.atleast_1d(np.asarray(values, dtype=float))]
    if not 1 <= len(vals) <= MAX_POINTS:
        raise SpecError(f"{param}: {len(vals)} points; must be in [1, {MAX_POINTS}]")
    specs = [apply_param(spec, param, v) for v in vals]
    client = client if client is not None else cluster.current()
    t0 = time.perf_counter()
    points: list[SweepPoint | None] = [None] * len(vals)
    if client is None:
        for k, (s, v) in enumerate(zip(specs, vals, strict=True)):
            points[k] = _point(s, v)
            if progress is not None:
                progress((k + 1) / len(vals))
    else:
        from distributed import as_completed

        # a point fans its Monte-Carlo batch out only while there are idle
        # threads; inside a cluster.batch_on block the points go to its workers
        only = cluster.batch_workers()
        pin = cluster.placed_on(only)
        fan_out = len(vals) < (len(only) if only else cluster.worker_count(client))
        futures = {
            client.submit(_point, s, v, fan_out, pure=False, **pin): k
            for k, (s, v) in enumerate(zip(specs, vals, strict=True))
        }
        for done, fut in enumerate(as_completed(list(futures), loop=client.loop), 1):
            k = futures[fut]
            try:
                points[k] = fut.result()
            except Exception as err:  # noqa: BLE001 - a lost worker: the row says so
                points[k] = SweepPoint(
                    vals[k], math.nan, math.nan, "error", math.nan,
                    f"{type(err).__name__}: {err}",
                )
            if progress is not None:
                progress(done / len(vals))
    return Sweep(
        param=param,
        points=tuple(p for p in points if p is not None),
        wall_s=time.perf_counter() - t0,
    )
