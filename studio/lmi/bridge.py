"""The bridge controller of smooth switching, Thm 5.2.1 (5.3), with box LMIs.

A switch l- -> l+ between two DA designs with different Lyapunov matrices is
smoothed through an auxiliary T-S controller F_j^{l+-} (5.1)-(5.2). With
Q_w = (P_w / eta_{0,w})^{-1} fixed for w in {l-, l+}, (5.3)

    Q_w (A_iw + B_iw F_j)^T + (A_iw + B_iw F_j) Q_w (+ alpha Q_w) < 0
    for all i, j in N_{1:r}, w in {l-, l+}

is an LMI in the bridge gains F_j alone. The thesis states only this Lyapunov
part; to keep X_0(P_w, eta_w) a valid DA under saturation the bridge must also
meet the input (and, with an actuator (3.10), rate) box LMIs of the design for
both w (docs/methods-setpoint.md §4.1 pitfall; docs/decisions.md §6). Both are
obtained here from the design's own DA builder (``da_problem``) with Q fixed:
every Q term becomes a constant, every gain variable Y = F Q (scaled) becomes
F times a constant matrix, the auxiliary gains H_j, J_j of the saturation
polytope (Lemma 2.2.1/3.2.1) stay free per w (they only have to exist).

The design maximises the common margin t (every block >= t I, t <= cap) and is
re-checked with numpy eigenvalues (``check_bridge``). When Q_{l+} = c Q_{l-}
(a common P up to scale) no bridge is needed, Cor. 5.2.1 (``needs_bridge``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.lmi.backends import ClarabelBackend, CvxpyBackend, get_backend
from tsstudio.lmi.problem import LMIBlock, LMIProblem, MatrixVar, Term
from tsstudio.lmi.setpoint import DAData, branch_feedback, branches, da_problem

__all__ = [
    "BridgeResult",
    "bridge_problem",
    "check_bridge",
    "design_bridge",
    "needs_bridge",
    "proportional",
]

Backend = ClarabelBackend | CvxpyBackend

BLOCK_TOL = 1e-9
"""A block may be this far below 0 at the solver's point: the box blocks are
built with the design's ``box_margin`` (1e-6) of slack, so the true box still
holds (a max-det Q leaves the boxes exactly tight)."""


@dataclass(frozen=True, slots=True)
class BridgeResult:
    """A designed (or checked) bridge controller F_j^{l+-}, Thm 5.2.1.

    Attributes
    ----------
    gains : (r, m, n_hat) float
        F_j^{l+-} in loop coordinates (u = sum_j h_j F_j x, (5.2)).
    H, J : dict w -> (r, m, n_hat) or None
        The auxiliary amplitude / rate gains that prove the box LMIs for each w
        (0 = l-, 1 = l+).
    margin : float
        numpy re-check of every block of the bridge problem (LMI (5.3) plus the
        boxes) at the returned point: smallest eigenvalue (> 0: all hold).
    lyapunov_margin : float
        ``check_bridge``: the (5.3) condition alone on the unsaturated branch,
        smallest eigenvalue of -(Q^-1/2 (X Q + Q X^T + alpha Q) Q^-1/2) over
        i, j and w (> 0: holds).
    status, solver : str
        The LMI solver's status and name.
    blocks : int
        Number of LMI blocks of the bridge problem.
    """

    gains: Array
    H: dict[int, Array | None]
    J: dict[int, Array | None]
    margin: float
    lyapunov_margin: float
    status: str
    solver: str
    blocks: int

    @property
    def ok(self) -> bool:
        """(5.3) holds strictly and every block up to ``BLOCK_TOL``."""
        return self.margin > -BLOCK_TOL and self.lyapunov_margin > 0


def proportional(A: Array, B: Array, rtol: float = 1e-9) -> bool:
    """True when B = c A for some c > 0 (one quadratic form up to its scale).

    Both are normalised by their Frobenius norm and compared entrywise
    (max |A/|A| - B/|B|| <= rtol). The one test behind ``needs_bridge`` and
    ``tsstudio.setpoint.switching.one_lyapunov_function``: V_B = c V_A is the
    same Lyapunov function, its DAs are sublevel sets of one V, Cor. 5.2.1.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    if A.shape != B.shape:
        raise SpecError(f"proportional: shapes differ, {A.shape} vs {B.shape}")
    na, nb = float(np.linalg.norm(A)), float(np.linalg.norm(B))
    if not (na > 0 and nb > 0):
        raise SpecError("proportional: a zero matrix is not a Lyapunov matrix")
    return bool(np.max(np.abs(A / na - B / nb)) <= rtol)


