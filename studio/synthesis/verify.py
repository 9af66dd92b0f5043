"""Independent checks of a Design and its graded verdict (never trust a solver status).

(a) every needed LMI re-evaluated with numpy at the returned point, in a
    coordinate-free form: for a Lyapunov block the margin is -lambda_max of
    Q^-1/2 (X Q + Q X^T + alpha Q) Q^-1/2 (a spare decay rate, 1/s), for a box it
    is 1 - m^T Q m / bound^2; all pairs (i, j) wherever the input matrices differ
    or the controller blends on other premises than the model (Thm 3.2.2), the
    diagonal i = j only where Thm 3.2.3 makes it exact;
(b) the claims sampled on the original nonlinear closed loop: V' <= -alpha V on
    shells of the LMI level eta0 (Thm 3.2.2/3.2.3) and V' < 0 on the enlarged band
    (Alg. 3.2.1 line 9);
(c) Monte-Carlo runs from random points of the DA (with a reachable actuator
    state |u| <= u_max) must keep what the design claims: V never increases (the
    run stays in the DA), V(t) <= V(0) e^(-alpha t) from inside eta0, and the state
    limits hold.

The verdict (docs/decisions.md §4): "certified" when (a) holds with margin, the
sector bounds are proven and the DA lies where the T-S model is exact, up to the
design's level; "refuted" when (b) or (c) finds a counterexample; otherwise
"sample-backed".
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tsstudio.arrays import Array
from tsstudio.ellipsoid import boundary_samples, interior_samples, level_values
from tsstudio.errors import SpecError
from tsstudio.lmi.setpoint import branch_feedback, branches, one_gain
from tsstudio.sim.integrate import plant_step, simulate_batch, stable_step
from tsstudio.sim.loop import ClosedLoop
from tsstudio.sim.parallel import map_parts, width
from tsstudio.synthesis.boxproof import VERIFY_BOX_BUDGET, BoxBudget, prove_level
from tsstudio.synthesis.design import (
    Design,
    Progress,
    Proof,
    Synthesis,
    Verification,
    state_limits,
)
from tsstudio.synthesis.level import vdot

__all__ = [
    "MIN_BACKING_RUNS",
    "Verification",
    "check_lmis",
    "exact_level",
    "monte_carlo",
    "needed_pairs",
    "nesting_checks",
    "prove",
    "verify",
]

MIN_BACKING_RUNS = 100
"""Monte-Carlo runs made when there is no proof and none were asked for."""
MC_ROW_STEPS = 1e8
"""Budget of one verification's Monte-Carlo: runs x steps per run (1000 runs
of pendulum/exp-1 take 1e6; ``bench/bench_mc.py``'s 1e4 runs 1e7)."""
MC_RUN_STEPS = 2e5
"""Budget of one run's steps (they are taken one after another: exp-1's run
has 1000, the VTOL's linear error gain at alpha 0.66 2.5e4). A loop too fast
for the budgets (huge gains: steps of 1e-7 s) gets fewer runs, or none
(``verify``)."""
VDOT_RTOL = 1e-7
"""Round-off allowance of a sampled V' claim, relative to |V'| + alpha V."""
MC_RTOL = 1e-6
"""Integrator allowance of a run's V claims, relative to V(0)."""
MC_SPAN = 16
"""Observation steps per exact-actuator step (``simulate_batch``'s ``span``): the
runs are observed at the plant's step (10 ms on the pendulum), integrated 160 ms
at a time, V within 4e-7 of V(0) of LSODA (docs/decisions.md §14.10)."""


