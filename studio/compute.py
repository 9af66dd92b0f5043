"""The compute side of one studio session: every long job and the numbers the GUI
shows.

``Compute(session)`` runs the synthesis (with the Monte-Carlo paths for the
scene), a simulation, a set-point run and a bundle export, each as a job of its own
``JobRunner`` (the GUI never freezes): the ``start_*`` methods check their input at
once (a SpecError names the field and changes nothing), then submit the work;
the job reports ``progress(phase, fraction)``, can be cancelled at its next
checkpoint, and its result is kept in the Session and handed to ``on_done``
(or its error, Cancelled included, to ``on_error``). One job runs at a time per
session: starting another while one runs raises ``Busy``.

With a dask client (``Compute(session, cluster=client, gate=gate)``, the
studio's LocalCluster or ``--scheduler``), the whole synthesis job (design,
verification, the scene's paths) runs as one task in a worker process, never in
the server's threads: ``gate`` (a ``FairGate`` shared by every session) admits
one job per worker process, first come first served; the worker's progress and
its solved design (for the DA mesh before the verification) come back through a
``distributed.Queue``, Cancel sets a ``distributed.Event`` that the worker's
progress checks (it stops at its next checkpoint) and the result is discarded.
Without a client the jobs run in the session's thread, as before. With
``shared`` (the studio's ``Shared``), a single design whose spec equals one in
flight in any session joins that job: it is computed once and every session
gets its stages and its result (a class pressing Run on the same preset).

The arithmetic the panels must not do lives here too: initial states on the DA,
V/η along a trace, the input rate for the plots, the equilibrium coordinates of
the Governor panel. Plain Python, no viser.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import pickle
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tsstudio.arrays import Array
from tsstudio.ellipsoid import boundary_samples, level_values
from tsstudio.errors import SpecError
from tsstudio.jobs import Cancelled, FairGate, Job, JobRunner, Progress, Shared
from tsstudio.presets import get_preset
from tsstudio.session import MCPaths, Session, synthesis_takes_rules
from tsstudio.setpoint.scenario import Scenario, run_scenario, summarize
from tsstudio.sim.integrate import plant_step, simulate, simulate_batch, stable_step
from tsstudio.sim.trace import Trace
from tsstudio.synthesis.design import Design, DesignSpec, Proof
from tsstudio.synthesis.pipeline import synthesize
from tsstudio.synthesis.verify import MC_SPAN

__all__ = [
    "STARTS",
    "AccRun",
    "Stages",
    "Bundle",
    "Compute",
    "DesignRun",
    "Lanes",
    "LevelRow",
    "active_levels",
    "columns",
    "level_rows",
    "unbridged_switches",
    "representative",
    "synthesize_any",
    "thin",
    "SetPointAxis",
    "SetPointRun",
    "SweepPlot",
    "TracePlots",
    "VERDICTS",
    "checks_job",
    "design_job",
    "proof_job",
    "scene_paths",
    "spec_key",
    "sweep_plot",
    "WORKER_NICE",
    "CHECKS_NICE",
    "warm_worker",
]

STARTS = ("inside", "boundary", "outside", "typed")
"""Kinds of initial state: level 0.5, 1 and 1.5 of the DA, or typed values."""

_LEVELS = {"inside": 0.5, "boundary": 1.0, "outside": 1.5}

Done = Callable[[Any], None]
Failed = Callable[[BaseException], None]

_nothing = contextlib.nullcontext

PROGRESS_HZ = 5.0
"""Most progress messages per second a worker sends for one job."""
CANCEL_POLL_S = 0.2
"""Seconds between a worker's looks at its job's Cancel."""


@dataclass(frozen=True, slots=True)
class DesignRun:
    """What a synthesis job computed, and where."""

    design: Design
    paths: MCPaths
    pid: int
    """The process that computed it (a worker's, or the server's)."""
    worker: str
    """The dask worker's address, or "" (the server's own thread)."""
    switched: Any | None = None
    """The nested / switched design (``levels``), with ``design`` its outermost."""


@dataclass(frozen=True, slots=True)
class Stages:
    """What a synthesis job tells before it ends, in this order (each on the
    job's thread; a nested or switched design tells none of them).

    ``solved``: the design as soon as its LMIs are solved (the DA can be drawn);
    ``proof``: the design and the proof half of its verification
    (``verify.prove``), before the sampled checks (a proof's verdict can show
    at once); ``verified``: the verified design, before the scene's paths.
    """

    solved: Callable[[Design], None] | None = None
    proof: Callable[[Design, Proof], None] | None = None
    verified: Callable[[Design], None] | None = None


@dataclass(frozen=True, slots=True)
class LevelRow:
    """One level of a nested design (Alg. 4.2.1) or one Lyapunov function of a
    switched design (Thm 4.3.1), as the scene and the badges show it:
    {x : x^T P x <= eta} on the states ``state_names``."""

    name: str
    P: Array
    eta: float
    verdict: str | None
    alpha: float
    det_Q: float
    state_names: tuple[str, ...]
    design: Design
    """A full Design of the level (for a Lyapunov function: its first member's)."""
    members: str = ""
    """The controllers a Lyapunov function is common to ("C1, C2"), or ""."""


def _verdict(d: Design) -> str | None:
    return None if d.verification is None else d.verification.verdict


def unbridged_switches(results: dict[tuple[int, int], Any], names: Any) -> list[str]:
    """The switches of a smoothed nested run whose bridge (Thm 5.2.1) was not
    found (``bridged_smoothing(strict=False)``'s results): each a plain ramp
    (5.4) without the guarantee, named "q = 2 → q = 1 (status, margin)"."""
    out = []
    for (a, b), res in sorted(results.items()):
        if not res.ok:
            out.append(
                f"{names[a]} → {names[b]} ({res.status}, margin {res.margin:.3g})"
            )
    return out


def level_rows(switched: Any) -> tuple[LevelRow, ...]:
    """The levels of a nested design (index 0 = innermost, q = 1), or the
    Lyapunov functions V1, V2, ... of a switched design (Table 7.1).

    Names: "q = 1 (α = 3)" for a nested level, the Lyapunov function's name else.
    """
    if switched is None:
        return ()
    lyap = getattr(switched, "lyapunov", None)
    if lyap is not None:
        ctrl = switched.spec.controllers
        return tuple(
            LevelRow(
                name=lv.name,
                P=lv.P,
                eta=float(lv.eta),
                verdict=lv.verdict,
                alpha=float(lv.alpha),
                det_Q=float(lv.det_Q),
                state_names=tuple(lv.designs[0].state_names),
                design=lv.designs[0],
                members=", ".join(ctrl[j].name for j in lv.controllers),
            )
            for lv in lyap
            if lv.designs
        )
    return tuple(
        LevelRow(
            name=f"q = {q + 1} (α = {d.alpha:g})",
            P=d.P,
            eta=float(d.eta),
            verdict=_verdict(d),
            alpha=float(d.alpha),
            det_Q=float(d.det_Q),
            state_names=tuple(d.state_names),
            design=d,
        )
        for q, d in enumerate(switched.levels)
    )


def representative(switched: Any) -> Design:
    """The Design the single-design panels show of a nested / switched design:
    the outermost level, or the first member of the largest Lyapunov function
    on the plant's own states (one with an integrator state has more)."""
    rows = level_rows(switched)
    if getattr(switched, "lyapunov", None) is None:
        return rows[-1].design
    n = min(len(r.state_names) for r in rows)
    own = [r for r in rows if len(r.state_names) == n]
    return max(own, key=lambda r: r.det_Q).design


def columns(names: tuple[str, ...], of: tuple[str, ...]) -> Array | None:
    """Indices of the states ``of`` among ``names`` (None: one is missing)."""
    try:
        return np.array([names.index(n) for n in of], dtype=int)
    except ValueError:
        return None


def synthesize_any(
    spec: DesignSpec,
    structured: Any | None,
    progress: Progress | None = None,
    stages: Stages = Stages(),
) -> tuple[Design, Any | None]:
    """Synthesise ``spec``, or the nested / switched spec around it.

    With ``structured`` (a NestedSpec or SwitchedSpec), its ``outer`` is
    replaced by ``spec`` (the settings the panels edited) and the whole is
    synthesised (``tsstudio.api.synthesize`` dispatches on the type); the
    returned Design is the outermost level (what the single-design panels show).

    Returns
    -------
    (Design, switched or None)
    """
    if structured is None:
        design = synthesize(
            spec, progress=progress, on_solved=stages.solved, on_proof=stages.proof
        )
        if stages.verified is not None:
            stages.verified(design)
        return design, None
    import dataclasses

    key = "outer" if hasattr(structured, "outer") else "base"
    full = (
        structured
        if getattr(structured, key) is spec
        else dataclasses.replace(structured, **{key: spec})
    )
    result = _synthesize_structured(full, progress)
    return representative(result), result


def _synthesize_structured(spec: Any, progress: Progress | None) -> Any:
    from tsstudio.synthesis import nested

    if isinstance(spec, nested.NestedSpec):
        return nested.synthesize_nested(spec, progress=progress)
    from tsstudio.synthesis import switched

    return switched.synthesize_switched(spec, progress=progress)


def active_levels(trace: Trace, switched: Any | None) -> Array | None:
    """The active level per sample: ``trace.mode``, else (a nested design, no
    recorded mode) the innermost level containing x (Prop. 4.2.1); None
    without levels. -1: in none."""
    mode = getattr(trace, "mode", None)
    if mode is not None:
        return np.asarray(mode, dtype=int)
    rows = level_rows(switched)
    if not rows or getattr(switched, "lyapunov", None) is not None:
        return None
    from tsstudio.setpoint.switching import innermost

    P = np.stack([r.P for r in rows])
    eta = np.array([r.eta for r in rows])
    cols = columns(tuple(trace.state_names), rows[0].state_names)
    x = trace.x if cols is None else trace.x[:, cols]
    return np.asarray(innermost(P, eta, x), dtype=int)


def scene_paths(
    design: Design,
    progress: Progress | None = None,
    count: int = 40,
    t_end: float = 6.0,
) -> MCPaths:
    """A few Monte-Carlo paths from near the DA boundary, recorded for the scene.

    Parameters
    ----------
    design : Design
    progress : callable, optional
        Reports the phase "paths for the scene"; raising cancels.
    count : int
        Number of runs, from level 0.98 eta.
    t_end : float
        Length of each run, s.

    Returns
    -------
    MCPaths
        States about every 50 ms, and whether each run stayed in the DA.
    """
    if progress is not None:
        progress("paths for the scene", 0.0)
    rng = np.random.default_rng(design.spec.seed + 7)
    loop = design.loop
    x0 = boundary_samples(design.P, 0.98 * design.eta, 4 * count, rng)
    if loop.tau is not None:
        x0 = x0[np.all(np.abs(x0[:, loop.n :]) <= loop.u_max, axis=1)]
    x0 = x0[:count]
    # with an actuator (3.10) the verification's integrator: exact at the plant's
    # step, so the same continuous loop costs ~10x less than RK4 at 1 ms
    exact = loop.tau is not None
    A, B = design.model.A, design.model.B
    dt = plant_step(loop, A, B) if exact else stable_step(loop, A, B)
    every = max(1, int(round(0.05 / dt)))
    rec: list[Array] = []

    def observe(t: float, x: Array, xdot: Array | None) -> bool:
        rec.append(x.copy())
        return False

    w = loop.sample_weights(len(x0), rng)  # a vertex plant: weights on its groups
    simulate_batch(
        loop,
        x0,
        t_end,
        dt,
        w=w,
        observe=observe,
        every=every,
        method="exact-actuator" if exact else "rk4",
        weight=design.P if exact else None,
        span=MC_SPAN if exact else 1,
    )
    X = np.array(rec)
    V = level_values(design.P, X.reshape(-1, X.shape[-1])).reshape(X.shape[:2])
    ok = np.all(design.eta * (1 + 1e-6) >= V, axis=0)
    return MCPaths(X, ok)


def design_job(
    spec: DesignSpec,
    channel: str,
    stop: str,
    fan_out: bool = True,
    structured: Any | None = None,
    batch: tuple[str, ...] | None = None,
) -> bytes:
    """The whole synthesis job in a dask worker (a task's body).

    Synthesises and verifies ``spec`` and records the scene's paths (with
    ``fan_out`` the verification's batches spread over the cluster's idle
    workers, ``batch`` of them if given, else they stay in this worker: another
    job holds the others); sends ("progress", phase, fraction) at most
    ``PROGRESS_HZ`` a second and the ``Stages`` messages ("solved", "proof",
    "verified" with their cloudpickled arguments) to the ``distributed.Queue``
    ``channel``; raises Cancelled at a checkpoint once the ``distributed.Event``
    ``stop`` is set.

    Returns
    -------
    bytes
        A cloudpickled DesignRun (a Design holds closures of its model that the
        plain pickle refuses).
    """
    from distributed import get_worker

    progress, stages, pickled = _worker_channel(channel, stop)
    with _batch_scope(fan_out, batch):
        design, result = synthesize_any(spec, structured, progress, stages)
        paths = scene_paths(design, progress)
    return pickled(
        DesignRun(design, paths, os.getpid(), str(get_worker().address), result)
    )


def proof_job(spec: DesignSpec, channel: str, stop: str) -> bytes:
    """A single design's first stage in a dask worker (a task's body): solve
    (``pipeline.solved``) and prove (``verify.prove``), telling "solved" and
    "proof" as ``design_job`` does. Short: the studio runs it on its proof lane
    (``Lanes``) at once, whatever other jobs run.

    Returns
    -------
    bytes
        The cloudpickled (Design, Proof) for ``checks_job``.
    """
    from tsstudio.synthesis import pipeline
    from tsstudio.synthesis import verify as verify_mod

    progress, stages, pickled = _worker_channel(channel, stop)
    design = pipeline.solved(spec, progress=progress)
    stages.solved(design)  # type: ignore[misc]
    proof = verify_mod.prove(design, design.synthesis, progress)  # type: ignore[arg-type]
    stages.proof(design, proof)  # type: ignore[misc]
    return pickled((design, proof))


def checks_job(proved: bytes, channel: str, stop: str) -> bytes:
    """A single design's second stage in a dask worker (a task's body): the
    sampled checks of ``proof_job``'s design (its proof is not made again,
    ``pipeline.verified``; the proof of a level the repair loop lowers is told
    as "proof"), "verified" told, then the scene's paths, all in this worker
    (spread over the lane, a part would wait behind a job that came in
    meanwhile, and halves cost nearly what the whole does: docs §14.8-§14.9).

    Returns
    -------
    bytes
        A cloudpickled DesignRun.
    """
    from distributed import get_worker

    from tsstudio import cluster
    from tsstudio.synthesis import pipeline

    progress, stages, pickled = _worker_channel(channel, stop)
    design, proof = pickle.loads(proved)
    with cluster.use(None):
        design = pipeline.verified(design, progress, stages.proof, proof=proof)
        stages.verified(design)  # type: ignore[misc]
        paths = scene_paths(design, progress)
    return pickled(DesignRun(design, paths, os.getpid(), str(get_worker().address)))


def spec_key(spec: DesignSpec) -> str | None:
    """A digest of everything in ``spec`` (equal specs, equal digests: the same
    design, verdict and paths, the seed included), or None if it does not
    pickle."""
    try:
        data = pickle.dumps(spec, protocol=5)
    except Exception:  # noqa: BLE001 - no digest: the job is not shared
        return None
    return hashlib.sha256(data).hexdigest()


def _teller(tell: Callable[[str, tuple], None], kind: str) -> Callable[..., None]:
    return lambda *args: tell(kind, args)


def _batch_scope(
    fan_out: bool, batch: tuple[str, ...] | None
) -> contextlib.AbstractContextManager[Any]:
    """Where a job's batch parts go: the cluster (``batch``'s workers if given)
    with ``fan_out``, else this worker."""
    from tsstudio import cluster

    if not fan_out:
        return cluster.use(None)
    return cluster.batch_on(batch) if batch is not None else contextlib.nullcontext()


def _worker_channel(
    channel: str, stop: str
) -> tuple[Progress, Stages, Callable[[Any], bytes]]:
    """A worker task's progress (Cancel checked every ``CANCEL_POLL_S``,
    messages at most ``PROGRESS_HZ`` a second), its Stages messages, and
    cloudpickle's dumps (a Design holds closures the plain pickle refuses)."""
    import cloudpickle
    from distributed import Event, Queue, get_client

    client = get_client()
    queue = Queue(channel, client=client)
    halt = Event(stop, client=client)
    state = {"sent": 0.0, "phase": "", "checked": time.monotonic()}

    def progress(phase: str, frac: float) -> None:
        now = time.monotonic()
        if now - state["checked"] >= CANCEL_POLL_S:
            state["checked"] = now
            if halt.is_set():
                raise Cancelled("synthesis")
        if phase != state["phase"] or now - state["sent"] >= 1.0 / PROGRESS_HZ:
            state["sent"], state["phase"] = now, phase
            queue.put(("progress", phase, float(frac)))

    def tell(kind: str) -> Callable[..., None]:
        return lambda *what: queue.put((kind, cloudpickle.dumps(what)))

    stages = Stages(tell("solved"), tell("proof"), tell("verified"))
    return progress, stages, cloudpickle.dumps


@dataclass(frozen=True, slots=True)
class Lanes:
    """The studio's LocalCluster in two lanes (a short job need not wait behind
    a long one): ``proof`` runs each single design's first stage
    (``proof_job``: solve and prove, a fraction of a second for the presets
    without a UoD search or a box proof) as soon as it is asked for;
    ``checks`` runs the sampled checks and the scene's paths (``checks_job``,
    seconds), every other job (nested and switched designs, sweep points) and
    their batch parts, one job per worker, first come first served (the
    FairGate).

    The lanes hold worker *names* (a LocalCluster's 0, 1, ...), which a worker
    keeps when its nanny restarts it on another port; ``where`` gives their
    current addresses, and tasks are submitted with other workers allowed, so
    a lane without a live worker never leaves a task waiting for it.
    """

    proof: tuple[str, ...]
    checks: tuple[str, ...]

    @classmethod
    def split(cls, names: list[object], checks: int) -> Lanes:
        """The first ``checks`` of the sorted worker ``names`` check, the rest
        prove (ValueError unless both lanes get a worker)."""
        named = sorted(str(n) for n in names)
        if not 0 < checks < len(named):
            raise ValueError(
                f"lanes: {len(named)} workers cannot give {checks} to the checks "
                "and at least one to the proofs"
            )
        return cls(proof=tuple(named[checks:]), checks=tuple(named[:checks]))

    def where(self, client: Any, lane: str) -> list[str]:
        """The current addresses of lane ``lane``'s ("proof" / "checks") live
        workers (may be empty)."""
        names = set(getattr(self, lane))
        try:
            workers = client.scheduler_info(n_workers=-1).get("workers", {})
        except Exception:  # noqa: BLE001 - a closing client: no pinning
            return []
        return sorted(a for a, w in workers.items() if str(w.get("name")) in names)

    def pin(self, client: Any, lane: str) -> dict[str, Any]:
        """``client.submit`` keywords that put a task on lane ``lane`` (other
        workers allowed where the lane has none alive)."""
        from tsstudio import cluster

        return cluster.placed_on(self.where(client, lane))


@dataclass(frozen=True, slots=True)
class AccRun:
    """A finished car-distance run (Sec. 7.3): its trace and comfort figures."""

    kind: str
    """"automaton" or "rfs"."""
    trace: Trace
    stats: Any
    """``tsstudio.plants.acc.AccStats``: max |v_r'|, jumps, epsilon-region."""


@dataclass(frozen=True, slots=True)
class SetPointRun:
    """A finished set-point run: its trace and ``summarize``'s figures."""

    trace: Trace
    summary: dict[str, Any]


@dataclass(frozen=True, slots=True)
class Bundle:
    """An exported bundle, zipped for a download."""

    filename: str
    """"<project>-bundle.zip"."""
    data: bytes
    """The zip file; its entries are under "bundle/"."""


@dataclass(frozen=True, slots=True)
class SetPointAxis:
    """One coordinate z_k of the equilibria x* = N z, as the state it moves most."""

    name: str
    """State name (the largest entry of column k of N)."""
    unit: str
    """That state's SI unit."""
    scale: float
    """N[i, k]: the state's value per unit of z_k."""
    value: float
    """The scenario's desired value of that state (SI), or 0."""


@dataclass(frozen=True, slots=True)
class TracePlots:
    """What the time plots show of a trace, in SI units (the panel converts)."""

    t: Array
    """(K,) s."""
    states: Array
    """(K, n) the plant states (the actuator state is the input u)."""
    names: tuple[str, ...]
    """(n,) their names."""
    units: tuple[str, ...]
    """(n,) their SI units."""
    u: Array
    """(K,) the plant input u (first channel)."""
    v: Array
    """(K,) the controller's command (first channel)."""
    udot: Array
    """(K,) du/dt along the recorded trace."""
    u_upper: Array
    """(K,) +u_max, the input amplitude limit (a line in the plot)."""
    u_lower: Array
    """(K,) -u_max."""
    input_unit: str
    level: Array
    """(K,) V(x - x_t*) / eta."""
    c: Array | None
    """(K,) GINA's c(t), with a governor."""
    mode: Array | None = None
    """(K,) int, the active controller / level per sample (switched runs)."""
    blend: Array | None = None
    """(K, ζ) the weights applied (smoothing ramps, RFS weights)."""
    mode_names: tuple[str, ...] = ()
    """(ζ,) names of the controllers / levels."""
    active_level: Array | None = None
    """(K,) the active Lyapunov function where it is not the mode (exp. III)."""
    level_names: tuple[str, ...] = ()
    """Names of the levels / Lyapunov functions."""


def warm_worker(preset: str = "pendulum/exp-1", nice: int = 0) -> int:
    """On a worker: lower its CPU priority by ``nice`` (every thread, and so the
    threads it starts later), then solve a preset's LMIs once (no verification),
    so that a client's first synthesis does not pay for the imports and first
    calls. The studio's own LocalCluster runs at ``WORKER_NICE``: the server's
    threads and the browsers answer first, the jobs take the rest of the cores.

    Returns the worker's pid.
    """
    if nice > 0:
        _lower_priority(nice)
    synthesize(get_preset(preset).spec, verify=False)
    return os.getpid()


WORKER_NICE = 5
"""Niceness of the studio's local worker processes (0: as the server's)."""
CHECKS_NICE = 5
"""How much nicer than ``WORKER_NICE`` the checks lane runs (``Lanes``)."""


def _lower_priority(nice: int) -> None:
    """Linux keeps a niceness per thread: set it on each of this process's."""
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:  # not Linux: the calling thread (the process elsewhere)
        with contextlib.suppress(OSError):
            os.nice(nice)
        return
    for tid in tids:
        with contextlib.suppress(OSError):
            cur = os.getpriority(os.PRIO_PROCESS, tid)
            os.setpriority(os.PRIO_PROCESS, tid, max(cur, min(19, nice)))


VERDICTS = ("certified", "sample-backed", "refuted")
"""The verdicts a sweep plot has a series for, in the legend's order."""


@dataclass(frozen=True, slots=True)
class SweepPlot:
    """What the sweep plot shows: det Q against the swept value, by verdict."""

    x: Array
    """(K,) the swept values, ascending."""
    det_q: tuple[Array, ...]
    """One (K,) series per ``VERDICTS`` entry: det Q where the point has that
    verdict, NaN elsewhere (no mark)."""
    x_range: tuple[float, float]
    y_range: tuple[float, float]
    points: tuple[Any, ...]
    """The SweepPoints in the order of ``x``."""


def sweep_plot(sweep: Any) -> SweepPlot:
    """The series of a sweep's plot (a ``tsstudio.synthesis.sweep.Sweep``)."""
    pts = tuple(sorted(sweep.points, key=lambda p: p.value))
    x = np.array([p.value for p in pts], dtype=float)
    dq = np.array(
        [p.det_Q if p.design is not None else np.nan for p in pts], dtype=float
    )
    series = tuple(
        np.where(np.array([p.verdict == v for p in pts], dtype=bool), dq, np.nan)
        for v in VERDICTS
    )
    finite = dq[np.isfinite(dq)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0, 1)
    pad_y = 0.08 * (hi - lo) if hi > lo else 0.1 * max(abs(hi), 1e-12)
    pad_x = 0.05 * float(x[-1] - x[0]) if len(x) > 1 and x[-1] > x[0] else 0.5
    return SweepPlot(
        x=x,
        det_q=series,
        x_range=(float(x[0]) - pad_x, float(x[-1]) + pad_x),
        y_range=(lo - pad_y, hi + pad_y),
        points=pts,
    )


def thin(trace: Trace, points: int) -> Trace:
    """At most ``points`` samples of ``trace``, evenly spaced, the last kept
    (every per-sample array is sliced; events and switches stay whole)."""
    import dataclasses

    k = len(trace.t)
    if k <= points:
        return trace
    idx = np.unique(np.linspace(0, k - 1, points).round().astype(int))
    changes = {}
    for f in dataclasses.fields(trace):
        v = getattr(trace, f.name)
        if isinstance(v, np.ndarray) and v.ndim >= 1 and v.shape[0] == k:
            changes[f.name] = v[idx]
    return dataclasses.replace(trace, **changes)


class Compute:
    """The long work of one Session, through its own job runner."""

    def __init__(
        self,
        session: Session,
        cluster: Any | None = None,
        gate: FairGate | None = None,
        lanes: Lanes | None = None,
        shared: Shared | None = None,
    ) -> None:
        self.session = session
        self.jobs = JobRunner()
        self.cluster = cluster
        """A ``distributed.Client`` that runs the synthesis jobs, or None (threads)."""
        self.gate = gate
        """Shared by the studio's sessions: one job per worker process, FIFO."""
        self.lanes = lanes
        """The cluster's proof and checks lanes (``Lanes``), or None: one task
        per job, anywhere."""
        self.shared = shared
        """Shared by the studio's sessions: a single design whose spec equals
        one in flight joins that job (``Shared``), or None: every job its own."""
        self.last_run: DesignRun | None = None
        """Where the last synthesis of this session was computed."""
        self.last_sweep: Any | None = None
        """The last finished sweep (a ``tsstudio.synthesis.sweep.Sweep``)."""
        self.sweep_param: str | None = None
        """Its parameter text ("alpha=0.5:4:8")."""

    # -- synthesis -----------------------------------------------------------------
    def start_synthesis(
        self,
        on_progress: Progress | None = None,
        on_solved: Callable[[Design], None] | None = None,
        on_done: Done | None = None,
        on_error: Failed | None = None,
        on_proof: Callable[[Design, Proof], None] | None = None,
        on_verified: Callable[[Design], None] | None = None,
    ) -> Job:
        """Synthesise and verify the session's spec as a job.

        ``on_solved`` gets the design as soon as the LMIs are solved (the studio
        shows the DA at once), ``on_proof`` the proof half of its verification
        before the sampled checks, ``on_verified`` the verified design before the
        scene's paths, ``on_done`` the verified design once the job has ended
        (see ``Stages``).
        """
        stages = Stages(on_solved, on_proof, on_verified)
        return self.jobs.submit(
            "synthesis",
            lambda progress: self.run_design(progress, stages),
            on_progress=on_progress,
            on_done=on_done,
            on_error=on_error,
            exclusive=True,
        )

    def run_design(
        self,
        progress: Progress | None = None,
        stages: Stages = Stages(),
    ) -> Design:
        """Synthesise, verify and record paths for the current spec (a job's body).

        The design is kept in the session unless the settings changed meanwhile.
        """
        with self.session.lock:
            spec = self.session.spec
            structured = self.session.structured
            rules = self.session.rule_base
        if rules is not None and synthesis_takes_rules(structured):
            import dataclasses

            structured = dataclasses.replace(structured, rule_base=rules)
        shared = self.shared if structured is None else None
        key = None if shared is None else spec_key(spec)
        if self.cluster is None:
            design, result = synthesize_any(spec, structured, progress, stages)
            paths = scene_paths(design, progress)
            run = DesignRun(design, paths, os.getpid(), "", result)
        elif shared is not None and key is not None:

            def relay(kind: str, args: tuple) -> None:
                tell = getattr(stages, kind)
                if tell is not None:
                    tell(*args)

            def work(say: Progress, tell: Callable[[str, tuple], None]) -> DesignRun:
                kinds = ("solved", "proof", "verified")
                told = Stages(*(_teller(tell, k) for k in kinds))
                return self._on_worker(spec, say, told)

            run = shared.run(("design", key), work, progress, relay)
        else:
            run = self._on_worker(spec, progress, stages, structured)
        self.last_run = run
        self.session.accept_design(spec, run.design, run.paths, run.switched)
        return run.design

    def _on_worker(
        self,
        spec: DesignSpec,
        progress: Progress | None,
        stages: Stages,
        structured: Any | None = None,
    ) -> DesignRun:
        """The job on the cluster, its progress and ``Stages`` relayed: with
        ``lanes`` a single design's ``proof_job`` on the proof lane at once, then
        its ``checks_job`` on the checks lane through the gate; else the whole
        ``design_job`` through the gate."""
        from distributed import Event, Queue

        say = progress if progress is not None else (lambda phase, frac: None)
        client = self.cluster
        tag = uuid.uuid4().hex
        queue = Queue(f"tsstudio-progress-{tag}", client=client)
        halt = Event(f"tsstudio-cancel-{tag}", client=client)
        last = ["waiting for a worker", 0.0]

        def queued(ahead: int, what: str = "", frac: float = 0.0) -> None:
            text = (
                f"{what}waiting for a worker ({ahead} job(s) ahead)"
                if ahead
                else f"{what}waiting for a free worker"
            )
            say(text, frac)

        def checks_queued(ahead: int) -> None:
            queued(ahead, "sampled checks: ", 0.6)

        def relay(msg: tuple) -> None:
            if msg[0] == "progress":
                last[0], last[1] = msg[1], msg[2]
                say(msg[1], msg[2])
            elif msg[0] in ("solved", "proof", "verified"):
                tell = getattr(stages, msg[0])
                if tell is not None:
                    tell(*pickle.loads(msg[1]))

        def drain(wait_s: float) -> bool:
            try:
                msgs = [queue.get(timeout=wait_s)]
            except TimeoutError:
                return False
            msgs += queue.get(batch=True)
            for m in msgs:
                relay(m)
            return True

        def run(fut: Any) -> Any:
            """Relay ``fut``'s messages until it is done; its result. Cancel (or
            any error here) stops the worker at its next checkpoint."""
            try:
                while not fut.done():
                    drain(0.1)
                    say(last[0], last[1])  # raises Cancelled once cancelled
                while drain(0.0):
                    pass
                return fut.result()
            except BaseException:
                halt.set()
                fut.cancel()
                raise

        gate, lanes = self.gate, self.lanes
        try:
            if lanes is not None and structured is None:
                # the proof lane at once (no gate: seconds of other jobs do not
                # hold up a fraction of a second of this one), then the checks
                # lane, first come first served
                say("sent to a worker", 0.0)
                proved = client.submit(
                    proof_job,
                    spec,
                    queue.name,
                    halt.name,
                    pure=False,
                    key=f"tsstudio-proof-{tag}",
                    **lanes.pin(client, "proof"),
                )
                run(proved)
                last[0], last[1] = "sampled checks: waiting for a worker", 0.6
                with gate.slot(checks_queued) if gate is not None else _nothing():
                    last[0] = "sampled checks sent to a worker"
                    say(last[0], last[1])
                    data = run(
                        client.submit(
                            checks_job,
                            proved,
                            queue.name,
                            halt.name,
                            pure=False,
                            key=f"tsstudio-checks-{tag}",
                            **lanes.pin(client, "checks"),
                        )
                    )
            else:
                with gate.slot(queued) if gate is not None else _nothing():
                    say("sent to a worker", 0.0)
                    # alone on the cluster: the batches may use every worker;
                    # else one job per worker process (no worker runs two jobs'
                    # work at once)
                    alone = gate is None or (gate.running == 1 and gate.waiting == 0)
                    # with lanes (a nested or switched design): on the checks
                    # lane, its batch parts too, the proof lane kept free
                    pin = {} if lanes is None else lanes.pin(client, "checks")
                    data = run(
                        client.submit(
                            design_job,
                            spec,
                            queue.name,
                            halt.name,
                            alone,
                            structured,
                            pin.get("workers"),
                            pure=False,
                            key=f"tsstudio-synthesis-{tag}",
                            **pin,
                        )
                    )
        finally:
            with contextlib.suppress(Exception):  # a closing client
                queue.close()
        return pickle.loads(data)

    def mc_paths(
        self,
        design: Design,
        progress: Progress | None = None,
        count: int = 40,
        t_end: float = 6.0,
    ) -> MCPaths:
        """The scene's Monte-Carlo paths of ``design`` (see ``scene_paths``)."""
        return scene_paths(design, progress, count, t_end)

    # -- sweep -----------------------------------------------------------------------
    def start_sweep(
        self,
        param: str,
        on_progress: Progress | None = None,
        on_done: Done | None = None,
        on_error: Failed | None = None,
    ) -> Job:
        """A sweep of the session's spec over ``param`` ("alpha=0.5:4:8") as a job.

        The text is checked at once (SpecError naming it); each point is a design
        with its verification, on the cluster's workers when there is one.
        ``on_done`` gets the Sweep (also kept as ``last_sweep``).
        """
        from tsstudio.synthesis.sweep import parse_param

        with self.session.lock:
            spec = self.session.spec
        name, values = parse_param(param, spec)  # SpecError naming the field
        return self.jobs.submit(
            "sweep",
            lambda progress: self._sweep(spec, param, name, values, progress),
            on_progress=on_progress,
            on_done=on_done,
            on_error=on_error,
            exclusive=True,
        )

    def _sweep(
        self,
        spec: DesignSpec,
        text: str,
        name: str,
        values: Any,
        progress: Progress,
    ) -> Any:
        from tsstudio import cluster
        from tsstudio.synthesis.sweep import run_sweep

        gate, lanes = self.gate, self.lanes
        # with lanes the points go to the checks lane (the proof lane kept free)
        checks = () if lanes is None else tuple(lanes.where(self.cluster, "checks"))
        with (
            gate.slot(lambda ahead: progress("waiting for a worker", 0.0))
            if (gate is not None)
            else _nothing()
        ), cluster.batch_on(checks or None):
            progress("designs", 0.0)
            sw = run_sweep(
                spec,
                name,
                values,
                client=self.cluster,
                progress=lambda frac: progress("designs", frac),
            )
        self.last_sweep, self.sweep_param = sw, text
        return sw

    def start_load(
        self,
        design: Design,
        on_progress: Progress | None = None,
        on_done: Done | None = None,
        on_error: Failed | None = None,
    ) -> Job:
        """Make a sweep point's design the session's, as a job.

        A sweep's designs come back without their closed loop and model (they do
        not serialise cheaply); the job solves the point's LMIs again (no
        verification: the point's verdict, level and det Q are kept) to rebuild
        them, records the scene's paths, and hands the design to ``on_done``.
        """
        if design.spec.plant != self.session.spec.plant:
            raise SpecError(
                f"load design: it is of plant {design.spec.plant!r}, "
                f"the project's is {self.session.spec.plant!r}"
            )
        return self.jobs.submit(
            "synthesis",
            lambda progress: self._load(design, progress),
            on_progress=on_progress,
            on_done=on_done,
            on_error=on_error,
            exclusive=True,
        )

    def _load(self, light: Design, progress: Progress) -> Design:
        import dataclasses

        d = light
        if light.loop is None or light.model is None:
            progress("rebuilding the closed loop", 0.2)
            full = synthesize(light.spec, verify=False)
            d = dataclasses.replace(
                light, loop=full.loop, model=full.model, synthesis=full.synthesis
            )
        paths = scene_paths(d, progress)
        progress("done", 1.0)
        self.session.load_design(d, paths)
        return d

    # -- simulation ------------------------------------------------------------------
    def _design(self, what: str) -> Design:
        with self.session.lock:
            d = self.session.design
        if d is None:
            raise SpecError(f"{what}: run the synthesis first (no design yet)")
        return d

    def initial_state(
        self, kind: str, typed: list[float] | None = None, seed: int = 0
    ) -> Array:
        """A start point: "inside" (level 0.5), "boundary", "outside" (1.5), "typed".

        Parameters
        ----------
        kind : str
            One of ``STARTS``.
        typed : list of float, optional
            The state (SI units, the loop's order) for ``kind="typed"``.
        seed : int
            Seed of the sampled point on the level set.

        Returns
        -------
        x0 : (n_hat,) float
        """
        d = self._design("simulate")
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
        if kind not in _LEVELS:
            raise SpecError(
                f"simulate.start = {kind!r}: use inside, boundary, outside, typed"
            )
        rng = np.random.default_rng(seed)
        cand = boundary_samples(d.P, _LEVELS[kind] * d.eta, 200, rng)
        loop = d.loop
        if loop.tau is not None:
            ok = np.all(np.abs(cand[:, loop.n :]) <= loop.u_max, axis=1)
            cand = cand[ok] if ok.any() else cand
        return cand[0]

    def start_simulation(
        self,
        x0: Array,
        t_end: float = 5.0,
        fps: int = 30,
        on_progress: Progress | None = None,
        on_done: Done | None = None,
        on_error: Failed | None = None,
    ) -> Job:
        """Simulate the design's nonlinear loop from ``x0`` as a job.

        Checks at once that there is a design and that t_end is in (0, 120] s;
        ``on_done`` gets the Trace (also kept in the session).
        """
        d = self._design("simulate")
        if not 0 < t_end <= 120:
            raise SpecError(f"simulate.t_end = {t_end:g} s: must be in (0, 120] s")
        x0 = np.asarray(x0, dtype=float)
        with self.session.lock:
            sw = self.session.switched
        if sw is not None:
            return self.jobs.submit(
                "simulation",
                lambda progress: self._simulate_switched(
                    sw, d, x0, t_end, fps, progress
                ),
                on_progress=on_progress,
                on_done=on_done,
                on_error=on_error,
                exclusive=True,
            )
        return self.jobs.submit(
            "simulation",
            lambda progress: self._simulate(d, x0, t_end, fps, progress),
            on_progress=on_progress,
            on_done=on_done,
            on_error=on_error,
            exclusive=True,
        )

    def _simulate(
        self, d: Design, x0: Array, t_end: float, fps: int, progress: Progress
    ) -> Trace:
        # a vertex plant (or exogenous premises, Ex. 9.2.1) has no memberships:
        # equal vertex weights, as api.simulate's default
        r = d.loop.gains.shape[0]
        extra = (
            {"w": np.full(r, 1.0 / r)}
            if d.loop.controller_weights is None and r > 1
            else {}
        )
        tr = simulate(
            d.loop,
            x0,
            t_end,
            d.state_names,
            n_points=int(t_end * fps) + 1,
            progress=progress,
            **extra,
        )
        progress("done", 1.0)
        self.session.accept_trace(d, tr)
        return tr

    def _simulate_switched(
        self,
        sw: Any,
        d: Design,
        x0: Array,
        t_end: float,
        fps: int,
        progress: Progress,
    ) -> Trace:
        """The switched loop of a nested / switched design from ``x0``:
        experiment III's schedule (``_run_exp3``, x0 and t_end unused), else the
        nested switching law of Thm 4.2.1 (the innermost level containing x)
        over the levels' loops; every switch checked against Thm 4.3.1."""
        levels = ratio = None
        ramps: list[str] = []
        if getattr(sw, "lyapunov", None) is not None:  # experiment III
            tr, levels, ratio, checks = self._run_exp3(sw, fps, progress)
        else:
            from tsstudio.setpoint.switching import NestedSwitching, check_switches
            from tsstudio.sim.switched import simulate_switched

            rows = level_rows(sw)
            P = np.stack([r.P for r in rows])
            eta = np.array([r.eta for r in rows])
            dt = min(
                stable_step(r.design.loop, r.design.model.A, r.design.model.B)
                for r in rows
            )
            smoothing = None
            ramps = []
            delta = self.session.smoothing_dt or 0.0
            if delta > 0:  # a bridge (Thm 5.2.1) per inward switch that needs one
                from tsstudio.setpoint.switching import bridged_smoothing

                inward = [(q + 1, q) for q in range(len(rows) - 1)]
                smoothing, found = bridged_smoothing(
                    [r.design for r in rows], delta, pairs=inward, strict=False
                )
                ramps = unbridged_switches(found, [r.name for r in rows])
            tr = simulate_switched(
                [r.design.loop for r in rows],
                NestedSwitching(P, eta),
                x0,
                t_end,
                dt,
                d.state_names,
                smoothing=smoothing,
                progress=progress,
                record_dt=1.0 / fps,
                mode_names=tuple(r.name for r in rows),
            )
            checks = check_switches(tr, P, eta, smoothing=smoothing)
        if levels is None:
            tr = thin(tr, int(t_end * fps) + 1)
        progress("done", 1.0)
        self.session.accept_trace(d, tr, levels, ratio, checks, ramps)
        return tr

    def _run_exp3(
        self, sw: Any, fps: int, progress: Progress
    ) -> tuple[Trace, Array, Array, list[str]]:
        """Experiment III's run (its set-point schedule, from rest): the trace
        recorded at the frame rate, the active Lyapunov function, its V/eta and
        the violations of Thm 4.3.1 per set-point task (``lyapunov_check``)."""
        import dataclasses

        from tsstudio.setpoint.exp3 import Exp3Scenario, lyapunov_check, run_exp3

        sc = self.session.switched_scenario()
        if not isinstance(sc, Exp3Scenario):
            sc = Exp3Scenario()
        sc = dataclasses.replace(sc, record_dt=1.0 / fps)
        delta = self.session.smoothing_dt
        if delta is not None:
            sc = dataclasses.replace(sc, smoothing=delta if delta > 0 else None)
        with self.session.lock:
            rules = self.session.rule_base  # the Rules panel's (Table D.1 by default)
        run = run_exp3(sw, sc, progress=progress, rules=rules)
        checks = lyapunov_check(run, sc.schedule)
        return run.trace, np.asarray(run.lyapunov, dtype=int), run.da_ratio, checks

    # -- car distance (Sec. 7.3) -------------------------------------------------------
    def start_acc(
        self,
        x0: tuple[float, float],
        t_end: float,
        on_progress: Progress | None = None,
        on_done: Done | None = None,
        on_error: Failed | None = None,
    ) -> Job:
        """The ACC scene's run from x0 = (distance m, v_r m/s) as a job: the hybrid
        automaton (acc/automaton) or its switched RFS with the session's rule
        base (acc/rfs). ``on_done`` gets an AccRun (its trace kept in the session).
        """
        with self.session.lock:
            kind = self.session.acc
            rules = self.session.rule_base
        if kind is None:
            raise SpecError("acc: load an ACC preset first (acc/automaton, acc/rfs)")
        if not 0 < t_end <= 3600:
            raise SpecError(f"acc.t_end = {t_end:g} s: must be in (0, 3600] s")
        x = np.asarray(x0, dtype=float)
        if x.shape != (2,) or not np.all(np.isfinite(x)):
            raise SpecError("acc.x0: need a finite distance (m) and speed (m/s)")
        return self.jobs.submit(
            "simulation",
            lambda progress: self._acc(kind, x, t_end, rules, progress),
            on_progress=on_progress,
            on_done=on_done,
            on_error=on_error,
            exclusive=True,
        )

    def _acc(
        self, kind: str, x0: Array, t_end: float, rules: Any, progress: Progress
    ) -> AccRun:
        from tsstudio.plants import acc

        progress("automaton run" if kind == "automaton" else "RFS-switched run", 0.0)
        if kind == "automaton":
            tr = acc.simulate_automaton(tuple(x0), t_end)
        else:
            tr = acc.simulate_rfs(tuple(x0), t_end, rules=rules)
        progress("done", 1.0)
        self.session.accept_trace(None, tr)  # type: ignore[arg-type]
        return AccRun(kind, tr, acc.stats(tr))

    def acc_plot_data(self, trace: Trace) -> TracePlots:
        """The time plots of an ACC run: distance and speed, the acceleration
        v_r' with the modes' rates as limits, the modes and the RFS weights."""
        from tsstudio.plants.acc import AccParams

        p = AccParams()
        t = trace.t
        a = trace.u[:, 0]
        return TracePlots(
            t=t,
            states=trace.x,
            names=tuple(trace.state_names),
            units=("m", "m/s"),
            u=a,
            v=trace.v[:, 0],
            udot=np.gradient(a, t) if len(t) > 1 else np.zeros_like(a),
            u_upper=np.full_like(t, p.a_acc),
            u_lower=np.full_like(t, -p.a_dec),
            input_unit="m/s^2",
            level=np.full_like(t, np.nan),
            c=None,
            mode=None if trace.mode is None else trace.mode.astype(float),
            blend=trace.blend,
            mode_names=tuple(trace.mode_names),
        )

    # -- set point -------------------------------------------------------------------
    def set_point_axes(self) -> list[SetPointAxis]:
        """The coordinates z of the allowed equilibria x* = N z (Assumption 6.1.1),
        each named by the state it moves most, with the scenario's desired value."""
        s = self.session
        eq = s.equilibria()
        info = s.plant_info()
        sc = s.scenario()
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
            out.append(SetPointAxis(info.state_names[i], unit, scale, z0[k] * scale))
        return out

    def set_point_scenario(
        self,
        targets: list[float],
        strategy: str,
        t_end: float,
        x0: Array | None = None,
    ) -> Scenario:
        """The scenario of a set-point change to the desired states ``targets``.

        ``targets`` are the values of the states of ``set_point_axes()`` (SI);
        the start is ``x0``, else the preset scenario's start, else the origin.
        """
        eq = self.session.equilibria()
        self._design("governor")
        axes = self.set_point_axes()
        z = np.asarray(targets, dtype=float)
        if z.shape != (len(axes),) or not np.all(np.isfinite(z)):
            raise SpecError(f"governor.x_d: need {len(axes)} finite coordinates")
        z = z / np.array([a.scale for a in axes])
        x_d = eq.at(z)[0]
        if x0 is None:
            sc = self.session.scenario()
            x0 = (
                sc.x0
                if sc is not None and sc.x0.shape == x_d.shape
                else np.zeros_like(x_d)
            )
        if not 0 < t_end <= 120:
            raise SpecError(f"governor.t_end = {t_end:g} s: must be in (0, 120] s")
        return Scenario(
            x0=np.asarray(x0, dtype=float), x_d=x_d, governor=strategy, t_end=t_end
        )

    def start_set_point(
        self,
        targets: list[float],
        strategy: str,
        t_end: float,
        x0: Array | None = None,
        on_progress: Progress | None = None,
        on_done: Done | None = None,
        on_error: Failed | None = None,
    ) -> Job:
        """A set-point change with a GINA strategy (or "none") as a job.

        See ``set_point_scenario`` for the arguments (checked at once);
        ``on_done`` gets a SetPointRun (its trace is kept in the session).
        """
        d = self._design("governor")
        scen = self.set_point_scenario(targets, strategy, t_end, x0)
        return self.jobs.submit(
            "set-point run",
            lambda progress: self._set_point(d, scen, progress),
            on_progress=on_progress,
            on_done=on_done,
            on_error=on_error,
            exclusive=True,
        )

    def _set_point(self, d: Design, scen: Scenario, progress: Progress) -> SetPointRun:
        trace = run_scenario(d, scen, progress=progress)
        progress("summary", 1.0)
        run = SetPointRun(trace, summarize(d, scen, trace))
        self.session.accept_trace(d, trace)
        return run

    # -- export ----------------------------------------------------------------------
    def start_export(
        self,
        on_progress: Progress | None = None,
        on_done: Done | None = None,
        on_error: Failed | None = None,
    ) -> Job:
        """Export the session's design as a bundle (a zip) as a job.

        Checks at once that there is a design; ``on_done`` gets a Bundle.
        """
        d = self._design("export")
        with self.session.lock:
            scenario = self.session.scenario()
            stem = self.session.name or "design"
        return self.jobs.submit(
            "export",
            lambda progress: self._export(d, scenario, stem, progress),
            on_progress=on_progress,
            on_done=on_done,
            on_error=on_error,
            exclusive=True,
        )

    @staticmethod
    def _export(
        d: Design, scenario: Scenario | None, stem: str, progress: Progress
    ) -> Bundle:
        import io
        import tempfile
        import zipfile
        from pathlib import Path

        from tsstudio.storage.bundle import export_bundle

        progress("writing the bundle", 0.0)
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "bundle"
            export_bundle(out, d, scenario)
            files = sorted(out.iterdir())
            buf = io.BytesIO()
            with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
                for k, f in enumerate(files):
                    progress("zipping", k / len(files))
                    z.write(f, f"bundle/{f.name}")
        progress("done", 1.0)
        return Bundle(f"{stem}-bundle.zip", buf.getvalue())

    # -- numbers for the plots -------------------------------------------------------
    def level_along(self, trace: Trace) -> Array:
        """V(x(t) - x_t*(t)) / eta along a trace (x_t* = 0 without a governor)."""
        d = self._design("plots")
        x, x_t = trace.x, trace.x_t
        if x.shape[1] != d.P.shape[0]:  # e.g. a switched run with an integrator
            cols = columns(tuple(trace.state_names), tuple(d.state_names))
            if cols is None:
                return np.full(len(trace.t), np.nan)
            x = x[:, cols]
            x_t = None if x_t is None else x_t[:, cols]
        return level_values(d.P, x, x_t) / d.eta

    def plot_data(self, trace: Trace) -> TracePlots:
        """The series of the time plots of ``trace`` (SI units)."""
        s = self.session
        if s.acc is not None:
            return self.acc_plot_data(trace)
        info = s.plant_info()
        with s.lock:
            spec = s.spec
        n_plant = len(info.state_names) - (1 if spec.udot_max is not None else 0)
        n_plant = min(n_plant, trace.x.shape[1])
        t = trace.t
        u = trace.u[:, 0]
        udot = np.gradient(u, t) if len(t) > 1 else np.zeros_like(u)
        mode = active_levels(trace, s.switched)
        names = tuple(trace.mode_names) or tuple(
            r.name for r in level_rows(s.switched)
        )
        own = trace is s.trace
        levels = s.trace_levels if own else None
        ratio = s.trace_ratio if own else None
        return TracePlots(
            mode=None if mode is None else mode.astype(float),
            blend=trace.blend,
            mode_names=names,
            active_level=None if levels is None else levels.astype(float),
            level_names=tuple(r.name for r in level_rows(s.switched)),
            t=t,
            states=trace.x[:, :n_plant],
            names=tuple(info.state_names[:n_plant]),
            units=tuple(info.state_units[:n_plant]),
            u=u,
            v=trace.v[:, 0],
            udot=udot,
            u_upper=np.full_like(t, float(spec.u_max[0])),
            u_lower=np.full_like(t, -float(spec.u_max[0])),
            input_unit=info.input_units[0] if info.input_units else "",
            level=self.level_along(trace) if ratio is None else ratio,
            c=trace.c,
        )

    def close(self) -> None:
        """Cancel the running job and stop the worker."""
        self.jobs.shutdown()