def needs_bridge(Q_minus: Array, Q_plus: Array, rtol: float = 1e-9) -> bool:
    """False when both Lyapunov matrices are scaled copies (one P), Cor. 5.2.1.

    Q_+ = c Q_- (c > 0) is one Lyapunov function V = x^T Q_-^{-1} x with two
    sublevel sets: a plain ramp (5.4) keeps V decreasing in the smaller one.
    Agrees with ``tsstudio.setpoint.switching.one_lyapunov_function`` (same
    ``proportional`` test).
    """
    return not proportional(Q_minus, Q_plus, rtol)


def _sqrtm(Q: Array) -> Array:
    W = np.real(scipy.linalg.sqrtm(0.5 * (Q + Q.T)))
    return 0.5 * (W + W.T)


def _checked_data(name: str, data: DAData, Q: Array) -> Array:
    Q = np.asarray(Q, dtype=float)
    n = data.n
    if Q.shape != (n, n):
        raise SpecError(f"{name}: Q has shape {Q.shape}, the model needs ({n}, {n})")
    if np.min(np.linalg.eigvalsh(0.5 * (Q + Q.T))) <= 0:
        raise SpecError(f"{name}: Q must be positive definite")
    return 0.5 * (Q + Q.T)


def bridge_problem(
    minus: DAData,
    Q_minus: Array,
    plus: DAData,
    Q_plus: Array,
    alpha: float = 0.0,
    cap: float = 1.0,
    boxes: bool = True,
    gains: Array | None = None,
) -> tuple[LMIProblem, Array]:
    """The bridge LMI problem: max log t s.t. (5.3) and boxes >= t I, t <= cap.

    Parameters
    ----------
    minus, plus : DAData
        The two designs' LMI data (vertices of T-S model w with its own UoD,
        limits, actuator, saturation treatment). Their gains are ignored: the
        bridge gains are the variables, with all pairs (i, j), as (5.3) states.
    Q_minus, Q_plus : (n_hat, n_hat)
        Q_w = (P_w / eta_{0,w})^{-1}, fixed.
    alpha : float
        Optional decay rate, + alpha Q_w in (5.3) (V' <= -alpha V).
    cap : float
        Upper bound of the margin t of the Lyapunov blocks (the problem is
        otherwise a pure feasibility problem; t is measured in the coordinates
        where Q_w = I). The box blocks must hold (>= 0, with the design's
        ``box_margin``): a Q_w at its max-det optimum leaves them no slack.
    boxes : bool
        Add the input / rate box LMIs of both designs (default). False gives
        the thesis's (5.3) alone (saturation branches still included when the
        designs use ``saturation="over"``, with their auxiliary gains free).
    gains : (r, m, n_hat), optional
        Fixed bridge gains to check instead of designing them: the problem then
        asks for the auxiliary gains H, J of the boxes and the margin t only.

    Returns
    -------
    problem, W_ref : the problem in the variables t, Z_j (shared bridge gains,
        F_j = diag(u_max) Z_j W_ref^{-1}), H{j}_w{w}, J{j}_w{w}; and W_ref.
    """
    if minus.n != plus.n or minus.m != plus.m:
        raise SpecError(
            f"bridge: the designs differ in size (n_hat {minus.n} vs {plus.n}, "
            f"m {minus.m} vs {plus.m})"
        )
    if minus.A.shape[0] != plus.A.shape[0]:
        raise SpecError(
            f"bridge: the designs have {minus.A.shape[0]} and {plus.A.shape[0]} "
            "vertices; (5.3) pairs controller j with the vertices of both models"
        )
    if not np.allclose(minus.u_max, plus.u_max):
        raise SpecError(
            "bridge: the designs' u_max differ (the gain scaling is shared)"
        )
    Qs = [
        _checked_data("Q_minus", minus, Q_minus),
        _checked_data("Q_plus", plus, Q_plus),
    ]
    r = minus.A.shape[0]
    every = tuple((i, j) for i in range(r) for j in range(r))
    Ws = [_sqrtm(Q) for Q in Qs]
    W_ref = Ws[0]
    Wref_inv = np.linalg.inv(W_ref)
    n, m = minus.n, minus.m
    variables = [MatrixVar("t", 1, 1, symmetric=True)]
    Zfix = None
    if gains is None:
        variables += [MatrixVar(f"Z{j}", m, n) for j in range(r)]
    else:
        F = np.asarray(gains, dtype=float)
        if F.shape != (r, m, n):
            raise SpecError(f"gains: expected shape {(r, m, n)}, got {F.shape}")
        Zfix = np.diag(1.0 / np.asarray(minus.u_max, dtype=float)) @ F @ W_ref
    blocks: list[LMIBlock] = []
    for w, (data, W) in enumerate(zip((minus, plus), Ws, strict=True)):
        dw = dataclasses.replace(
            data,
            gains=None,
            pairs=every,
            boxes=(),
            alpha=float(alpha),
            strict=0.0,
            symmetry=None,  # (5.3) pairs the vertices of two models: no orbit
        )
        prob = da_problem(dw, W)  # scaled x = W x', Q' = I
        for v in prob.variables:
            if v.name[0] in "HJ":
                variables.append(dataclasses.replace(v, name=f"{v.name}_w{w}"))
        G = Wref_inv @ W  # Y_w = diag(1/u_max) F W = Z W_ref^-1 W
        for blk in prob.blocks:
            const = np.array(blk.const, dtype=float, copy=True)
            terms: list[Term] = []
            for tm in blk.terms:
                if tm.var == "Q":
                    X = tm.left @ tm.right
                    const += X + X.T
                elif tm.var.startswith("F") and Zfix is not None:
                    X = tm.left @ Zfix[int(tm.var[1:])] @ G @ tm.right
                    const += X + X.T
                elif tm.var.startswith("F"):
                    terms.append(Term("Z" + tm.var[1:], tm.left, G @ tm.right))
                else:
                    terms.append(Term(f"{tm.var}_w{w}", tm.left, tm.right))
            if all(tm.var == "Q" for tm in blk.terms):
                continue  # a constant block (Q only): nothing to design
            lyap = blk.family.startswith("Lyapunov")
            if not lyap and not boxes:
                continue
            s = const.shape[0]
            for k in range(s if lyap else 0):  # the margin t on (5.3) only
                e = np.zeros((s, 1))
                e[k, 0] = 1.0
                terms.append(Term("t", -0.5 * e, e.T))
            blocks.append(
                LMIBlock(
                    f"bridge {blk.family}",
                    f"w={'l-' if w == 0 else 'l+'}, {blk.label}",
                    const,
                    tuple(terms),
                )
            )
    blocks.append(
        LMIBlock(
            "bridge margin cap",
            f"t <= {cap:g}",
            np.array([[float(cap)]]),
            (Term("t", np.array([[-0.5]]), np.array([[1.0]])),),
        )
    )
    return LMIProblem(tuple(variables), tuple(blocks), "t"), W_ref


