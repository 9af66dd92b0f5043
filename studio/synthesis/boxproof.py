"""A box-cover proof of a DA level beyond the LMI level and beyond the UoD (issue 9).

The LMIs of Thm 3.2.2/3.2.3 certify X(P, eta0) only where the SE-NL model is exact
(its UoD, Def. 2.1.1, Thm 3.2.1), and Alg. 3.2.1 part 2 enlarges the level on
samples only. Here, with P and the gains F_j fixed, a level eta is proven for the
nonlinear loop by covering the premise region the DA reaches with boxes:

* the premises are states; X(P, eta) reaches |z_i| <= sqrt(eta (P^-1)_ii) along
  premise state i (the extent of (3.5a)); that box is the root of the cover, and a
  box the projected ellipse {z : z^T (eta P^-1)_zz^-1 z <= 1} misses is dropped
  (the exact minimum of the quadratic over the box, with a margin);
* on a box B every nonlinearity is enclosed by interval arithmetic
  (``bounds.proven_bounds``), so the quasi-LPV form (2.6), multilinear in theta,
  lies in the hull of the vertices A_i^B, B_i^B (2.10)-(2.14) built on B (the
  actuator augmentation (3.11)-(3.12) is added);
* the controller blends as it really does: its memberships (2.11), clipped to its
  own UoD, range over intervals on B, and the blended gain sum_j h_j F_j (2.16),
  (3.13) lies in the hull of the gains at the corners of that weight box;
* the saturations lie in the polytope of Lemma 2.2.1/3.2.1 ((2.24), (3.15)-(3.17))
  for auxiliary gains H (and J) with |H x| <= u_max (|J x| <= u_dot_max) on the
  whole DA at the level ((2.26), (3.18), Lemma 2.2.3 (2.41) with Q = eta P^-1);
* so V' <= -alpha V on X(P, eta) with z in B when, for every plant vertex i,
  controller corner c and branch s, M = X^T P + P X + alpha P <= -eps P with
  X = A_i^B + B_i^B D_{c,s} (the Lyapunov condition (3.19)/(3.26), P fixed). A box
  off the origin needs it only on the cone of directions its states take,
  eta x_k^2 >= a_k^2 x^T P x (a_k = min |z_k| on B): by the S-procedure
  M + tau N <= -eps P for one tau >= 0 (tau from a grid: any tau is a proof).

The auxiliary gains: the design's H_j, J_j satisfy their boxes only at eta0 (they
are tight at the log-det optimum), so beyond it they are re-chosen. With P and F
fixed every condition is linear in (H, J): one small SDP per level over the
vertices of the root box (maximise the spare decay rate subject to the boxes at
eta), and, for a box where that common choice fails, one SDP of that box (with its
S-procedure multipliers). Every solver answer is re-checked with numpy
eigenvalues; a solver status is never a proof.

Failing boxes are bisected on their widest premise (relative to the root) within a
budget of boxes, depth and seconds; the level holds when every box passes, and the
largest level is searched by bisection on eta. The claim proven is V' <= -alpha V
on the whole X(P, eta) (the decay rate of the LMIs, not only V' < 0 beyond eta0),
with the state limits (3.5a) at eta.

Soundness: the enclosures are outward rounded; the eigenvalue checks keep a margin
eps = 1e-6 + 1e-9 ||M|| (in decay rate, 1/s) that absorbs the rounding of the
float matrix products; a check that cannot be made (no interval form, exogenous
premises, a local or vertex model) gives no proof.
"""

from __future__ import annotations

import itertools
import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from tsstudio.arrays import Array
from tsstudio.lmi.setpoint import DAData, branch_feedback, branches
from tsstudio.model.bounds import enclose, proven_bounds
from tsstudio.model.tsmodel import SectorBlending, TSModel
from tsstudio.plants.base import Nonlinearity, Plant
from tsstudio.synthesis.design import Design, Synthesis, state_limits

__all__ = [
    "VERIFY_BOX_BUDGET",
    "BoxBudget",
    "BoxProof",
    "LevelCheck",
    "check_level",
    "prove_level",
]

