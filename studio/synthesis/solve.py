"""One DA LMI solve for a UoD (Alg. 3.2.1 lines 3-5): model, boxes, scaling, pairs.

The DA LMIs (Thm 3.2.2/3.2.3, Prop. 3.2.1, Lemma 2.2.2) with UoD and state boxes
(3.5a), a diagonal then sqrtm re-scaling, and a diagnosis naming the failing family.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from tsstudio.arrays import Array
from tsstudio.errors import InfeasibleError, SpecError
from tsstudio.lmi.backends import ClarabelBackend, CvxpyBackend, get_backend
from tsstudio.lmi.problem import LMISolution
from tsstudio.lmi.setpoint import (
    BoxRow,
    DAData,
    branch_feedback,
    branches,
    da_problem,
    decode,
)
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

__all__ = ["build_loop", "build_model", "diagnose", "lyapunov_pairs", "solve_da"]


Backend = ClarabelBackend | CvxpyBackend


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


def _boxes(spec: DesignSpec, model: TSModel) -> tuple[BoxRow, ...]:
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


def lyapunov_pairs(spec: DesignSpec, model: TSModel) -> tuple[tuple[int, int], ...]:
    """Lyapunov pairs: i = j needs PDC and a common input matrix (Thm 2.2.3/3.2.3)."""
    r = model.r
    diag = tuple((i, i) for i in range(r))
    every = tuple((i, j) for i in range(r) for j in range(r))
    if spec.pairs == "diagonal":
        if not model.common_B:
            spread = float(np.max(np.abs(model.B - model.B[:1])))
            raise SpecError(
                "design.pairs = 'diagonal': the i = j form (Thm 2.2.3/3.2.3) is "
                "exact only with a common input matrix, and this model's B_i differ "
                f"(max |B_i - B_1| = {spread:.3g}); use 'auto' or 'all' (with a "
                "rate limit u_dot_max the augmented model's input matrix is common)"
            )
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
    backend = backend or get_backend(spec.backend)
    uod_box = _as_box(uod if uod is not None else spec.uod)
    model = build_model(spec, uod_box)
    ctrl_box = _as_box(spec.controller_uod) if spec.controller_uod else uod_box
    ctrl = model if ctrl_box == uod_box else build_model(spec, ctrl_box)
    notes: list[str] = []
    pdc_exact = ctrl_box == uod_box
    F = fixed_gains(spec, model, ctrl)
    pairs = lyapunov_pairs(spec, model)
    if not pdc_exact and all(i == j for i, j in pairs):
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
    # Diagonal scaling is not always enough (docs/decisions.md §4.1): re-scale by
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
    """Name the LMI family that fails and a next step (a next step in every message).

    A Lyapunov block X Q + Q X^T + alpha Q < 0 with fixed gains has a solution
    Q > 0 only if X + alpha/2 I is Hurwitz: that names the vertex and branch.
    """
    what = {
        "infeasible": "infeasible",
        "unbounded": "unbounded (the DA is not bounded: add UoD or state limits)",
    }.get(sol.status, f"infeasible or numerically hard ({sol.native_status})")
    lyap = "Lyapunov"
    if data.gains is not None:
        unsaturated = ("F",) * data.m
        for i, j in data.pairs:
            D = branch_feedback(data, unsaturated, j, data.gains)
            X = data.A[i] + data.B[i] @ D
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