def check_bridge(
    gains: Array,
    minus: DAData,
    Q_minus: Array,
    plus: DAData,
    Q_plus: Array,
    alpha: float = 0.0,
) -> float:
    """numpy re-check of (5.3) on the unsaturated branch: the margin (> 0 holds).

    For every vertex i of model w, controller j and w in {l-, l+}: the smallest
    eigenvalue of -Q_w^{-1/2} (X Q_w + Q_w X^T + alpha Q_w) Q_w^{-1/2} with
    X = A_iw + B_iw (K + T F_j) (the augmented loop (3.11)-(3.13); without an
    actuator X = A_iw + B_iw F_j). The minimum over all of them is returned.
    """
    F = np.asarray(gains, dtype=float)
    out = np.inf
    for data, Q in ((minus, Q_minus), (plus, Q_plus)):
        Q = _checked_data("Q", data, Q)
        Wi = np.linalg.inv(_sqrtm(Q))
        unsat = ("F",) * data.m
        for i in range(data.A.shape[0]):
            for j in range(F.shape[0]):
                D = branch_feedback(data, unsat, j, F)
                X = data.A[i] + data.B[i] @ D
                M = X @ Q + Q @ X.T + alpha * Q
                ev = np.linalg.eigvalsh(Wi @ M @ Wi.T)
                out = min(out, float(-ev[-1]))
    return out