EIG_ABS = 1e-6
"""Absolute eigenvalue margin of the Lyapunov checks (spare decay rate, 1/s)."""
EIG_REL = 1e-9
"""Eigenvalue margin relative to the norm of the checked matrix."""
BOX_RTOL = 1e-7
"""Relative margin of the saturation and state boxes."""
TAU_GRID = np.concatenate([[0.0], np.logspace(-5, 2, 36)])
"""S-procedure multipliers tried, relative to ||M|| / ||N||."""


@dataclass(frozen=True, slots=True)
class BoxBudget:
    """Budget of the proof: boxes and depth per level, seconds and levels in all."""

    max_boxes: int = 400
    max_depth: int = 10
    seconds: float = 8.0
    levels: int = 7
    """Bisection steps on eta after the first try at the design's level."""
    box_sdp: bool = True
    """Re-choose H, J on a box where the level's common choice fails."""


VERIFY_BOX_BUDGET = BoxBudget(max_boxes=200, max_depth=10, seconds=4.0, levels=4)
"""The budget ``verify`` spends on a design the LMIs do not certify (~4 s, per call)."""


@dataclass(frozen=True, slots=True)
class LevelCheck:
    """The outcome of the cover at one level."""

    eta: float
    ok: bool
    boxes: int
    """Boxes checked (passed, failed or split)."""
    depth: int
    """Deepest bisection reached."""
    seconds: float
    reason: str
    gains: str = ""
    """Which auxiliary gains were used: the design's or re-chosen."""


@dataclass(frozen=True, slots=True)
class BoxProof:
    """The largest level proven by a box cover (0: none) and the evidence."""

    level: float
    boxes: int
    """Boxes of the cover at the proven level."""
    depth: int
    seconds: float
    reason: str
    tried: tuple[LevelCheck, ...] = field(default_factory=tuple)

    def line(self) -> str:
        """One reason line for the verdict."""
        return (
            f"box proof: {self.reason}; {self.boxes} boxes, depth {self.depth}, "
            f"{self.seconds:.2f} s, {len(self.tried)} levels tried"
        )


class _NoProof(Exception):
    """The box proof does not apply to this design (says why)."""


@dataclass
class _Ctx:
    """What a level check needs, computed once per design."""

    plant: Plant
    nls: tuple[Nonlinearity, ...]
    premise_idx: tuple[int, ...]
    ctrl: SectorBlending
    F: Array
    Hd: Array | None
    Jd: Array | None
    data: DAData
    P: Array
    Pinv: Array
    Li: Array
    """L^-1 with P = L L^T: G = L^-1 M L^-T has the eigenvalues of M relative to P."""
    alpha: float
    n_plant: int
    tau: Array | None
    u_max: Array
    udot_max: Array | None
    limits: dict[int, float]
    cache: dict[tuple, tuple[float, float]] = field(default_factory=dict)


def _context(design: Design, syn: Synthesis) -> _Ctx:
    model: TSModel = syn.model
    plant = model.plant
    if plant is None or model.kind != "se-nl":
        raise _NoProof("needs an SE-NL model of a plant with its nonlinearities")
    if not plant.has_state_premises_only:
        raise _NoProof("a premise is not a state: the DA does not bound it")
    for nl in plant.nonlinearities:
        if nl.form is None:
            raise _NoProof(f"nonlinearity {nl.name} has no interval form")
    ctrl = syn.controller
    if (
        not isinstance(ctrl.blending, SectorBlending)
        or ctrl.blending.plant.premise_names != plant.premise_names
        or any(nl.form is None for nl in ctrl.blending.plant.nonlinearities)
    ):
        raise _NoProof("the controller does not blend by SE-NL memberships")
    _check_multilinear(plant)
    data = syn.data
    if data.saturation != "over":
        # the loop saturates in any case: the polytope of Lemma 2.2.1/3.2.1 with
        # auxiliary gains chosen here covers it (the design's claim of no
        # saturation is not what is proven)
        data = replace(data, saturation="over")
    P = 0.5 * (design.P + design.P.T)
    L = np.linalg.cholesky(P)
    act = model.actuator
    return _Ctx(
        plant=plant,
        nls=plant.nonlinearities,
        premise_idx=tuple(int(i) for i in plant.premise_state_index),  # type: ignore[arg-type]
        ctrl=ctrl.blending,
        F=np.asarray(design.gains, dtype=float),
        Hd=None if design.H is None else np.asarray(design.H, dtype=float),
        Jd=None if design.J is None else np.asarray(design.J, dtype=float),
        data=data,
        P=P,
        Pinv=np.linalg.inv(P),
        Li=np.linalg.inv(L),
        alpha=float(design.alpha),
        n_plant=plant.n,
        tau=None if act is None else np.asarray(act.tau, dtype=float),
        u_max=np.asarray(data.u_max, dtype=float),
        udot_max=None if data.udot_max is None else np.asarray(data.udot_max, float),
        limits=state_limits(design.spec.x_max, design.state_names),
    )


