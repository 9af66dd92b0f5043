"""One DA LMI solve for a UoD (Alg. 3.2.1 lines 3-5): model, boxes, scaling, pairs.

The DA LMIs (Thm 3.2.2/3.2.3, Prop. 3.2.1, Lemma 2.2.2) with UoD and state boxes
(3.5a), a diagonal then sqrtm re-scaling, and a diagnosis naming the failing family.

"Infeasible" only with a proof (docs/decisions.md §4.y): a stalled path is
re-scaled, retried in other formulations (phase 1: max t with every block
>= t I; the homogeneous family with Q >= I) and on the other path; a Farkas
ray counts only when numpy confirms it (tsstudio.lmi.certificate), and when
everything stalls the error says "numerically hard, not shown infeasible"
with what was tried.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from tsstudio.arrays import Array
from tsstudio.errors import InfeasibleError, NumericallyHardError, SpecError
from tsstudio.lmi.arrow import ArrowBackend
from tsstudio.lmi.backends import (
    AutoBackend,
    ClarabelBackend,
    CvxpyBackend,
    get_backend,
)
from tsstudio.lmi.problem import POINT_TOL, LMIBlock, LMIProblem, LMISolution, Term
from tsstudio.lmi.setpoint import (
    BoxRow,
    DAData,
    branch_feedback,
    branches,
    da_problem,
    decode,
    one_gain,
    reduction,
)
from tsstudio.lmi.symmetry import SYMMETRY_TOL, check_symmetry, controller_orbits
from tsstudio.model.actuator import augment
from tsstudio.model.sector import sector_model
from tsstudio.model.tsmodel import TSModel, vertex_model
from tsstudio.plants.base import Plant
from tsstudio.plants.registry import get_plant
from tsstudio.sim.loop import ClosedLoop
from tsstudio.synthesis.design import DesignSpec, SolverInfo, Synthesis, state_limits
from tsstudio.synthesis.gains import fixed_gains

if TYPE_CHECKING:
    pass

__all__ = [
    "FIXED_GAIN_PROOF",
    "Cascade",
    "accepted",
    "build_loop",
    "build_model",
    "cascade",
    "diagnose",
    "diagonal_scaling",
    "homogeneous_problem",
    "group_pairs",
    "lyapunov_pairs",
    "solve_da",
    "sqrtm_scaling",
    "state_boxes",
]


Backend = ClarabelBackend | CvxpyBackend | ArrowBackend | AutoBackend


def accepted(problem: LMIProblem, sol: LMISolution) -> bool:
    """A solution the cascade keeps: optimal, or inaccurate with a checked point
    (every block's smallest eigenvalue >= -POINT_TOL)."""
    if not sol.ok:
        return False
    Q = sol.values.get(problem.logdet)
    if Q is None or not np.all(np.isfinite(Q)):
        return False
    if np.linalg.eigvalsh(0.5 * (Q + Q.T))[0] <= 0:
        return False
    if sol.status == "optimal":
        return True
    return bool(problem.min_eigenvalues(sol.values).min() >= -POINT_TOL)


def sqrtm_scaling(W: Array, Q: Array | None) -> Array | None:
    """W sqrtm(Q') from a solution's Q' (a second scaling), or None if Q' is not PD."""
    if Q is None or not np.all(np.isfinite(Q)):
        return None
    Qs = 0.5 * (Q + Q.T)
    if np.linalg.eigvalsh(Qs)[0] <= 0:
        return None
    return W @ np.real(scipy.linalg.sqrtm(Qs))


def homogeneous_problem(problem: LMIProblem) -> LMIProblem | None:
    """The blocks without a constant term plus Q >= I (None if there are none).

    The constant-free blocks (the Lyapunov family) are homogeneous: if some
    Q > 0 satisfies them, a multiple has Q >= I. So a certificate that this
    problem is infeasible proves that no Q > 0 satisfies the DA problem, even
    when the log-det problem itself is only weakly infeasible (Q -> 0), where
    no Farkas ray of it exists.
    """
    hom = tuple(b for b in problem.blocks if not np.any(b.const))
    if not hom:
        return None
    n = problem.var(problem.logdet).rows
    eye = np.eye(n)
    norm = LMIBlock(
        "normalisation", "Q >= I", -eye, (Term(problem.logdet, eye, 0.5 * eye),)
    )
    return LMIProblem(problem.variables, (*hom, norm), problem.logdet, problem.subspace)


def _other_path(backend: Backend) -> Backend:
    if isinstance(backend, CvxpyBackend):
        return ClarabelBackend()
    return CvxpyBackend()


class Cascade:
    """What the cascade tried: one line per solve, native status and time."""

    def __init__(self) -> None:
        self.tried: list[str] = []
        self.escalated = False
        """True once the chosen path stalled and the cascade went further."""
        self.build_s = 0.0
        self.solve_s = 0.0

    def run(
        self, label: str | None, fn: object, problem: LMIProblem, suffix: str = ""
    ) -> LMISolution:
        """Solve and record; ``label`` None: the solver that answered (an
        ``AutoBackend`` names the path it took)."""
        t0 = time.perf_counter()
        sol = fn(problem)  # type: ignore[operator]
        label = (sol.solver if label is None else label) + suffix
        wall = time.perf_counter() - t0
        self.build_s += sol.build_s
        self.solve_s += sol.solve_s
        extra = ""
        if sol.info.get("phase1"):
            extra = f", t* = {sol.objective:.3g}"
        if "certificate" in sol.info:
            extra += (
                ", ray confirmed"
                if sol.status == "infeasible"
                else (f", ray rejected: {sol.info['certificate'].reason}")
            )
        self.tried.append(f"{label}: {sol.native_status}{extra} ({wall:.1f} s)")
        return sol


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


def build_model(
    spec: DesignSpec, uod: dict | None = None, plant: Plant | None = None
) -> TSModel:
    """The T-S model of the spec (augmented with the actuator if rate-limited).

    Parameters
    ----------
    spec : DesignSpec
        Plant name (or ts-vertices matrices), UoD, and tau / u_dot_max of the
        actuator model (3.10).
    uod : dict, optional
        The UoD to use instead of ``spec.uod``.
    plant : Plant, optional
        A plant object to use instead of the registry's ``spec.plant`` (e.g.
        ``synthesis.switched.integrator_plant``'s integrator-augmented plant).
    """
    if plant is None:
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
        if spec.vertex_groups is not None:
            raise SpecError(
                "design.vertex_groups: only for a ts-vertices plant (an SE-NL "
                "model's vertices are all active inside the UoD)"
            )
        model = sector_model(plant, uod if uod is not None else spec.uod)
    if spec.udot_max is not None:
        tau = spec.tau if spec.tau is not None else np.full(model.m, 1000.0)
        model = augment(model, tau)
    if spec.vertex_groups is not None:
        model = dataclasses.replace(
            model, vertex_groups=_checked_groups(spec.vertex_groups, model.r)
        )
    return model


def _checked_groups(groups: object, r: int) -> tuple[tuple[int, ...], ...]:
    """``design.vertex_groups`` as int tuples: indices in 0..r-1, every vertex
    in some group (else it could never be active)."""
    try:
        out = tuple(tuple(dict.fromkeys(int(v) for v in g)) for g in groups)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise SpecError(
            "design.vertex_groups: a list of vertex index lists, e.g. [[0, 1], [1, 2]]"
        ) from None
    if not out or any(len(g) == 0 for g in out):
        raise SpecError("design.vertex_groups: every group needs at least one vertex")
    bad = sorted({v for g in out for v in g if not 0 <= v < r})
    if bad:
        raise SpecError(
            f"design.vertex_groups: vertex index {bad[0]} not in 0..{r - 1} "
            f"(the model has {r} vertices)"
        )
    missing = sorted(set(range(r)) - {v for g in out for v in g})
    if missing:
        raise SpecError(
            f"design.vertex_groups: vertex {missing[0]} is in no group; every "
            "vertex must be in at least one"
        )
    return out


def group_pairs(groups: tuple[tuple[int, ...], ...]) -> tuple[tuple[int, int], ...]:
    """Every (i, j) with i and j in one group, sorted (PDC: the controller
    blends with the model's memberships, so h_i h_j > 0 only within a group)."""
    return tuple(sorted({(i, j) for g in groups for i in g for j in g}))


def state_boxes(spec: DesignSpec, model: TSModel) -> tuple[BoxRow, ...]:
    """The box rows (3.5a) of a DA problem: UoD rows (Thm 3.2.1, if
    ``spec.uod_in_lmi``) and the state limits ``spec.x_max`` (Rmk 3.2.1)."""
    n = model.n
    rows: list[BoxRow] = []
    if spec.uod_in_lmi:
        for i, bound in sorted(model.premise_state_bounds().items()):
            g = np.zeros(n)
            g[i] = 1.0
            rows.append(BoxRow(g, bound, "UoD (3.5a), Thm 3.2.1", model.state_names[i]))
    for i, bound in state_limits(spec.x_max, model.state_names).items():
        g = np.zeros(n)
        g[i] = 1.0
        rows.append(
            BoxRow(g, bound, "state limit (3.5a), Rmk 3.2.1", model.state_names[i])
        )
    return tuple(rows)


def diagonal_scaling(model: TSModel, boxes: tuple[BoxRow, ...], u_max: Array) -> Array:
    """Diagonal W from the tightest box per state (u_max for the actuator state).

    The problem's initial scaling x = W x' (docs/decisions.md §4.1); a state
    without a box gets 1.
    """
    d = np.full(model.n, np.inf)
    for b in boxes:
        i = int(np.argmax(np.abs(b.vector)))
        d[i] = min(d[i], b.bound / abs(b.vector[i]))
    if model.actuator is not None:
        n0 = model.actuator.n_plant
        d[n0:] = np.minimum(d[n0:], u_max)
    d[~np.isfinite(d)] = 1.0
    return np.diag(d)


def linear_law(spec: DesignSpec) -> bool:
    """The spec's controller is one gain u = F x: ``gains = "linear"`` or fixed
    gains that are all the same (one row, or r equal rows; ``one_gain``)."""
    if isinstance(spec.gains, str):
        return spec.gains == "linear"
    F = np.asarray(spec.gains, dtype=float)
    return F.ndim == 2 or one_gain(False, F)


def lyapunov_pairs(spec: DesignSpec, model: TSModel) -> tuple[tuple[int, int], ...]:
    """Lyapunov pairs: i = j needs PDC and a common input matrix (Thm 2.2.3/3.2.3).

    With vertex groups (``TSModel.groups``) ``"auto"`` and differing input
    matrices give the pairs within a group (``group_pairs``): for triangular
    memberships over a periodic premise 3 r pairs instead of r^2. A linear law
    (``gains = "linear"``, or fixed ``gains`` all the same: ``linear_law``) needs
    i = j only, whatever the input matrices and the controller's premises:
    its loop sum_i h_i (A_i x + B_i sigma(F x)) has no controller blend, and
    vertex i may use its own auxiliary gain H_i.
    """
    r = model.r
    diag = tuple((i, i) for i in range(r))
    linear = linear_law(spec)

    def every() -> tuple[tuple[int, int], ...]:
        return tuple((i, j) for i in range(r) for j in range(r))

    if spec.pairs == "diagonal":
        if not model.common_B and not linear:
            spread = float(np.max(np.abs(model.B - model.B[:1])))
            raise SpecError(
                "design.pairs = 'diagonal': the i = j form (Thm 2.2.3/3.2.3) is "
                "exact only with a common input matrix, and this model's B_i differ "
                f"(max |B_i - B_1| = {spread:.3g}); use 'auto' or 'all' (with a "
                "rate limit u_dot_max the augmented model's input matrix is common)"
            )
        return diag
    if spec.pairs == "all":
        return every()
    if spec.pairs != "auto":
        raise SpecError(
            f"design.pairs = {spec.pairs!r}: use 'auto', 'diagonal' or 'all'"
        )
    if model.common_B or linear:
        return diag
    groups = model.groups
    return every() if groups is None else group_pairs(groups)


def _symmetric_lqr(spec: DesignSpec, model: TSModel, ctrl: TSModel) -> Array:
    """LQR gains (7.4) of a symmetric family from one vertex per orbit.

    F_sigma^k(c) = F_c G^-k for the orbit representatives c (the LQR of
    (G A G^-1, G B) with G-invariant weights is F G^-1); one more LQR per
    orbit, at sigma(c), checks that the weights are invariant (SpecError
    naming design.symmetry otherwise). 2 LQRs per orbit instead of r.
    """
    from tsstudio.synthesis.gains import lqr_gains

    sym = spec.symmetry
    assert sym is not None
    if sym.r != ctrl.r:
        raise SpecError(
            f"design.symmetry.perm: {sym.r} entries, the model has {ctrl.r} vertices"
        )
    if sym.G.shape != (model.n, model.n):
        raise SpecError(
            f"design.symmetry.G: shape {list(sym.G.shape)}, need "
            f"[{model.n}, {model.n}] (the loop states)"
        )
    orbits = controller_orbits(range(ctrl.r), sym.perm)
    reps = sorted({c for c, _ in orbits.values()})
    idx = reps + [sym.perm[c] for c in reps]
    sub = dataclasses.replace(
        ctrl, A=ctrl.A[idx], B=ctrl.B[idx], a=ctrl.a[idx], vertex_groups=None
    )
    Fr = lqr_gains(spec, sub, model.n)
    Gi = np.linalg.inv(sym.G)
    F = np.zeros((ctrl.r, *Fr.shape[1:]))
    for q, c in enumerate(reps):
        F[c] = Fr[q]
        j = c
        while sym.perm[j] != c:
            F[sym.perm[j]] = F[j] @ Gi
            j = sym.perm[j]
    for q, c in enumerate(reps):
        got, want = Fr[len(reps) + q], F[sym.perm[c]]
        res = float(np.max(np.abs(got - want))) / max(
            float(np.max(np.abs(got))), 1e-300
        )
        if not res <= SYMMETRY_TOL:
            raise SpecError(
                "design.symmetry: the LQR gain of vertex "
                f"{sym.perm[c] + 1} is not F_{c + 1} G^-1 (relative residual "
                f"{res:.3g}): the LQR weights design.lqr_Q / lqr_R are not "
                "G-invariant, or the family is not"
            )
    return F


def _nest_Q(spec: DesignSpec, model: TSModel) -> Array | None:
    """Q_{q+1} = (P_{q+1}/eta_{q+1})^-1 of a nested level's enclosing DA, or None."""
    if spec.nest_within is None:
        return None
    E = np.asarray(spec.nest_within, dtype=float)
    if E.shape != (model.n, model.n):
        raise SpecError(
            f"design.nest_within: shape {E.shape}, need ({model.n}, {model.n}) "
            f"(the loop states {', '.join(model.state_names)})"
        )
    E = 0.5 * (E + E.T)
    if not np.all(np.isfinite(E)) or np.linalg.eigvalsh(E)[0] <= 0:
        raise SpecError("design.nest_within: must be symmetric positive definite")
    return np.linalg.inv(E)


def solve_da(
    spec: DesignSpec,
    uod: dict | None = None,
    backend: Backend | None = None,
) -> Synthesis:
    """Solve the DA LMIs once for a UoD (Alg. 3.2.1 lines 3-5).

    Raises InfeasibleError naming the LMI family only with a proof (a Farkas
    ray confirmed in numpy, or a fixed gain that cannot reach alpha), and
    NumericallyHardError ("numerically hard, not shown infeasible", with what
    was tried) when every path and formulation stalls.
    """
    backend = backend or get_backend(spec.backend)
    uod_box = _as_box(uod if uod is not None else spec.uod)
    model = build_model(spec, uod_box)
    ctrl_box = _as_box(spec.controller_uod) if spec.controller_uod else uod_box
    ctrl = model if ctrl_box == uod_box else build_model(spec, ctrl_box)
    notes: list[str] = []
    pdc_exact = ctrl_box == uod_box
    sym = spec.symmetry
    if sym is not None and isinstance(spec.gains, str) and spec.gains == "lqr":
        # the family first, so a wrong permutation is named as such, not as
        # weights that are not G-invariant
        check_symmetry(sym, model.A, model.B, None, (), SYMMETRY_TOL)
        F = _symmetric_lqr(spec, model, ctrl)
    else:
        F = fixed_gains(spec, model, ctrl)
    pairs = lyapunov_pairs(spec, model)
    if not pdc_exact and not linear_law(spec) and all(i == j for i, j in pairs):
        notes.append(
            "PDC premise approximate: the controller blends on its own UoD "
            f"{ctrl_box} while the model uses {uod_box}; the i = j pairing of "
            "Thm 3.2.3 is then approximate (docs/decisions.md §5.2): the "
            "verification checks all pairs (i, j), and where they fail only the "
            "sampled V' check and the Monte-Carlo runs support the DA."
        )
    if spec.saturation not in ("over", "avoid"):
        raise SpecError(
            f"design.saturation = {spec.saturation!r}: use 'over' or 'avoid'"
        )
    act = model.actuator
    boxes = state_boxes(spec, model)
    nest = _nest_Q(spec, model)
    if sym is not None:
        check_symmetry(
            sym,
            model.A,
            model.B,
            F,
            boxes,
            SYMMETRY_TOL,
            K=None if act is None else act.K,
            nest=nest,
        )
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
        nest=nest,
        linear=isinstance(spec.gains, str) and spec.gains == "linear",
    )
    if sym is not None and data.linear:
        raise SpecError(
            "design.symmetry: not with design.gains = 'linear' (one common gain); "
            "drop the symmetry or co-design one gain per vertex"
        )
    if sym is not None:
        try:
            reduction(dataclasses.replace(data, symmetry=sym))
        except ValueError as err:
            raise SpecError(f"design.symmetry: {err}") from None
        data = dataclasses.replace(data, symmetry=sym)
    W0 = diagonal_scaling(model, boxes, data.u_max)
    sol, W, problem, log = _cascade(data, W0, backend)
    full_count = 0
    if sym is not None:
        full_count = len(da_problem(dataclasses.replace(data, symmetry=None), W).blocks)
        k = problem.subspace["Q"].shape[1]
        packed = model.n * (model.n + 1) // 2
        notes.append(
            "symmetry reduction"
            + (f" ({sym.label})" if sym.label else "")
            + f": {len(problem.blocks)} of the {full_count} LMIs solved (one pair "
            f"and one controller per orbit of the vertex permutation), Q in the "
            f"{k}-dimensional G-invariant subspace (of {packed}); "
            "exact by the averaging argument; the verification checks every pair"
        )
    dsol = decode(data, W, sol.values)
    if log.escalated:
        notes.append(
            "LMI solve: the chosen path stalled; tried " + "; ".join(log.tried)
        )
    build_s, solve_s = log.build_s, log.solve_s
    rescaled = not np.array_equal(W, W0)
    info = SolverInfo(
        name=sol.solver,
        status=sol.status,
        native_status=sol.native_status,
        build_s=build_s,
        solve_s=solve_s,
        iterations=sol.iterations,
        rescaled=rescaled,
        lmi_count=len(problem.blocks),
        reduced_from=full_count,
    )
    fams: dict[str, int] = {}
    for b in problem.blocks:
        fams[b.family] = fams.get(b.family, 0) + 1
    return Synthesis(
        model, data, dsol, info, uod_box, ctrl_box, tuple(notes), W, fams, ctrl
    )