def design_bridge(
    minus: DAData,
    Q_minus: Array,
    plus: DAData,
    Q_plus: Array,
    alpha: float = 0.0,
    backend: Backend | str | None = None,
    cap: float = 1.0,
    boxes: bool = True,
    gains: Array | None = None,
) -> BridgeResult:
    """Design the bridge gains F_j^{l+-} of Thm 5.2.1 with the box LMIs.

    With ``gains`` given, check them instead: the same problem with F fixed
    (the solver looks only for the boxes' auxiliary gains and the margin).

    The result carries the solver status and both numpy re-checks; ``ok`` is
    False when no point with a positive margin was found (for instance
    "infeasible": with Q_w at their max-det optimum the boxes of both designs
    often leave no common gain; a lower level, Q_w scaled down, does).
    """
    if isinstance(backend, str) or backend is None:
        backend = get_backend(backend or "clarabel")
    problem, W_ref = bridge_problem(
        minus, Q_minus, plus, Q_plus, alpha, cap, boxes, gains
    )
    sol = backend.solve(problem)
    vals = sol.values
    r = minus.A.shape[0]
    u_max = np.asarray(minus.u_max, dtype=float)
    Wi = np.linalg.inv(W_ref)
    if gains is None:
        F = np.stack([np.diag(u_max) @ vals[f"Z{j}"] @ Wi for j in range(r)])
    else:
        F = np.asarray(gains, dtype=float)
    finite = all(np.all(np.isfinite(v)) for v in vals.values())
    if finite:
        # the blocks themselves, without the margin variable t and its cap
        at = {**vals, "t": np.zeros((1, 1))}
        margin = float(np.min(problem.min_eigenvalues(at)[:-1]))
        lyap = check_bridge(F, minus, Q_minus, plus, Q_plus, alpha)
    else:
        margin = lyap = -np.inf
    H: dict[int, Array | None] = {}
    J: dict[int, Array | None] = {}
    for w, (data, Q) in enumerate(((minus, Q_minus), (plus, Q_plus))):
        W = _sqrtm(np.asarray(Q, dtype=float))
        Qi = np.linalg.inv(0.5 * (Q + np.transpose(Q)))
        for kind, store, zeta in (
            ("H", H, np.asarray(data.u_max, dtype=float)),
            ("J", J, None if data.udot_max is None else np.asarray(data.udot_max)),
        ):
            names = [f"{kind}{j}_w{w}" for j in range(r)]
            if zeta is None or not all(nm in vals for nm in names):
                store[w] = None
                continue
            store[w] = np.stack([np.diag(zeta) @ vals[nm] @ W.T @ Qi for nm in names])
    return BridgeResult(
        gains=F,
        H=H,
        J=J,
        margin=margin,
        lyapunov_margin=lyap,
        status=sol.status,
        solver=sol.solver,
        blocks=len(problem.blocks),
    )


def branch_count(data: DAData) -> int:
    """Saturation branches per (i, j) pair of one design (for reports)."""
    return len(branches(data))