def _check_multilinear(plant: Plant) -> None:
    """A(theta), B(theta) must be multilinear in theta (Def. 2.1.1): checked at
    random points against the interpolation of the unit-box corners."""
    p = len(plant.nonlinearities)
    rng = np.random.default_rng(7)
    corners = _corners(np.array([[-1.3, 2.1]] * p))
    t = rng.uniform(0, 1, (3, p))
    th = -1.3 + 3.4 * t
    w = _corner_weights(t)
    for of in (plant.A_of, plant.B_of):
        exact = of(th)
        interp = np.tensordot(w, of(corners), axes=(1, 0))
        if not np.allclose(exact, interp, rtol=1e-9, atol=1e-9):
            raise _NoProof("A(theta) or B(theta) is not multilinear in theta")


def _corners(box: Array) -> Array:
    """All corners of a (p, 2) box, first coordinate fastest: (2^p, p)."""
    p = box.shape[0]
    bits = (np.arange(2**p)[:, None] >> np.arange(p)[None, :]) & 1
    return np.where(bits == 0, box[None, :, 0], box[None, :, 1])


def _corner_weights(t: Array) -> Array:
    """Multilinear weights of the corners at fractions t (N, p) -> (N, 2^p)."""
    p = t.shape[1]
    bits = (np.arange(2**p)[:, None] >> np.arange(p)[None, :]) & 1
    fac = np.where(bits[None] == 0, 1.0 - t[:, None, :], t[:, None, :])
    return np.prod(fac, axis=-1)


def _theta_box(ctx: _Ctx, nl: Nonlinearity, sub: Array) -> tuple[float, float]:
    """A proven enclosure of theta_k on a premise box (2.10), cached."""
    key = (nl.name, tuple(sub.ravel().tolist()))
    got = ctx.cache.get(key)
    if got is None:
        try:
            pb = proven_bounds(nl, sub, tol=1e-6, max_boxes=40)
            got = (pb.lo, pb.hi)
        except ValueError:
            got = enclose(nl, sub)
        ctx.cache[key] = got
    return got


def _sub(ctx: _Ctx, nl: Nonlinearity, box: Array) -> Array:
    names = ctx.plant.premise_names
    return box[[names.index(p) for p in nl.premises]]


def _plant_vertices(ctx: _Ctx, box: Array) -> tuple[Array, Array] | None:
    """A_i^B, B_i^B on a premise box (2.10)-(2.14), augmented (3.12); None if
    an enclosure is unbounded."""
    th = np.array([_theta_box(ctx, nl, _sub(ctx, nl, box)) for nl in ctx.nls])
    if not np.all(np.isfinite(th)):
        return None
    corners = _corners(th)
    # a degenerate interval needs one value only
    keep = np.unique(corners, axis=0)
    A = ctx.plant.A_of(keep)
    B = ctx.plant.B_of(keep)
    if ctx.tau is None:
        return A, B
    r, n, m = B.shape
    Ah = np.zeros((r, n + m, n + m))
    Ah[:, :n, :n] = A
    Ah[:, :n, n:] = B
    Bh = np.zeros((r, n + m, m))
    Bh[:, n:, :] = np.eye(m)
    return Ah, Bh