def needed_pairs(syn: Synthesis) -> tuple[tuple[tuple[int, int], ...], str]:
    """The (i, j) pairs a certificate needs, and a note when they widen the design's.

    The diagonal i = j (Thm 2.2.3/3.2.3) is exact only with PDC premises (the
    controller blends as the model does) and a common input matrix; otherwise
    every pair (i, j) of Thm 2.2.2/3.2.2 that can be active is needed: all of
    them, or with vertex groups (``TSModel.groups``: the vertices that can be
    active together) exactly the pairs within a group, never all r^2. A
    symmetry reduction of the solve (``DAData.symmetry``) changes nothing
    here: every pair is checked. A linear law (``one_gain``: one F, an
    auxiliary H_j per controller) needs only the design's pairs: its loop
    sum_i h_i (A_i x + B_i sigma(F x)) has no controller blend.
    """
    data = syn.data
    if one_gain(data.linear, data.gains):
        return data.pairs, ""
    r = data.A.shape[0]
    groups = syn.model.groups
    ctrl = set(data.controllers)
    if groups is None:
        every = tuple((i, j) for i in range(r) for j in data.controllers)
        what = "all pairs"
    else:
        every = tuple(
            sorted({(i, j) for g in groups for i in g for j in g if j in ctrl})
        )
        what = "the pairs within a vertex group"
    if set(data.pairs) >= set(every):
        return data.pairs, ""
    if syn.controller_uod != syn.uod:
        return every, f" (approximate PDC: {what})"
    if not syn.model.common_B:
        return every, f" (input matrices differ: {what})"
    return data.pairs, ""


def _inv_sqrt(Q: Array) -> tuple[Array, Array]:
    lam, U = np.linalg.eigh(Q)
    return (U / np.sqrt(lam)) @ U.T, (U * np.sqrt(lam)) @ U.T