def _cascade(
    data: DAData, W0: Array, backend: Backend
) -> tuple[LMISolution, Array, LMIProblem, Cascade]:
    """:func:`cascade` on one DA problem (``da_problem``, ``diagnose``)."""

    def explain(
        sol: LMISolution, proof: str | None, tried: Sequence[str]
    ) -> tuple[str, bool]:
        msg = diagnose(data, sol, proof=proof, tried=tried)
        return msg, msg.startswith(FIXED_GAIN_PROOF)

    return cascade(lambda W: da_problem(data, W), W0, backend, explain)


FIXED_GAIN_PROOF = "Lyapunov LMIs: infeasible at alpha"
"""How :func:`diagnose`'s message starts when a fixed gain cannot reach alpha
(X + alpha/2 I not Hurwitz for some vertex/branch): an infeasibility proof."""

Explain = Callable[[LMISolution, "str | None", Sequence[str]], tuple[str, bool]]
"""(solution, proof or None, tried) -> (message, the message is itself a proof)."""


def cascade(
    build: Callable[[Array], LMIProblem],
    W0: Array,
    backend: Backend,
    explain: Explain,
) -> tuple[LMISolution, Array, LMIProblem, Cascade]:
    """Solve a max-det DA problem or prove it infeasible (docs/decisions.md §4.y).

    Parameters
    ----------
    build : callable W -> LMIProblem
        The problem at the scaling x = W x' (``da_problem(data, W)`` for one
        DA; ``lmi.common.common_problem(datas, W)`` for one Q shared by
        several controllers, ``synthesis.switched``).
    W0 : (n, n) float
        The initial (diagonal) scaling.
    backend : Backend
        The chosen path.
    explain : callable (sol, proof, tried) -> (message, is_proof)
        The error message for an infeasible or stalled problem; ``is_proof``
        True when the message is itself an infeasibility proof (the fixed-gain
        eigenvalue test of :func:`diagnose`).

    The steps:

    1. the chosen path at the diagonal scaling W0, re-scaled twice by sqrtm(Q')
       of its last point while it is not "optimal" (docs/decisions.md §4.1);
    2. on a stall: a Farkas ray of the homogeneous (Lyapunov) family with
       Q >= I, found directly (``ClarabelBackend.farkas``), then phase 1 of
       that family: the proof when the log-det problem is only weakly
       infeasible (Q -> 0), the common case;
    3. phase 1 (max t, blocks >= t I) on the direct path, whose point gives a
       new scaling, and if t* < 0 a Farkas ray of all the blocks;
    4. the other path (cvxpy <-> direct) at the best scaling, re-scaled too,
       then the chosen path again at the phase-1 scaling.

    A confirmed ray raises InfeasibleError; if nothing is accepted, ``explain``
    decides: a proof raises InfeasibleError, else NumericallyHardError lists
    every attempt.
    """
    log = Cascade()
    direct = backend if isinstance(backend, ClarabelBackend) else ClarabelBackend()
    best: tuple[LMISolution, Array, LMIProblem] | None = None
    last = None

    def proven(sol: LMISolution, where: str) -> None:
        # a proof needs the ray and the data numpy checked it on; a backend
        # that says "infeasible" without them (another solver, a sub-problem)
        # is only a stall here, and the Farkas searches below take over
        check = sol.info.get("certificate")
        ok = getattr(check, "ok", False)
        if sol.status == "infeasible" and ok and "ray" in sol.info:
            raise InfeasibleError(
                explain(sol, f"{where}: {check.summary()}", log.tried)[0],
                certificate=check,
                conic=sol.info["conic"],
                ray=sol.info["ray"],
                tried=tuple(log.tried),
            )

    def path(be: Backend, W: Array, suffix: str = "") -> None:
        nonlocal best, last
        for k in range(3):
            problem = build(W)
            sol = log.run(None, be.solve, problem, suffix + (" re-scaled" if k else ""))
            last = sol
            proven(sol, "Farkas ray of the DA problem")
            if accepted(problem, sol):
                best = (sol, W, problem)
            if sol.status == "optimal" and best is not None and best[0] is sol:
                return
            W2 = sqrtm_scaling(W, sol.values.get("Q"))
            if W2 is None:
                return
            W = W2

    path(backend, W0)
    if best is None:
        log.escalated = True
        full = build(W0)
        hom = homogeneous_problem(full)
        if hom is not None:
            h = log.run(
                "Farkas ray of the Lyapunov family with Q >= I", direct.farkas, hom
            )
            proven(h, "ray of the constant-free family with Q >= I, so no Q > 0")
            h1 = log.run(
                "phase 1 of the Lyapunov family with Q >= I", direct.feasibility, hom
            )
            proven(h1, "ray of the constant-free family with Q >= I, so no Q > 0")
        p1 = log.run("phase 1 (max t, blocks >= t I)", direct.feasibility, full)
        proven(p1, "phase-1 ray of the DA problem")
        if p1.objective < 0:
            f = log.run("Farkas ray of the DA blocks", direct.farkas, full)
            proven(f, "ray of the DA blocks")
        W1 = sqrtm_scaling(W0, p1.values.get("Q")) if p1.objective > 0 else None
        other = _other_path(backend)
        path(other, W1 if W1 is not None else W0)
        if best is None and W1 is not None:
            path(backend, W1, " (phase-1 scaling)")
    if best is None:
        assert last is not None
        msg, is_proof = explain(last, None, log.tried)
        if is_proof:
            # the fixed-gain eigenvalue argument is a proof
            raise InfeasibleError(msg, tried=tuple(log.tried))
        raise NumericallyHardError(msg, tried=tuple(log.tried))
    sol, W, problem = best
    sol = dataclasses.replace(sol, info={**sol.info, "tried": tuple(log.tried)})
    return sol, W, problem, log