def _controller_corners(ctx: _Ctx, box: Array) -> Array | None:
    """Weights h_j at the corners of the controller's membership box on B (2.11)-(2.12).

    The controller clips its premises to its UoD (docs/decisions.md §2.2), so
    theta_k is enclosed on the clipped box; mu_k1 is monotone in theta_k.
    """
    bl = ctx.ctrl
    cbox = np.stack(
        [
            np.clip(box[:, 0], bl.box[:, 0], bl.box[:, 1]),
            np.clip(box[:, 1], bl.box[:, 0], bl.box[:, 1]),
        ],
        axis=1,
    )
    mu = []
    for nl, b in zip(bl.plant.nonlinearities, bl.bounds, strict=True):
        lo, hi = b.lo, b.hi
        if hi <= lo:
            mu.append((1.0, 1.0))
            continue
        tl, th = _theta_box(ctx, nl, _sub(ctx, nl, cbox))
        if not (np.isfinite(tl) and np.isfinite(th)):
            return None
        a = float(np.clip((tl - lo) / (hi - lo) - 1e-12, 0.0, 1.0))
        c = float(np.clip((th - lo) / (hi - lo) + 1e-12, 0.0, 1.0))
        mu.append((a, c) if bl.order == "max-first" else (1.0 - c, 1.0 - a))
    m1 = np.unique(_corners(np.array(mu)), axis=0)  # mu_k1 at the corners
    p = m1.shape[1]
    bits = (np.arange(bl.r)[:, None] >> np.arange(p)[None, :]) & 1
    fac = np.where(bits[None] == 0, m1[:, None, :], 1.0 - m1[:, None, :])
    return np.prod(fac, axis=-1)  # (corners, r)


def _box_min_quadratic(M: Array, lo: Array, hi: Array) -> float:
    """The exact minimum of z^T M z (M > 0) over a box, by its active sets."""
    q = len(lo)
    best = np.inf
    for act in itertools.product((0, 1, 2), repeat=q):
        z = np.zeros(q)
        free = [k for k in range(q) if act[k] == 2]
        fixed = [k for k in range(q) if act[k] != 2]
        for k in fixed:
            z[k] = lo[k] if act[k] == 0 else hi[k]
        if free:
            Mff = M[np.ix_(free, free)]
            rhs = -M[np.ix_(free, fixed)] @ z[fixed] if fixed else np.zeros(len(free))
            zf = np.linalg.solve(Mff, rhs)
            if np.any(zf < lo[free]) or np.any(zf > hi[free]):
                continue
            z[free] = zf
        best = min(best, float(z @ M @ z))
    return best


def _gain_rows(ctx: _Ctx, W: Array, G: Array | None) -> Array | None:
    """Blended gains at controller corners: W (c, r), G (r, m, n) -> (c, m, n)."""
    if G is None:
        return None
    if G.ndim == 2:  # one common gain
        return np.broadcast_to(G, (W.shape[0], *G.shape))
    return np.tensordot(W, G, axes=(1, 0))


def _lyap(ctx: _Ctx, A: Array, B: Array, D: Array) -> Array:
    """G = L^-1 (X^T P + P X + alpha P) L^-T for X = A_i + B_i D_k, all (i, k)."""
    X = A[:, None] + np.einsum("inm,kmq->iknq", B, D)
    PX = ctx.P @ X
    M = PX + np.swapaxes(PX, -1, -2) + ctx.alpha * ctx.P
    Gm = ctx.Li @ M @ ctx.Li.T
    return 0.5 * (Gm + np.swapaxes(Gm, -1, -2))


def _needed(Gm: Array) -> Array:
    return EIG_ABS + EIG_REL * np.linalg.norm(Gm, ord=2, axis=(-2, -1))


def _cones(ctx: _Ctx, eta: float, box: Array) -> list[Array]:
    """S-procedure matrices N = eta g g^T - a^2 I (y = L^T x) of the premises the
    box keeps away from 0: every state of the DA with z in B has N-form >= 0."""
    out = []
    n = ctx.P.shape[0]
    for k, i in enumerate(ctx.premise_idx):
        a = 0.0 if box[k, 0] <= 0 <= box[k, 1] else min(abs(box[k, 0]), abs(box[k, 1]))
        if a > 0:
            g = ctx.Li[:, i]
            out.append(eta * np.outer(g, g) - a * a * np.eye(n))
    return out