def check_lmis(design: Design, syn: Synthesis) -> tuple[float, str, int]:
    """(a): the smallest margin over every needed LMI, its label, and the LMI count.

    The pairs are ``needed_pairs``: the design's, widened to all (i, j) where
    the diagonal is not exact. A NaN margin fails (it is never skipped).
    """
    data = syn.data
    pairs, tag = needed_pairs(syn)
    Q = design.level.eta0 * np.linalg.inv(design.P)
    Si, S = _inv_sqrt(Q)
    m, n = data.m, data.n
    aug = data.augmented
    F, H, J = design.gains, design.H, design.J
    worst, label, count = np.inf, "", 0

    def take(margin: float, what: str) -> None:
        nonlocal worst, label, count
        count += 1
        if not np.isfinite(margin):
            margin = -np.inf  # NaN or inf: the LMI is not shown to hold
        if margin < worst:
            worst, label = margin, what

    brs = branches(data)
    lyap = _lyapunov_margins(data, pairs, brs, Si, S, design.alpha, F, H, J)
    if lyap.size:
        # every block counts; the first smallest (pairs outer, branches inner)
        count += lyap.size - 1
        k = int(np.argmin(lyap))
        i, j = pairs[k // len(brs)]
        br = brs[k % len(brs)]
        take(float(lyap[k]), f"Lyapunov i={i + 1} j={j + 1} s={''.join(br)}{tag}")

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
    for eta, mg in nesting_checks(design, syn):
        take(mg, f"nesting Q_q < Q_q+1 (Lemma 4.2.1) at eta={eta:.4g}")
    return worst, label, count


def _lyapunov_margins(
    data: object,
    pairs: tuple[tuple[int, int], ...],
    brs: list[tuple[str, ...]],
    Si: Array,
    S: Array,
    alpha: float,
    F: Array,
    H: Array | None,
    J: Array | None,
) -> Array:
    """-lambda_max of Q^-1/2 (X Q + Q X^T + alpha Q) Q^-1/2 for every (pair, branch).

    Batched: one stacked (K, n, n) eigvalsh; order pairs outer, branches inner.
    NaN or inf entries give -inf (never skipped).
    """
    n = data.n  # type: ignore[attr-defined]
    if not pairs or not brs:
        return np.zeros(0)
    ctrls = sorted({j for _, j in pairs})
    D = np.stack(
        [
            np.stack([branch_feedback(data, br, j, F, H, J) for j in ctrls])  # type: ignore[arg-type]
            for br in brs
        ]
    )  # (branches, controllers, m, n)
    cpos = {j: k for k, j in enumerate(ctrls)}
    ii = np.array([i for i, _ in pairs], dtype=int)
    jj = np.array([cpos[j] for _, j in pairs], dtype=int)
    out = np.empty((len(pairs), len(brs)))
    A, B = data.A, data.B  # type: ignore[attr-defined]
    eye = alpha * np.eye(n)
    step = max(1, 20000 // max(1, len(brs)))
    for lo in range(0, len(pairs), step):
        sl = slice(lo, lo + step)
        Xc = A[ii[sl]][:, None] + B[ii[sl]][:, None] @ D[:, jj[sl]].transpose(
            1, 0, 2, 3
        )  # (P, branches, n, n)
        X = Si @ Xc @ S
        M = X + np.swapaxes(X, -1, -2) + eye
        ok = np.all(np.isfinite(M), axis=(-1, -2))
        mg = np.full(ok.shape, -np.inf)
        if np.any(ok):
            mg[ok] = -np.linalg.eigvalsh(M[ok])[..., -1]
        out[sl] = mg
    return out.reshape(-1)


def nesting_checks(design: Design, syn: Synthesis) -> list[tuple[float, float]]:
    """(eta, margin) of the nesting LMI Q < Q_{q+1} of a nested level (Lemma 4.2.1).

    Checked at the LMI level eta0 and at the returned (enlarged) level (Alg.
    4.2.1 line 14); the margin is 1 - lambda_max(Q_{q+1}^-1/2 Q Q_{q+1}^-1/2)
    (coordinate-free, > 0 iff the DA lies strictly inside the enclosing one).
    Empty when the design is not a nested level. NaN reads -inf.
    """
    Qo = syn.data.nest
    if Qo is None:
        return []
    So, _ = _inv_sqrt(0.5 * (Qo + Qo.T))
    Pinv = np.linalg.inv(design.P)
    out = []
    for eta in (design.level.eta0, design.eta):
        M = So @ (eta * Pinv) @ So
        if np.all(np.isfinite(M)):
            mg = 1.0 - float(np.linalg.eigvalsh(0.5 * (M + M.T))[-1])
        else:
            mg = -np.inf
        out.append((float(eta), mg))
    return out


def _outside_enclosing(design: Design, syn: Synthesis) -> Array:
    """A state on the DA's boundary outside the enclosing DA (nesting fails).

    The generalised eigenvector of Q_{q+1}^-1 v = lambda (P/eta) v with the
    largest lambda (> 1 when the nesting fails), scaled to v^T (P/eta) v = 1.
    """
    import scipy.linalg

    E = np.linalg.inv(syn.data.nest)
    Pe = design.P / design.eta
    lam, V = scipy.linalg.eigh(0.5 * (E + E.T), 0.5 * (Pe + Pe.T))
    v = V[:, -1]
    return v / np.sqrt(float(v @ Pe @ v))


def exact_level(design: Design, syn: Synthesis) -> tuple[float, str]:
    """The largest level whose DA lies where the T-S model equals the plant.

    An SE-NL model is exact on its UoD (Def. 2.1.1), so X(P, eta) is covered
    while every premise state keeps its UoD bound on it: eta <= b_i^2 / (P^-1)_ii
    (the DA's extent along x_i, (3.5a)). A vertex model is the plant itself; a
    local (LO) model approximates it everywhere.
    """
    model = syn.model
    if model.plant is None:
        return np.inf, "the T-S model is the plant (given by its vertices)"
    if model.kind != "se-nl":
        return 0.0, "a local (LO) T-S model approximates the plant: no proof"
    Pinv = np.linalg.inv(design.P)
    level, what = np.inf, ""
    plant = model.plant
    if not plant.has_state_premises_only:
        # exogenous premises (Ex. 9.2.1): the model is exact for every state
        # while the reference keeps the UoD, a condition on the trajectory
        idx = plant.premise_state_index
        ext = [z for z, i in zip(plant.premise_names, idx, strict=True) if i is None]
        cond = ", ".join(
            f"{z} in [{model.uod[z][0]:.4g}, {model.uod[z][1]:.4g}]" for z in ext
        )
        return np.inf, (
            f"the premises {', '.join(ext)} are exogenous (a reference): exact for "
            f"every state while {cond} (Thm 9.2.2)"
        )
    for name, (lo, hi) in model.uod.items():
        if name not in model.state_names:
            return 0.0, f"premise {name} is not a state: the UoD cannot be kept"
        i = model.state_names.index(name)
        b = min(-lo, hi)
        cand = b**2 / Pinv[i, i]
        if cand < level:
            level, what = cand, f"|{name}| <= {b:.4g}"
    return level, (
        f"the DA keeps the UoD {what} (where the T-S model is the plant) up to "
        f"eta = {level:.4g}; beyond it only the box proof, on the nonlinear loop, "
        "certifies"
    )


def _bounds_proven(syn: Synthesis) -> tuple[bool, str]:
    model = syn.model
    if model.plant is None:
        return True, "no nonlinearities (vertex model)"
    if model.kind != "se-nl":
        return False, "local model: no sector bounds"
    sampled = [b.name for b in model.bounds if not getattr(b, "proven", False)]
    if sampled:
        return False, (
            "sector bounds of " + ", ".join(sampled) + " are sampled, not proven"
        )
    return True, "sector bounds proven by interval arithmetic (2.10)"


def _vdot_check(
    loop: ClosedLoop,
    P: Array,
    eta: float,
    eta0: float,
    alpha: float,
    samples: int,
    rng: np.random.Generator,
) -> tuple[bool, int, float, Array | None]:
    """(b): the V' claims on the DA boundary and four interior shells.

    Inside the LMI level eta0 the claim is V' <= -alpha V (Thm 3.2.2/3.2.3); on
    the enlarged band eta0 < V <= eta it is V' < 0 (Alg. 3.2.1 line 9). NaN
    fails. Returns (ok, samples, max V'/V, a counterexample state or None).
    """
    pts = [boundary_samples(P, eta, samples, rng)]
    for frac in (0.75, 0.5, 0.25, 0.05):
        pts.append(boundary_samples(P, frac * eta, max(samples // 4, 1), rng))
    x = np.concatenate(pts)
    w = loop.sample_weights(len(x), rng)
    vd = vdot(loop, P, x, w)
    V = level_values(P, x)
    inner = eta0 * (1 + 1e-9) >= V
    decay = vd + alpha * V <= VDOT_RTOL * (np.abs(vd) + alpha * V)
    bad = np.where(inner, ~decay, ~(vd < 0))
    ratio = vd / V
    max_ratio = float(np.max(ratio)) if np.all(np.isfinite(ratio)) else np.nan
    if np.any(bad):
        k = int(np.flatnonzero(bad)[np.argmax(np.nan_to_num(ratio[bad], nan=np.inf))])
        return False, len(x), max_ratio, x[k]
    return True, len(x), max_ratio, None


def mc_step(loop: ClosedLoop, A: Array, B: Array) -> float:
    """The step of ``monte_carlo``'s runs.

    With an actuator (3.10) the loop is integrated exactly (exponential
    integrator), observed at the plant's own step, MC_SPAN of them per
    integration step with the error in P's norm; else RK4 at its stable step.
    """
    if loop.tau is not None:
        return plant_step(loop, A, B)
    return stable_step(loop, A, B)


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
    eta0: float | None = None,
    alpha: float = 0.0,
    tol: float = MC_RTOL,
    report: Callable[[float], None] | None = None,
    workers: int = 2,
    dt: float | None = None,
) -> tuple[dict[str, int], Array]:
    """(c): runs of the nonlinear loop from random points of X(P, eta).

    A run violates the design's claims when V(x(t)) increases (it would leave
    its level set, and so the DA), when it starts inside the LMI level ``eta0``
    and V(t) > V(0) e^(-alpha t) (Thm 3.2.2/3.2.3), or when a state limit
    |x_i| <= b_i is broken; each within ``tol`` of V(0) for the integrator.
    Arrival by ``t_end`` is not a claim (a decay rate alpha promises V(0)
    e^(-alpha t_end), no more). The amplitude and rate of u are not checked:
    the loop saturates them by construction. ``dt``: the step, ``mc_step``'s
    unless given.

    Returns
    -------
    counts : dict
        ``runs``, ``violations`` and per claim ``left_da``, ``decay``,
        ``limits``; ``first``, the index of the first violating run (-1: none).
    x0 : (runs, n_hat) float
        The start states.
    """
    cand = interior_samples(P, eta, 8 * runs, rng)
    cand = cand[loop.reachable(cand)]
    x0 = cand[:runs]
    N = len(x0)
    w = loop.sample_weights(N, rng)
    exact = loop.tau is not None
    dt = mc_step(loop, A, B) if dt is None else dt
    every = 1 if exact else 5
    sl = state_limits or {}
    e0 = eta if eta0 is None else eta0

    def flags(idx: Array, rep: Callable[[float], None] | None = None) -> Array:
        """[increase, decay, limit] of the runs idx: (3, len(idx))."""
        xs = x0[idx]
        k = len(xs)
        increase = np.zeros(k, bool)
        decay = np.zeros(k, bool)
        limit = np.zeros(k, bool)
        V0 = level_values(P, xs)
        inner = e0 * (1 + 1e-9) >= V0
        prev = V0.copy()

        def observe(t: float, x: Array, xdot: Array | None) -> bool:
            nonlocal prev
            if rep is not None:
                rep(t / t_end)
            V = level_values(P, x)
            slack = tol * V0 + 1e-12 * eta
            increase[:] |= ~(prev + slack >= V)  # NaN (divergence) counts
            decay[:] |= inner & ~(V0 * np.exp(-alpha * t) + slack >= V)
            for i, b in sl.items():
                limit[:] |= ~(np.abs(x[:, i]) <= b * (1 + tol))
            prev = np.fmin(prev, V)
            return False

        simulate_batch(
            loop,
            xs,
            t_end,
            dt,
            w=None if w is None else w[idx],
            observe=observe,
            every=every,
            method="exact-actuator" if exact else "rk4",
            weight=P if exact else None,
            span=MC_SPAN if exact else 1,
        )
        return np.stack([increase, decay, limit])

    # the one dispatch (sim/parallel.py): the current dask cluster (progress as
    # parts finish), else forked workers from a single-threaded process (the
    # CLI), else here (the studio's server threads make fork unsafe); a first
    # part run here reports progress
    k = max(1, min(width(workers) if workers > 1 else 1, N // 2))
    parts = np.array_split(np.arange(N), k)
    out = map_parts(
        flags, parts, parent=lambda idx: flags(idx, report), progress=report
    )
    increase, decay, limit = np.concatenate(out, axis=1)
    bad = increase | decay | limit
    first = int(np.flatnonzero(bad)[0]) if bad.any() else -1
    return {
        "runs": int(N),
        "violations": int(bad.sum()),
        "left_da": int(increase.sum()),
        "decay": int(decay.sum()),
        "limits": int(limit.sum()),
        "first": first,
    }, x0


def prove(
    design: Design,
    syn: Synthesis,
    progress: Progress | None = None,
    box_budget: BoxBudget | None = VERIFY_BOX_BUDGET,
) -> Proof:
    """The proof half of ``verify``: (a), the nesting (Lemma 4.2.1), the bounds,
    the model's exactness and, where the LMIs do not certify the design's level,
    a box cover (``boxproof.prove_level``, within ``box_budget``; None: not
    tried) that may raise the certified level. No sampling: this is what the
    verdict "certified" rests on (architecture §6a), and it is known at once.
    """
    eta0 = design.level.eta0
    reasons: list[str] = []
    margin, binding, count = check_lmis(design, syn)
    lmi_ok = bool(margin > 0)
    reasons.append(
        f"LMIs: all {count} needed hold, smallest margin {margin:.2g} ({binding})"
        if lmi_ok
        else f"LMIs: {binding} fails (margin {margin:.2g})"
    )
    nest = nesting_checks(design, syn)
    nest_counter = None
    if nest:
        reasons.append(
            "nesting (Lemma 4.2.1): Q < Q_q+1 "
            + ", ".join(
                f"{'holds' if mg > 0 else 'FAILS'} at eta = {eta:.4g} (margin {mg:.3g})"
                for eta, mg in nest
            )
        )
        if not nest[-1][1] > 0:
            nest_counter = _outside_enclosing(design, syn)
    proven, why = _bounds_proven(syn)
    reasons.append(f"bounds: {why}")
    exact, why = exact_level(design, syn)
    reasons.append(f"model: {why}")
    certified_level = float(min(eta0, exact)) if lmi_ok and proven else 0.0
    if box_budget is not None and certified_level < design.eta * (1 - 1e-12):
        if progress is not None:
            progress("verification: box proof", 0.55)
        bproof = prove_level(design, syn, box_budget, lo=certified_level)
        if bproof.level > certified_level:
            certified_level = bproof.level
        reasons.append(bproof.line())
    certified = certified_level >= design.eta * (1 - 1e-12)
    if certified:
        reasons.append(f"level: certified up to the design's eta = {design.eta:.4g}")
    else:
        reasons.append(
            f"level: certified up to eta = {certified_level:.4g}, "
            f"the design claims eta = {design.eta:.4g}"
        )
    return Proof(
        certified=bool(certified),
        certified_level=certified_level,
        min_margin=float(margin),
        binding=binding,
        lmi_checked=count,
        lmi_ok=lmi_ok,
        bounds_proven=proven,
        reasons=tuple(reasons),
        counterexample=None
        if nest_counter is None
        else tuple(map(float, nest_counter)),
    )


def _within_budget(
    runs: int, dt: float, t_end: float, certified: bool, reasons: list[str]
) -> int:
    """The Monte-Carlo runs that fit ``MC_RUN_STEPS`` and ``MC_ROW_STEPS`` at
    steps of ``dt``.

    Fewer than asked are said in ``reasons``; none fit: a certified design
    rests on its proof (said), one without a proof cannot be backed by samples
    and raises SpecError naming ``design.mc_t_end``.
    """
    steps = int(np.ceil(t_end / dt))
    fit = int(MC_ROW_STEPS // steps) if steps <= MC_RUN_STEPS else 0
    if fit >= runs:
        return runs
    why = (
        f"a run of {t_end:g} s needs {steps:.3g} steps of {dt:.3g} s (the closed "
        f"loop's fastest mode); the budgets are {MC_RUN_STEPS:.0e} steps a run, "
        f"{MC_ROW_STEPS:.0e} in all"
    )
    if fit >= 1:
        reasons.append(f"Monte-Carlo: {fit} of the {runs} runs asked for made: {why}")
        return fit
    if certified:
        reasons.append(f"Monte-Carlo: not run ({why}); the verdict rests on the proof")
        return 0
    raise SpecError(
        f"design.mc_t_end = {t_end:g} s: {why}, and the design has no proof, so "
        "it needs Monte-Carlo runs; lower mc_t_end to at most "
        f"{MC_RUN_STEPS * dt:.3g} s or make the loop slower (a lower alpha, "
        "fixed gains)"
    )


def verify(
    design: Design,
    syn: Synthesis,
    loop: ClosedLoop,
    progress: Progress | None = None,
    samples: int | None = None,
    mc_runs: int | None = None,
    box_budget: BoxBudget | None = VERIFY_BOX_BUDGET,
    on_proof: Callable[[Proof], None] | None = None,
    proof: Proof | None = None,
) -> Verification:
    """All three checks and the graded verdict that goes into the Design.

    ``prove`` first (``on_proof`` receives its result before the sampled checks
    start: a studio shows a proof's verdict at once; ``proof``: that result,
    made already for this very design and ``box_budget``, neither made nor told
    again), then the sampled V' claims (b) and the Monte-Carlo runs (c), which
    can only refute.
    """
    spec = design.spec
    rng = np.random.default_rng(spec.seed + 1)
    eta0 = design.level.eta0
    if proof is None:
        proof = prove(design, syn, progress, box_budget)
        if on_proof is not None:
            on_proof(proof)
    reasons = list(proof.reasons)
    certified = proof.certified
    nest_counter = (
        None if proof.counterexample is None else np.asarray(proof.counterexample)
    )
    if progress is not None:
        progress("verification: sampled V'", 0.6)
    vd_ok, vd_n, vd_ratio, vd_counter = _vdot_check(
        loop, design.P, design.eta, eta0, design.alpha, samples or spec.samples, rng
    )
    reasons.append(
        f"V': the claim holds on {vd_n} samples (max V'/V = {vd_ratio:.3g})"
        if vd_ok
        else f"V': the claim fails at x = {np.round(vd_counter, 6).tolist()}"
    )
    if progress is not None:
        progress("verification: Monte-Carlo", 0.75)
    runs = spec.mc_runs if mc_runs is None else mc_runs
    if runs == 0 and not certified:
        runs = MIN_BACKING_RUNS
        reasons.append(
            f"Monte-Carlo: no runs were asked for and there is no proof: {runs} made"
        )

    def report(frac: float) -> None:
        if progress is not None:
            progress("verification: Monte-Carlo", 0.75 + 0.25 * frac)

    mc: dict[str, int] = {"runs": 0, "violations": 0, "first": -1}
    x0 = np.zeros((0, design.P.shape[0]))
    if runs > 0:
        dt = mc_step(loop, syn.model.A, syn.model.B)
        runs = _within_budget(runs, dt, spec.mc_t_end, certified, reasons)
        if runs > 0:
            mc, x0 = monte_carlo(
                loop,
                design.P,
                design.eta,
                runs,
                spec.mc_t_end,
                syn.model.A,
                syn.model.B,
                rng,
                state_limits(spec.x_max, design.state_names),
                eta0=eta0,
                alpha=design.alpha,
                report=report,
                dt=dt,
            )
    mc_counter = None if mc["first"] < 0 else x0[mc["first"]]
    if mc["runs"]:
        kinds = ", ".join(
            f"{mc[k]} {k.replace('_', ' ')}" for k in ("left_da", "decay", "limits")
        )
        reasons.append(
            f"Monte-Carlo: {mc['violations']} of {mc['runs']} runs of "
            f"{spec.mc_t_end:g} s violate a claim ({kinds})"
            + (
                ""
                if mc_counter is None
                else f"; first from x0 = {np.round(mc_counter, 6).tolist()}"
            )
        )
    counter = vd_counter if vd_counter is not None else mc_counter
    if counter is None and nest_counter is not None:
        counter = nest_counter
        reasons.append(
            "nesting: the DA leaves the enclosing level's at x = "
            f"{np.round(nest_counter, 6).tolist()}"
        )
    if counter is not None:
        verdict = "refuted"
    elif certified:
        verdict = "certified"
    else:
        verdict = "sample-backed"
    return Verification(
        certificate_ok=bool(certified),
        min_margin=proof.min_margin,
        binding=proof.binding,
        lmi_checked=proof.lmi_checked,
        vdot_ok=vd_ok,
        vdot_samples=vd_n,
        vdot_max_ratio=vd_ratio,
        mc_runs=mc["runs"],
        mc_violations=mc["violations"],
        mc_details={k: int(v) for k, v in mc.items() if k != "first"},
        mc_t_end=spec.mc_t_end,
        verdict=verdict,
        reasons=tuple(reasons),
        certified_level=proof.certified_level,
        counterexample=None if counter is None else tuple(map(float, counter)),
        lmi_ok=proof.lmi_ok,
        bounds_proven=proof.bounds_proven,
    )
