"""Independent checks of a Design (never trust a solver status).

(a) every LMI of the design re-evaluated with numpy at the returned point, in
    a coordinate-free form: for a Lyapunov block the margin is -lambda_max of
    Q^-1/2 (X Q + Q X^T + alpha Q) Q^-1/2 (an extra decay rate, 1/s), for a box
    it is 1 - m^T Q m / bound^2;
(b) V' = 2 x^T P f(x) sampled on the DA boundary and on interior shells of the
    original nonlinear closed loop;
(c) Monte-Carlo: trajectories from random points of the DA (with a physically
    reachable actuator state |u| <= u_max) must stay in the DA, keep every
    limit and converge.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from tsstudio.arrays import Array
from tsstudio.ellipsoid import boundary_samples, interior_samples, level_values
from tsstudio.lmi.setpoint import branch_feedback, branches
from tsstudio.sim.integrate import simulate_batch, stable_step
from tsstudio.sim.loop import ClosedLoop
from tsstudio.sim.parallel import run_forked
from tsstudio.synthesis.design import (
    Design,
    Progress,
    Synthesis,
    Verification,
    state_limits,
)
from tsstudio.synthesis.level import vdot

__all__ = ["Verification", "check_lmis", "monte_carlo", "verify"]



def _inv_sqrt(Q: Array) -> tuple[Array, Array]:
    lam, U = np.linalg.eigh(Q)
    return (U / np.sqrt(lam)) @ U.T, (U * np.sqrt(lam)) @ U.T


def check_lmis(design: Design, syn: Synthesis) -> tuple[float, str, int]:
    """(a): the smallest margin over every LMI, its label, and the LMI count.

    The pairs are the design's, except when the controller blends on another
    UoD than the model (approximate PDC): then h_j != h_i and only all pairs
    (i, j) certify the loop (Thm 3.2.2), so all pairs are checked.
    """
    data = syn.data
    r = data.A.shape[0]
    pdc_exact = syn.controller_uod == syn.uod
    pairs = (
        data.pairs
        if pdc_exact
        else tuple((i, j) for i in range(r) for j in sorted({j for _, j in data.pairs}))
    )
    tag = "" if pdc_exact else " (approximate PDC: all pairs)"
    Q = design.level.eta0 * np.linalg.inv(design.P)
    Si, S = _inv_sqrt(Q)
    m, n = data.m, data.n
    aug = data.augmented
    F, H, J = design.gains, design.H, design.J
    worst, label, count = np.inf, "", 0

    def take(margin: float, what: str) -> None:
        nonlocal worst, label, count
        count += 1
        if margin < worst:
            worst, label = margin, what

    for i, j in pairs:
        for br in branches(data):
            D = branch_feedback(data, br, j, F, H, J)
            X = Si @ (data.A[i] + data.B[i] @ D) @ S
            M = X + X.T + design.alpha * np.eye(n)
            take(
                -float(np.linalg.eigvalsh(M)[-1]),
                f"Lyapunov i={i + 1} j={j + 1} s={''.join(br)}{tag}",
            )

    def box(vec: Array, bound: float, what: str, Qx: Array = Q) -> None:
        take(1.0 - float(vec @ Qx @ vec) / bound**2, what)

    for j in sorted({j for _, j in data.pairs}):
        unsaturated = branch_feedback(data, ("F",) * m, j, F)
        for l in range(m):
            if data.saturation == "over":
                box(H[j][l], data.u_max[l], f"amplitude box j={j + 1}")
                if aug:
                    box(J[j][l], data.udot_max[l], f"rate box j={j + 1}")
            else:
                box(F[j][l], data.u_max[l], f"input box j={j + 1}")
                if aug:
                    box(unsaturated[l], data.udot_max[l], f"rate box j={j + 1}")
    for b in data.boxes:
        box(b.vector, b.bound, f"{b.family} {b.label}")
    # physical limits must also hold at the enlarged level (Alg. 3.2.1 line 10)
    Qe = design.eta * np.linalg.inv(design.P)
    for i, bound in state_limits(design.spec.x_max, design.state_names).items():
        g = np.zeros(n)
        g[i] = 1.0
        name = design.state_names[i]
        box(g, bound, f"state limit {name} at eta={design.eta:.4g}", Qe)
    return worst, label, count


def _vdot_check(
    loop: ClosedLoop, P: Array, eta: float, samples: int, rng: np.random.Generator
) -> tuple[bool, int, float]:
    """(b): V' < 0 on the boundary (``samples``) and four interior shells."""
    pts = [boundary_samples(P, eta, samples, rng)]
    for frac in (0.75, 0.5, 0.25, 0.05):
        pts.append(boundary_samples(P, frac * eta, max(samples // 4, 1), rng))
    x = np.concatenate(pts)
    w = loop.sample_weights(len(x), rng)
    vd = vdot(loop, P, x, w)
    ratio = vd / level_values(P, x)
    return bool(np.all(vd < 0)), len(x), float(np.max(ratio))


def monte_carlo(
    loop: ClosedLoop,
    P: Array,
    eta: float,
    runs: int,
    t_end: float,
    A: Array,
    B: Array,
    rng: np.random.Generator,
    state_limits: dict[int, float] | None = None,
    uod_limits: dict[int, float] | None = None,
    converge: float = 1e-2,
    tol: float = 1e-6,
    report: Callable[[float], None] | None = None,
    workers: int = 2,
) -> dict[str, int]:
    """(c): counts of runs that left the DA, broke a limit or did not converge."""
    n = loop.n
    cand = interior_samples(P, eta, 8 * runs, rng)
    cand = cand[loop.reachable(cand)]
    x0 = cand[:runs]
    N = len(x0)
    w = loop.sample_weights(N, rng)
    dt = stable_step(loop, A, B)
    sl = state_limits or {}
    ul = uod_limits or {}

    def flags(idx: Array, rep: Callable[[float], None] | None = None) -> Array:
        """[left DA, limit, UoD exit, not converged] of the runs idx: (4, len(idx))."""
        xs = x0[idx]
        k = len(xs)
        left = np.zeros(k, bool)
        limit = np.zeros(k, bool)
        uod = np.zeros(k, bool)
        V = level_values(P, xs)

        def observe(t: float, x: Array, xdot: Array) -> bool:
            nonlocal V
            if rep is not None:
                rep(t / t_end)
            V = level_values(P, x)
            left[:] |= ~(eta * (1 + tol) >= V)  # NaN (divergence) counts
            for i, b in sl.items():
                limit[:] |= ~(np.abs(x[:, i]) <= b * (1 + tol))
            for i, b in ul.items():
                uod[:] |= ~(np.abs(x[:, i]) <= b * (1 + tol))
            if loop.tau is not None:
                limit[:] |= np.any(np.abs(x[:, n:]) > loop.u_max * (1 + tol), axis=1)
                if loop.udot_max is not None:
                    limit[:] |= np.any(
                        np.abs(xdot[:, n:]) > loop.udot_max * (1 + tol), axis=1
                    )
            return bool(np.all(1e-2 * converge * eta > V))

        simulate_batch(
            loop,
            xs,
            t_end,
            dt,
            w=None if w is None else w[idx],
            observe=observe,
            every=5,
        )
        return np.stack([left, limit, uod, ~(converge * eta >= V)])

    # both cores through forked workers, but only from a single-threaded process
    # (the CLI); the studio's server threads make fork unsafe
    parts = np.array_split(np.arange(N), workers)
    if workers > 1 and 2 * workers <= N and threading.active_count() == 1:
        out = run_forked(flags, parts, parent=lambda idx: flags(idx, report))
    else:
        out = [flags(np.arange(N), report)]
    left, limit, uod, not_conv = np.concatenate(out, axis=1)
    bad = left | limit | uod | not_conv
    return {
        "runs": int(N),
        "violations": int(bad.sum()),
        "left_da": int(left.sum()),
        "limits": int(limit.sum()),
        "uod_exits": int(uod.sum()),
        "not_converged": int(not_conv.sum()),
    }


def verify(
    design: Design,
    syn: Synthesis,
    loop: ClosedLoop,
    progress: Progress | None = None,
    samples: int | None = None,
    mc_runs: int | None = None,
) -> Verification:
    """All three checks; the verdict goes into the Design."""
    spec = design.spec
    rng = np.random.default_rng(spec.seed + 1)
    margin, binding, count = check_lmis(design, syn)
    if progress is not None:
        progress("verification: sampled V'", 0.6)
    vd_ok, vd_n, vd_ratio = _vdot_check(
        loop, design.P, design.eta, samples or spec.samples, rng
    )
    if progress is not None:
        progress("verification: Monte-Carlo", 0.75)
    limits = state_limits(spec.x_max, design.state_names)
    # the un-enlarged DA lies in the UoD (Thm 3.2.1): trajectories must stay there
    uod_limits = (
        {}
        if design.eta > design.level.eta0 or not spec.uod_in_lmi
        else {i: b for i, b in syn.model.premise_state_bounds().items()}
    )
    runs = spec.mc_runs if mc_runs is None else mc_runs

    def report(frac: float) -> None:
        if progress is not None:
            progress("verification: Monte-Carlo", 0.75 + 0.25 * frac)

    mc = (
        monte_carlo(
            loop,
            design.P,
            design.eta,
            runs,
            spec.mc_t_end,
            syn.model.A,
            syn.model.B,
            rng,
            limits,
            uod_limits,
            report=report,
        )
        if runs > 0
        else {"runs": 0, "violations": 0}
    )
    return Verification(
        certificate_ok=bool(margin > 0),
        min_margin=float(margin),
        binding=binding,
        lmi_checked=count,
        vdot_ok=vd_ok,
        vdot_samples=vd_n,
        vdot_max_ratio=vd_ratio,
        mc_runs=mc["runs"],
        mc_violations=mc["violations"],
        mc_details=mc,
        mc_t_end=spec.mc_t_end,
    )
