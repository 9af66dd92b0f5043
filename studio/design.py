"""Design specifications and the set-point DA synthesis pipeline (Ch. 2-3).

``synthesize(spec)`` builds the T-S model on the UoD, the gains (fixed, LQR per
vertex (7.4), or co-designed, Rmk 3.2.2), solves the DA LMIs (Thm 3.2.2/3.2.3,
Prop. 3.2.1, Lemma 2.2.2) with UoD and state boxes (3.5a), optionally runs
Algorithm 3.2.1 (UoD optimisation, level enlargement), and verifies the
result independently (verify.py). The Design records everything.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import control
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from plants.base import Plant
from plants.registry import get_plant
from studio.errors import InfeasibleError, SpecError
from studio.lmi.backends import ClarabelBackend, CvxpyBackend
from studio.lmi.problem import LMISolution
from studio.lmi.setpoint import BoxRow, DAData, DASolution, branches, da_problem, decode
from studio.simulate import ClosedLoop
from studio.tsmodel import TSModel, augment, sector_model, vertex_model

if TYPE_CHECKING:
    from studio.verify import Verification

__all__ = [
    "Design",
    "DesignSpec",
    "LevelInfo",
    "Progress",
    "SolverInfo",
    "Synthesis",
    "build_loop",
    "build_model",
    "solve_da",
    "synthesize",
]

Array = NDArray[np.float64]
Progress = Callable[[str, float], None]
Backend = ClarabelBackend | CvxpyBackend


@dataclass(frozen=True, slots=True)
class DesignSpec:
    """What to synthesise. Units SI; angles in rad.

    Attributes
    ----------
    plant : str
        Registry name, or "ts-vertices" with ``vertices_A``/``vertices_B``.
    uod : dict premise -> bound
        Symmetric UoD bound per premise (or (lo, hi)).
    u_max : (m,) amplitude limits; udot_max : (m,) rate limits or None.
    tau : (m,) actuator inverse time constants, used with ``udot_max``
        (default 1000 1/s, architecture.md §4).
    x_max : dict state -> bound, physical limits (3.5a), Rmk 3.2.1.
    alpha : decay rate, V' <= -alpha V.
    gains : "co-design", "lqr" or an array (r, m, n) / (r, m, n + m) of F_j.
    saturation : "over" (over-saturating DA) or "avoid" (Prop. 3.2.1 / (2.46)).
    pairs : "auto", "diagonal" (i = j, Thm 2.2.3/3.2.3) or "all" (Thm 2.2.2/3.2.2).
    uod_in_lmi : add the UoD boxes (3.5a) (Thm 3.2.1); off only to replay Ch. 2.
    controller_uod : UoD of the controller's premise when it differs
        (fixed PDC gains designed on another UoD, Alg. 3.2.1).
    uod_search : premise -> (lo, hi) range for Alg. 3.2.1 part 1, or empty.
    enlarge : run Alg. 3.2.1 part 2 (level enlargement on the nonlinear plant).
    """

    plant: str
    uod: dict[str, float | tuple[float, float]]
    u_max: Array
    alpha: float = 0.0
    udot_max: Array | None = None
    tau: Array | None = None
    x_max: dict[str, float] = field(default_factory=dict)
    gains: str | Array = "co-design"
    lqr_Q: Array | None = None
    lqr_R: Array | None = None
    saturation: str = "over"
    pairs: str = "auto"
    uod_in_lmi: bool = True
    controller_uod: dict[str, float | tuple[float, float]] | None = None
    uod_search: dict[str, tuple[float, float]] = field(default_factory=dict)
    enlarge: bool = False
    level_step: float = 0.01
    samples: int = 100_000
    mc_runs: int = 1000
    mc_t_end: float = 10.0
    seed: int = 0
    backend: str = "clarabel"
    vertices_A: Array | None = None
    vertices_B: Array | None = None
    state_names: tuple[str, ...] = ()
    title: str = ""
    note: str = ""

    def replace(self, **changes: object) -> DesignSpec:
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True, slots=True)
class SolverInfo:
    name: str
    status: str
    native_status: str
    build_s: float
    solve_s: float
    iterations: int
    rescaled: bool
    lmi_count: int


@dataclass(frozen=True, slots=True)
class LevelInfo:
    """Algorithm 3.2.1 bookkeeping."""

    eta0: float
    eta: float
    samples: int
    step: float
    stop: str
    uod_trace: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True, slots=True)
class Synthesis:
    """One solved DA problem (before enlargement and verification)."""

    model: TSModel
    data: DAData
    sol: DASolution
    solver: SolverInfo
    uod: dict[str, tuple[float, float]]
    controller_uod: dict[str, tuple[float, float]]
    notes: tuple[str, ...]
    W: Array
    """The state scaling the final solve used (x = W x')."""
    families: dict[str, int]
    """LMI count per family of the solved problem."""
    controller: TSModel
    """The model whose blending the controller uses (the model itself under PDC)."""

    @property
    def det_Q(self) -> float:
        return float(np.linalg.det(self.sol.Q))


@dataclass(frozen=True, slots=True)
class Design:
    """A synthesised, verified set-point design; DA = {x : x^T P x <= eta}."""

    spec: DesignSpec
    P: Array
    eta: float
    gains: Array
    H: Array | None
    J: Array | None
    alpha: float
    uod: dict[str, tuple[float, float]]
    controller_uod: dict[str, tuple[float, float]]
    state_names: tuple[str, ...]
    solver: SolverInfo
    level: LevelInfo
    families: dict[str, int]
    notes: tuple[str, ...]
    verification: Verification | None = None
    loop: ClosedLoop | None = None
    """The nonlinear closed loop the design was verified on (not serialised)."""
    model: TSModel | None = None
    """The T-S model of the LMIs (not serialised)."""

    @property
    def Q(self) -> Array:
        """Q = eta P^-1 in plant coordinates."""
        return self.eta * np.linalg.inv(self.P)

    @property
    def det_Q(self) -> float:
        return float(np.linalg.det(self.Q))


def _resolve_plant(spec: DesignSpec) -> Plant | None:
    if spec.plant == "ts-vertices":
        return None
    try:
        return get_plant(spec.plant)
    except KeyError as err:
        raise SpecError(f"plant: {err.args[0]}") from None


def _as_box(
    uod: dict[str, float | tuple[float, float]],
) -> dict[str, tuple[float, float]]:
    return {
        k: ((-float(v), float(v)) if np.isscalar(v) else (float(v[0]), float(v[1])))
        for k, v in uod.items()
    }


def build_model(spec: DesignSpec, uod: dict | None = None) -> TSModel:
    """The T-S model of the spec (augmented with the actuator if rate-limited)."""
    plant = _resolve_plant(spec)
    if plant is None:
        if spec.vertices_A is None or spec.vertices_B is None:
            raise SpecError("plant.A and plant.B are required for a ts-vertices plant")
        m = spec.vertices_B.shape[2]
        model = vertex_model(
            spec.vertices_A,
            spec.vertices_B,
            spec.state_names,
            tuple(f"u{k + 1}" for k in range(m)),
        )
    else:
        model = sector_model(plant, uod if uod is not None else spec.uod)
    if spec.udot_max is not None:
        tau = spec.tau if spec.tau is not None else np.full(model.m, 1000.0)
        model = augment(model, tau)
    return model


def _lqr_gains(spec: DesignSpec, ctrl: TSModel, n_hat: int) -> Array:
    """One LQR per vertex on (A_i, B_i), padded with zeros for the actuator, (7.4)."""
    n = ctrl.actuator.n_plant if ctrl.actuator is not None else ctrl.n
    if ctrl.actuator is not None:
        A, B = ctrl.A[:, :n, :n], ctrl.A[:, :n, n:]
    else:
        A, B = ctrl.A, ctrl.B
    Qw = np.eye(n) if spec.lqr_Q is None else np.asarray(spec.lqr_Q, dtype=float)
    Rw = (
        np.eye(B.shape[2])
        if spec.lqr_R is None
        else np.asarray(spec.lqr_R, dtype=float)
    )
    F = np.zeros((A.shape[0], B.shape[2], n_hat))
    for i in range(A.shape[0]):
        try:
            K, _, _ = control.lqr(A[i], B[i], Qw, Rw)
        except Exception as err:  # python-control raises several types
            raise SpecError(f"gains: LQR fails on vertex {i + 1}: {err}") from None
        F[i, :, :n] = -np.asarray(K)
    return F


def _fixed_gains(spec: DesignSpec, model: TSModel, ctrl: TSModel) -> Array | None:
    if isinstance(spec.gains, str):
        if spec.gains == "co-design":
            return None
        if spec.gains == "lqr":
            return _lqr_gains(spec, ctrl, model.n)
        raise SpecError(
            f"design.gains = {spec.gains!r}: use 'co-design', 'lqr' or a list"
        )
    F = np.asarray(spec.gains, dtype=float)
    r, m, n = model.r, model.m, model.n
    if F.ndim == 2:
        F = F[None]
    if (
        F.shape[0] not in (1, r)
        or F.shape[1] != m
        or F.shape[2] not in (n, n - m if model.actuator else n)
    ):
        raise SpecError(
            f"design.gains has shape {list(F.shape)}; expected [{r}, {m}, {n}]"
            + (f" or [{r}, {m}, {n - m}]" if model.actuator else "")
        )
    if F.shape[2] != n:
        F = np.concatenate(
            [F, np.zeros((F.shape[0], m, model.actuator.tau.size))], axis=2
        )
    return np.repeat(F, r, axis=0) if F.shape[0] == 1 else F


def _boxes(spec: DesignSpec, model: TSModel) -> tuple[BoxRow, ...]:
    n = model.n
    rows: list[BoxRow] = []
    if spec.uod_in_lmi:
        for i, bound in sorted(model.premise_state_bounds().items()):
            g = np.zeros(n)
            g[i] = 1.0
            rows.append(BoxRow(g, bound, "UoD (3.5a), Thm 3.2.1", model.state_names[i]))
    for name, bound in spec.x_max.items():
        g = np.zeros(n)
        g[model.state_names.index(name)] = 1.0
        rows.append(BoxRow(g, float(bound), "state limit (3.5a), Rmk 3.2.1", name))
    return tuple(rows)


def _scaling(model: TSModel, boxes: tuple[BoxRow, ...], u_max: Array) -> Array:
    """Diagonal W from the tightest box per state (u_max for the actuator state)."""
    d = np.full(model.n, np.inf)
    for b in boxes:
        i = int(np.argmax(np.abs(b.vector)))
        d[i] = min(d[i], b.bound / abs(b.vector[i]))
    if model.actuator is not None:
        n0 = model.actuator.n_plant
        d[n0:] = np.minimum(d[n0:], u_max)
    d[~np.isfinite(d)] = 1.0
    return np.diag(d)


def _pairs(spec: DesignSpec, model: TSModel) -> tuple[tuple[int, int], ...]:
    """Lyapunov pairs: i = j needs PDC and a common input matrix (Thm 2.2.3/3.2.3)."""
    r = model.r
    diag = tuple((i, i) for i in range(r))
    every = tuple((i, j) for i in range(r) for j in range(r))
    if spec.pairs == "diagonal":
        return diag
    if spec.pairs == "all":
        return every
    if spec.pairs != "auto":
        raise SpecError(
            f"design.pairs = {spec.pairs!r}: use 'auto', 'diagonal' or 'all'"
        )
    return diag if model.common_B else every


def solve_da(
    spec: DesignSpec,
    uod: dict | None = None,
    backend: Backend | None = None,
) -> Synthesis:
    """Solve the DA LMIs once for a UoD (Alg. 3.2.1 lines 3-5).

    Raises InfeasibleError naming the LMI family when no certificate exists.
    """
    backend = backend or (
        CvxpyBackend() if spec.backend == "cvxpy" else ClarabelBackend()
    )
    uod_box = _as_box(uod if uod is not None else spec.uod)
    model = build_model(spec, uod_box)
    ctrl_box = _as_box(spec.controller_uod) if spec.controller_uod else uod_box
    ctrl = model if ctrl_box == uod_box else build_model(spec, ctrl_box)
    notes: list[str] = []
    pdc_exact = ctrl_box == uod_box
    F = _fixed_gains(spec, model, ctrl)
    pairs = _pairs(spec, model)
    if not pdc_exact and all(i == j for i, j in pairs):
        notes.append(
            "PDC premise approximate: the controller blends on its own UoD "
            f"{ctrl_box} while the model uses {uod_box}; the i = j pairing of "
            "Thm 3.2.3 is then approximate (methods-setpoint.md §10.16): the "
            "verification checks all pairs (i, j), and where they fail only the "
            "sampled V' check and the Monte-Carlo runs support the DA."
        )
    if spec.saturation not in ("over", "avoid"):
        raise SpecError(
            f"design.saturation = {spec.saturation!r}: use 'over' or 'avoid'"
        )
    act = model.actuator
    boxes = _boxes(spec, model)
    data = DAData(
        A=model.A,
        B=model.B,
        u_max=np.asarray(spec.u_max, dtype=float),
        gains=F,
        saturation=spec.saturation,
        pairs=pairs,
        boxes=boxes,
        alpha=float(spec.alpha),
        K=None if act is None else act.K,
        tau=None if act is None else act.tau,
        udot_max=None if act is None else np.asarray(spec.udot_max, dtype=float),
    )
    W = _scaling(model, boxes, data.u_max)
    problem = da_problem(data, W)
    sol = backend.solve(problem)
    build_s, solve_s, rescaled = sol.build_s, sol.solve_s, False
    # Diagonal scaling is not always enough (architecture.md §5): re-scale by
    # sqrtm(Q') of a first solution and solve again.
    for _ in range(2):
        if sol.status == "optimal" or not np.all(np.isfinite(sol.values["Q"])):
            break
        Qs = 0.5 * (sol.values["Q"] + sol.values["Q"].T)
        if np.linalg.eigvalsh(Qs)[0] <= 0:
            break
        W = W @ np.real(scipy.linalg.sqrtm(Qs))
        problem = da_problem(data, W)
        sol2 = backend.solve(problem)
        build_s += sol2.build_s
        solve_s += sol2.solve_s
        rescaled = True
        sol = sol2
    if not sol.ok:
        raise InfeasibleError(diagnose(data, sol))
    dsol = decode(data, W, sol.values)
    if np.linalg.eigvalsh(dsol.Q)[0] <= 0:
        raise InfeasibleError(diagnose(data, sol))
    info = SolverInfo(
        name=sol.solver,
        status=sol.status,
        native_status=sol.native_status,
        build_s=build_s,
        solve_s=solve_s,
        iterations=sol.iterations,
        rescaled=rescaled,
        lmi_count=len(problem.blocks),
    )
    fams: dict[str, int] = {}
    for b in problem.blocks:
        fams[b.family] = fams.get(b.family, 0) + 1
    return Synthesis(
        model, data, dsol, info, uod_box, ctrl_box, tuple(notes), W, fams, ctrl
    )


def diagnose(data: DAData, sol: LMISolution) -> str:
    """Name the LMI family that fails and a next step (style.md, Errors).

    A Lyapunov block X Q + Q X^T + alpha Q < 0 with fixed gains has a solution
    Q > 0 only if X + alpha/2 I is Hurwitz: that names the vertex and branch.
    """
    what = {
        "infeasible": "infeasible",
        "unbounded": "unbounded (the DA is not bounded: add UoD or state limits)",
    }.get(sol.status, f"infeasible or numerically hard ({sol.native_status})")
    lyap = "Lyapunov"
    if data.gains is not None:
        m, n = data.m, data.n
        Kc = data.K if data.augmented else np.zeros((m, n))
        T = data.tau if data.augmented else np.ones(m)
        for i, j in data.pairs:
            Cb = Kc + np.diag(T) @ data.gains[j]
            X = data.A[i] + data.B[i] @ Cb
            a_max = -2.0 * float(np.max(np.linalg.eigvals(X).real))
            if a_max <= data.alpha:
                return (
                    f"{lyap} LMIs: {what} at alpha={data.alpha:g}: "
                    f"the fixed gain F_{j + 1} "
                    f"does not stabilise vertex {i + 1} (unsaturated branch) "
                    "at that decay "
                    f"rate (largest feasible alpha for it: {max(a_max, 0):.3g}); "
                    "lower alpha, "
                    "shrink the UoD or change the gains"
                )
    if sol.status == "unbounded":
        return f"DA problem {what}"
    n_branch = len(branches(data))
    return (
        f"{lyap} LMIs ({len(data.pairs)} pairs x {n_branch} saturation "
        f"branches): {what} "
        f"at alpha={data.alpha:g}; Clarabel status {sol.native_status}. Lower alpha, "
        "shrink the UoD, raise u_max or u_dot_max, or use co-designed gains"
    )


def build_loop(syn: Synthesis, spec: DesignSpec) -> ClosedLoop:
    """The original nonlinear closed loop of a synthesis.

    Plant, actuator (3.10) and T-S controller (3.13).
    """
    model = syn.model
    act = model.actuator
    tau = None if act is None else act.tau
    udot = None if act is None else np.asarray(spec.udot_max, dtype=float)
    if model.plant is None:
        n0 = model.n - (0 if act is None else act.tau.size)
        return ClosedLoop.for_vertices(
            model.A[:, :n0, :n0] if act else model.A,
            model.A[:, :n0, n0:] if act else model.B,
            syn.sol.F,
            syn.data.u_max,
            tau,
            udot,
        )
    ctrl = syn.controller
    return ClosedLoop.for_plant(
        model.plant,
        syn.sol.F,
        ctrl.weights,
        syn.data.u_max,
        tau,
        udot,
        controller_blend=ctrl.blend_at,
    )


def synthesize(
    spec: DesignSpec,
    backend: Backend | None = None,
    progress: Progress | None = None,
    verify: bool = True,
    on_solved: Callable[[Design], None] | None = None,
) -> Design:
    """Full pipeline: (UoD search) -> DA LMIs -> (level enlargement) -> verification.

    ``on_solved`` receives the design before its verification (to show it early).
    """
    from studio import level as level_mod
    from studio import verify as verify_mod

    def say(phase: str, frac: float) -> None:
        if progress is not None:
            progress(phase, frac)

    backend = backend or (
        CvxpyBackend() if spec.backend == "cvxpy" else ClarabelBackend()
    )
    trace: tuple[tuple[float, float], ...] = ()
    say("LMI synthesis", 0.05)
    if spec.uod_search:
        syn, trace = level_mod.optimize_uod(spec, backend)
    else:
        syn = solve_da(spec, backend=backend)
    eta0 = 1.0
    P = eta0 * np.linalg.inv(syn.sol.Q)
    P = 0.5 * (P + P.T)
    loop = build_loop(syn, spec)
    lvl = LevelInfo(
        eta0=eta0,
        eta=eta0,
        samples=0,
        step=spec.level_step,
        stop="not run",
        uod_trace=trace,
    )
    if spec.enlarge:
        say("level enlargement (Alg. 3.2.1 part 2)", 0.3)
        eta, stop = level_mod.enlarge(
            loop,
            P,
            eta0,
            syn.model,
            spec.x_max,
            spec.samples,
            spec.level_step,
            np.random.default_rng(spec.seed),
        )
        lvl = dataclasses.replace(lvl, eta=eta, samples=spec.samples, stop=stop)
    design = Design(
        spec=spec,
        P=P,
        eta=lvl.eta,
        gains=syn.sol.F,
        H=syn.sol.H,
        J=syn.sol.J,
        alpha=float(spec.alpha),
        uod=syn.uod,
        controller_uod=syn.controller_uod,
        state_names=syn.model.state_names,
        solver=syn.solver,
        level=lvl,
        families=syn.families,
        notes=syn.notes,
        loop=loop,
        model=syn.model,
    )
    if on_solved is not None:
        on_solved(design)
    if verify:
        say("verification", 0.5)
        ver = verify_mod.verify(design, syn, loop, progress=progress)
        design = dataclasses.replace(design, verification=ver)
    say("done", 1.0)
    return design