def diagnose(
    data: DAData,
    sol: LMISolution,
    proof: str | None = None,
    tried: list[str] | tuple[str, ...] = (),
) -> str:
    """Name the LMI family that fails and a next step (a next step in every message).

    A Lyapunov block X Q + Q X^T + alpha Q < 0 with fixed gains has a solution
    Q > 0 only if X + alpha/2 I is Hurwitz: that names the vertex and branch.
    """
    if sol.status == "infeasible" and proof:
        what = f"infeasible (certificate checked: {proof})"
    elif sol.status == "unbounded":
        what = "unbounded (the DA is not bounded: add UoD or state limits)"
    else:
        what = "numerically hard, not shown infeasible"
    attempts = f"; tried: {'; '.join(tried)}" if tried else ""
    lyap = "Lyapunov"
    if data.gains is not None:
        unsaturated = ("F",) * data.m
        for i, j in data.pairs:
            D = branch_feedback(data, unsaturated, j, data.gains)
            X = data.A[i] + data.B[i] @ D
            a_max = -2.0 * float(np.max(np.linalg.eigvals(X).real))
            if a_max <= data.alpha:
                return (
                    f"{lyap} LMIs: infeasible at alpha={data.alpha:g}"
                    + (f" (certificate checked: {proof})" if proof else "")
                    + f": the fixed gain F_{j + 1} "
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
        f"at alpha={data.alpha:g}{attempts}. Lower alpha, "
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
    # exogenous premises (a reference's states, Ex. 9.2.1, Thm 9.2.2): no state
    # gives h_i, so samples and runs draw the vertex blend (premise values
    # inside the bounds) as for a vertex plant (docs/decisions.md §11.e)
    if model.plant is None or not model.plant.has_state_premises_only:
        n0 = model.n - (0 if act is None else act.tau.size)
        return ClosedLoop.for_vertices(
            model.A[:, :n0, :n0] if act else model.A,
            model.A[:, :n0, n0:] if act else model.B,
            syn.sol.F,
            syn.data.u_max,
            tau,
            udot,
            groups=model.groups,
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