def _passes(Gm: Array, cones: list[Array]) -> Array:
    """Per matrix (flattened): G + tau N <= -eps I for some tau of the grid?"""
    G = Gm.reshape(-1, *Gm.shape[-2:])
    need = _needed(G)
    ok = np.linalg.eigvalsh(G)[:, -1] <= -need
    for N in cones:
        if ok.all():
            break
        bad = np.flatnonzero(~ok)
        Gb = G[bad]
        scale = np.linalg.norm(Gb, ord=2, axis=(-2, -1)) / np.linalg.norm(N, 2)
        taus = TAU_GRID[1:, None] * scale[None, :]  # (t, b)
        S = Gb[None] + taus[:, :, None, None] * N[None, None]
        lam = np.linalg.eigvalsh(S)[..., -1]  # (t, b)
        needS = EIG_ABS + EIG_REL * np.linalg.norm(S, ord=2, axis=(-2, -1))
        ok[bad] = np.any(lam <= -needS, axis=0)
    return ok


def _branch_D(
    ctx: _Ctx, Fc: Array, Hc: Array | None, Jc: Array | None, which: str
) -> Array:
    """D_{c,s} of Lemma 2.2.1/3.2.1 (3.17) for all corners c and branches s.

    ``which`` = "F" keeps the branches without auxiliary gains, "HJ" the others.
    """
    out = []
    for br in branches(ctx.data):
        has_aux = any(b != "F" for b in br)
        if (which == "F") == has_aux:
            continue
        for c in range(Fc.shape[0]):
            out.append(branch_feedback(ctx.data, br, c, Fc, Hc, Jc))
    return np.array(out) if out else np.zeros((0, *Fc.shape[1:]))


def _aux_ok(ctx: _Ctx, eta: float, H: Array | None, J: Array | None) -> bool:
    """|H x| <= u_max and |J x| <= u_dot_max on X(P, eta), Lemma 2.2.3 (2.41)."""
    if H is None:
        return False
    Hr = H.reshape(-1, H.shape[-2], H.shape[-1])
    for l in range(Hr.shape[1]):
        v = np.einsum("jn,nk,jk->j", Hr[:, l], ctx.Pinv, Hr[:, l])
        if np.any(eta * v > ctx.u_max[l] ** 2 * (1 - BOX_RTOL)):
            return False
    if ctx.data.augmented:
        if J is None:
            return False
        Jr = J.reshape(-1, J.shape[-2], J.shape[-1])
        for l in range(Jr.shape[1]):
            v = np.einsum("jn,nk,jk->j", Jr[:, l], ctx.Pinv, Jr[:, l])
            if np.any(eta * v > ctx.udot_max[l] ** 2 * (1 - BOX_RTOL)):  # type: ignore[index]
                return False
    return True


def _choose_aux(
    ctx: _Ctx,
    eta: float,
    A: Array,
    B: Array,
    W: Array,
    cones: list[Array] | None = None,
) -> tuple[Array, Array | None] | None:
    """Common auxiliary gains (H, J) for the vertices (A, B) and corners W: the SDP
    max t s.t. G_{i,c,s}(H, J) [+ tau N] + t I <= 0 for every branch with an
    auxiliary gain ((3.21a) with P and F fixed: linear in H, J), and the boxes
    (3.21b,c) at eta. Returns None when the solver gives nothing usable."""
    import cvxpy as cp

    data = ctx.data
    m, n = data.m, data.n
    Fc = np.tensordot(W, ctx.F, axes=(1, 0))
    Hv = cp.Variable((m, n))
    Jv = cp.Variable((m, n)) if data.augmented else None
    t = cp.Variable()
    K = data.K if data.augmented else np.zeros((m, n))
    T = data.tau if data.augmented else np.ones(m)
    cons = []
    R = np.linalg.cholesky(ctx.Pinv)
    for l in range(m):
        cons.append(
            cp.norm(R.T @ Hv[l]) <= ctx.u_max[l] * np.sqrt((1 - 10 * BOX_RTOL) / eta)
        )
        if Jv is not None:
            cons.append(
                cp.norm(R.T @ Jv[l])
                <= ctx.udot_max[l] * np.sqrt((1 - 10 * BOX_RTOL) / eta)  # type: ignore[index]
            )
    seen: set[tuple] = set()
    Nc = cones or []
    for br in branches(data):
        if all(b == "F" for b in br):
            continue
        uses_F = any(b == "F" for b in br)
        for c in range(Fc.shape[0] if uses_F else 1):
            key = (br, c)
            if key in seen:
                continue
            seen.add(key)
            rows = []
            for l, kind in enumerate(br):
                if kind == "F":
                    row = cp.Constant((K[l] + T[l] * Fc[c, l]).reshape(1, n))
                elif kind == "H":
                    row = cp.reshape(K[l] + T[l] * Hv[l], (1, n), order="C")
                else:
                    row = cp.reshape(Jv[l], (1, n), order="C")  # type: ignore[index]
                rows.append(row)
            D = cp.vstack(rows)
            for i in range(A.shape[0]):
                X = A[i] + B[i] @ D
                PX = ctx.P @ X
                M = ctx.Li @ (PX + PX.T + ctx.alpha * ctx.P) @ ctx.Li.T
                for N in Nc[:1]:
                    tau_ = cp.Variable(nonneg=True)
                    M = M + tau_ * N
                cons.append(0.5 * (M + M.T) + t * np.eye(n) << 0)
    cons.append(t <= 1e3)
    prob = cp.Problem(cp.Maximize(t), cons)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # inaccurate answers are re-checked
            prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError:
        return None
    if Hv.value is None or not np.all(np.isfinite(Hv.value)):
        return None
    H = np.asarray(Hv.value)
    J = None if Jv is None else np.asarray(Jv.value)
    return H, J


