"""Algorithm 3.2.1: critical level value (Sec. 3.2).

Part 1 (lines 1-6): optimise the UoD so that det Q is largest (a 1-D bounded
search per premise, coordinate search for several). Part 2 (lines 7-11):
enlarge the level eta while V' = 2 x^T P f(x) < 0 on samples of the boundary
dX(P, eta) of the ORIGINAL nonlinear closed loop (both saturations, actuator)
and the physical state limits (3.5a) still hold with Q = (P/eta)^-1.
"""

from __future__ import annotations

import numpy as np
from scipy import optimize

from tsstudio.arrays import Array
from tsstudio.ellipsoid import boundary_samples, level_values
from tsstudio.errors import InfeasibleError, SpecError
from tsstudio.model.tsmodel import TSModel
from tsstudio.sim.loop import ClosedLoop
from tsstudio.synthesis.design import DesignSpec, Synthesis, state_limits
from tsstudio.synthesis.solve import Backend, solve_da

__all__ = ["enlarge", "nesting_margin", "optimize_uod", "vdot"]



def vdot(loop: ClosedLoop, P: Array, x: Array, w: Array | None = None) -> Array:
    """V'(x) = 2 x^T P f(x) on the nonlinear loop, batched (Alg. 3.2.1 line 9)."""
    return 2.0 * np.einsum("ni,ni->n", x @ P, loop.rhs(x, w))  # one GEMM


def nesting_margin(P_in: Array, eta_in: float, P_out: Array, eta_out: float) -> float:
    """min eig(P_in/eta_in - P_out/eta_out): > 0 iff X(P_in, eta_in) lies strictly
    inside X(P_out, eta_out) (Lemma 4.2.1; Table 4.1, last column)."""
    M = np.asarray(P_in) / eta_in - np.asarray(P_out) / eta_out
    return float(np.linalg.eigvalsh(0.5 * (M + M.T))[0])


def optimize_uod(
    spec: DesignSpec, backend: Backend, sweep: int = 9, xatol: float = 1e-3
) -> tuple[Synthesis, tuple[tuple[float, float], ...]]:
    """Alg. 3.2.1 part 1: the UoD maximising det Q, (3.31).

    For each premise in ``spec.uod_search`` a coarse sweep over its range
    (0 < x_max <= physical bound) brackets the maximum and a bounded scalar
    search refines it; several premises are searched coordinate-wise (two
    passes). Infeasible candidates count as det Q = 0.

    Returns the best synthesis and the trace of (bound, det Q) evaluations.
    """
    uod = dict(spec.uod)
    trace: list[tuple[float, float]] = []
    cache: dict[tuple, Synthesis | None] = {}

    def solve(cand: dict) -> Synthesis | None:
        key = tuple(
            sorted((k, round(float(np.max(np.abs(v))), 12)) for k, v in cand.items())
        )
        if key not in cache:
            try:
                cache[key] = solve_da(spec, uod=cand, backend=backend)
            except InfeasibleError:
                cache[key] = None
        return cache[key]

    for name, rng in spec.uod_search.items():
        lo, hi = float(rng[0]), float(rng[1])
        if not 0 < lo < hi:
            raise SpecError(f"uod_search.{name} = {list(rng)}: need 0 < lo < hi")
    passes = 1 if len(spec.uod_search) == 1 else 2
    for _ in range(passes):
        for name, rng in spec.uod_search.items():
            lo, hi = float(rng[0]), float(rng[1])

            def neg_logdet(b: float, name: str = name) -> float:
                syn = solve({**uod, name: b})
                det = 0.0 if syn is None else syn.det_Q
                trace.append((float(b), det))
                return -np.log(det) if det > 0 else 1e6

            grid = np.linspace(lo, hi, sweep)
            vals = [neg_logdet(b) for b in grid]
            k = int(np.argmin(vals))
            a, c = grid[max(k - 1, 0)], grid[min(k + 1, sweep - 1)]
            res = optimize.minimize_scalar(
                neg_logdet, bounds=(a, c), method="bounded", options={"xatol": xatol}
            )
            best = float(res.x) if res.fun <= vals[k] else float(grid[k])
            uod[name] = best
    best_syn = solve(uod)
    if best_syn is None:
        raise InfeasibleError(
            "UoD search (Alg. 3.2.1 part 1): no feasible UoD in the range"
        )
    return best_syn, tuple(trace)


def enlarge(
    loop: ClosedLoop,
    P: Array,
    eta0: float,
    model: TSModel,
    x_max: dict[str, float],
    samples: int,
    step: float,
    rng: np.random.Generator,
    eta_cap: float = 1e3,
    nest: Array | None = None,
) -> tuple[float, str]:
    """Alg. 3.2.1 part 2: the largest eta (steps of ``step``) passing the sampled check.

    ``nest`` (P_{q+1}/eta_{q+1} of an enclosing level, Alg. 4.2.1 line 14) adds
    the stop condition min eig(P/eta - nest) > 0 that keeps the DA nested in it
    (Lemma 4.2.1).

    Returns
    -------
    eta : float
        The last level that passed (line 11), at least ``eta0``.
    stop : str
        Why the enlargement stopped.
    """
    unit = boundary_samples(P, 1.0, samples, rng)
    w = loop.sample_weights(samples, rng)
    Pinv = np.linalg.inv(P)
    eta_phys = np.inf
    for i, bound in state_limits(x_max, model.state_names).items():
        eta_phys = min(eta_phys, bound**2 / Pinv[i, i])
    eta = eta0
    k = 0
    while True:
        cand = eta0 + (k + 1) * step
        if cand > eta_phys:
            return eta, f"state limit (3.5a) at eta={cand:.4g}"
        if cand > eta_cap * eta0:
            return eta, f"cap eta={eta_cap * eta0:g}"
        if nest is not None and not nesting_margin(P, cand, nest, 1.0) > 0:
            return eta, f"nesting (Lemma 4.2.1) at eta={cand:.4g}"
        x = np.sqrt(cand) * unit
        vd = vdot(loop, P, x, w)
        if not np.all(vd < 0):  # NaN fails too
            worst = int(np.argmax(np.nan_to_num(vd / level_values(P, x), nan=np.inf)))
            return eta, (
                f"V' >= 0 at eta={cand:.4g} (sample {worst}: "
                f"x={np.round(x[worst], 4).tolist()})"
            )
        eta = cand
        k += 1