def _box_ok(
    ctx: _Ctx,
    eta: float,
    box: Array,
    H: Array | None,
    J: Array | None,
    budget: BoxBudget,
) -> tuple[bool, str, bool]:
    """The Lyapunov conditions on one premise box: (ok, why, re-chose the gains)."""
    verts = _plant_vertices(ctx, box)
    W = _controller_corners(ctx, box)
    if verts is None or W is None:
        return False, "unbounded enclosure", False
    A, B = verts
    cones = _cones(ctx, eta, box)
    Fc = np.tensordot(W, ctx.F, axes=(1, 0))
    DF = _branch_D(ctx, Fc, None, None, "F")
    if not _passes(_lyap(ctx, A, B, DF), cones).all():
        return False, "unsaturated branch", False
    Hc = _gain_rows(ctx, W, H)
    Jc = _gain_rows(ctx, W, J)
    DA = _branch_D(ctx, Fc, Hc, Jc, "HJ")
    if len(DA) == 0 or _passes(_lyap(ctx, A, B, DA), cones).all():
        return True, "", False
    if not budget.box_sdp:
        return False, "saturated branch", False
    got = _choose_aux(ctx, eta, A, B, W, cones)
    if got is None or not _aux_ok(ctx, eta, got[0], got[1]):
        return False, "saturated branch (no auxiliary gains)", False
    Hb, Jb = got
    DA = _branch_D(ctx, Fc, _gain_rows(ctx, W, Hb), _gain_rows(ctx, W, Jb), "HJ")
    if _passes(_lyap(ctx, A, B, DA), cones).all():
        return True, "", True
    return False, "saturated branch", True


def check_level(
    design: Design,
    syn: Synthesis,
    eta: float,
    budget: BoxBudget | None = None,
    deadline: float | None = None,
    ctx: _Ctx | None = None,
) -> LevelCheck:
    """Prove V' <= -alpha V on X(P, eta) for the nonlinear loop by a box cover.

    See the module docstring for the conditions ((2.10)-(2.14), (2.16), Lemma
    2.2.1/3.2.1, (3.19)/(3.26) with P fixed, (3.5a), (2.41)). ``ok`` is a proof;
    a False is only "not proven within the budget" (or a limit that fails).
    """
    budget = budget or BoxBudget()
    t0 = time.perf_counter()
    deadline = deadline if deadline is not None else t0 + budget.seconds

    def done(ok: bool, boxes: int, depth: int, why: str, gains: str = "") -> LevelCheck:
        return LevelCheck(eta, ok, boxes, depth, time.perf_counter() - t0, why, gains)

    try:
        ctx = ctx or _context(design, syn)
    except _NoProof as err:
        return done(False, 0, 0, str(err))
    for i, b in ctx.limits.items():
        if eta * ctx.Pinv[i, i] > b * b * (1 - BOX_RTOL):
            return done(
                False, 0, 0, f"state limit {design.state_names[i]} fails at eta"
            )
    idx = list(ctx.premise_idx)
    Qz = eta * ctx.Pinv[np.ix_(idx, idx)]
    Mz = np.linalg.inv(Qz)
    ext = np.sqrt(np.diag(Qz)) * (1 + 1e-9) + 1e-12
    root = np.stack([-ext, ext], axis=1)
    width0 = 2 * ext
    # auxiliary gains: the design's where their boxes hold at eta, else re-chosen
    if _aux_ok(ctx, eta, ctx.Hd, ctx.Jd):
        H, J, gains = ctx.Hd, ctx.Jd, "the design's H_j, J_j"
    else:
        verts = _plant_vertices(ctx, root)
        W = _controller_corners(ctx, root)
        got = None if verts is None or W is None else _choose_aux(ctx, eta, *verts, W)
        if got is not None and _aux_ok(ctx, eta, *got):
            H, J = got
            gains = "H, J re-chosen for the level (SDP, P and F fixed)"
        else:
            H = J = None
            gains = "no common H, J for the level"
    stack: list[tuple[Array, int]] = [(root, 0)]
    boxes = depth = per_box = 0
    while stack:
        box, d = stack.pop()
        depth = max(depth, d)
        if time.perf_counter() > deadline:
            return done(False, boxes, depth, "time budget spent", gains)
        if boxes >= budget.max_boxes:
            return done(False, boxes, depth, "box budget spent", gains)
        # a box the DA's premise shadow misses needs nothing
        if _box_min_quadratic(Mz, box[:, 0], box[:, 1]) > 1 + 1e-9:
            continue
        boxes += 1
        ok, why, rechosen = _box_ok(ctx, eta, box, H, J, budget)
        per_box += rechosen and ok
        if ok:
            continue
        if d >= budget.max_depth:
            lo = ", ".join(f"[{a:.4g}, {b:.4g}]" for a, b in box)
            return done(
                False, boxes, depth, f"{why} fails on the box {lo} at depth {d}", gains
            )
        k = int(np.argmax((box[:, 1] - box[:, 0]) / width0))
        mid = 0.5 * (box[k, 0] + box[k, 1])
        left, right = box.copy(), box.copy()
        left[k, 1] = mid
        right[k, 0] = mid
        stack += [(right, d + 1), (left, d + 1)]
    if per_box:
        gains += f"; re-chosen on {per_box} boxes"
    return done(True, boxes, depth, "every box passes", gains)


def prove_level(
    design: Design,
    syn: Synthesis,
    budget: BoxBudget | None = None,
    lo: float = 0.0,
    hi: float | None = None,
) -> BoxProof:
    """The largest level in [lo, hi] (default: up to the design's eta) that a box
    cover proves, by bisection on eta; 0 when none is proven.

    The first try is at ``hi``; each failure halves the gap to the last proven
    level (or to ``lo``), up to ``budget.levels`` steps and ``budget.seconds``.
    """
    budget = budget or BoxBudget()
    t0 = time.perf_counter()
    deadline = t0 + budget.seconds
    hi = float(design.eta if hi is None else hi)
    try:
        ctx = _context(design, syn)
    except _NoProof as err:
        return BoxProof(0.0, 0, 0, time.perf_counter() - t0, f"not applicable: {err}")
    tried: list[LevelCheck] = []
    best: LevelCheck | None = None
    a, b = float(lo), hi
    eta = hi
    for _ in range(budget.levels + 1):
        if time.perf_counter() > deadline or eta <= a:
            break
        chk = check_level(design, syn, eta, budget, deadline, ctx)
        tried.append(chk)
        if chk.ok:
            best, a = chk, eta
            if eta >= hi:
                break
        else:
            b = eta
        eta = 0.5 * (a + b)
        if b - a <= 1e-3 * hi:
            break
    secs = time.perf_counter() - t0
    if best is None:
        why = tried[-1].reason if tried else "no level tried"
        return BoxProof(
            0.0,
            0,
            max((c.depth for c in tried), default=0),
            secs,
            f"no level proven ({why})",
            tuple(tried),
        )
    fail = [c for c in tried if not c.ok and c.eta > best.eta]
    tail = (
        f"; eta = {min(c.eta for c in fail):.4g} not: {fail[-1].reason}" if fail else ""
    )
    return BoxProof(
        best.eta,
        best.boxes,
        best.depth,
        secs,
        f"eta = {best.eta:.4g} proven ({best.gains}){tail}",
        tuple(tried),
    )
