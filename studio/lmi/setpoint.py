"""Set-point DA LMIs of Ch. 2-3 in one builder.

Covers input amplitude saturation by polytopic modelling (Lemma 2.2.1/2.2.2,
(2.41), (2.46), (2.48)), the actuator-augmented rate/amplitude case (Lemma
3.2.1, Thm 3.2.2 (3.21), Prop. 3.2.1 (3.25), Thm 3.2.3 (3.26)), state and UoD
boxes (3.5a), and a decay rate alpha (V' <= -alpha V: +alpha Q in Q-form,
(2.37)), with fixed or co-designed gains (Rmk 3.2.2).

Everything is built in scaled coordinates x = W x' (W from the state bounds,
then optionally sqrtm of a first solution), with gain rows normalised by their
limits, so the LMI data is O(1). ``decode`` maps a solution back.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from tsstudio.arrays import Array
from tsstudio.lmi.problem import LMIBlock, LMIProblem, MatrixVar, Term
from tsstudio.lmi.symmetry import (
    Symmetry,
    controller_orbits,
    invariant_basis,
    orbit_representatives,
    to_packed_basis,
)

__all__ = [
    "NESTING_FAMILY",
    "BoxRow",
    "DAData",
    "DASolution",
    "branch_feedback",
    "branches",
    "da_problem",
    "decode",
    "nesting_block",
    "reduction",
]



@dataclass(frozen=True, slots=True)
class BoxRow:
    """A constraint |m^T x| <= bound on the DA, LMI (2.41) / (3.5a)."""

    vector: Array
    bound: float
    family: str
    label: str


@dataclass(frozen=True, slots=True)
class DAData:
    """Data of one DA problem.

    Attributes
    ----------
    A : (r, n, n)  vertex matrices (A_hat_i when ``K`` is set)
    B : (r, n, m)  input matrices (B_hat when ``K`` is set)
    u_max : (m,)   amplitude limits
    gains : (r, m, n) or None  fixed F_j, or None to co-design (Rmk 3.2.2)
    saturation : "over" (auxiliary gains, over-saturating DA) or "avoid"
    pairs : ((i, j), ...)  Lyapunov vertex/controller pairs (i = j: Thm 2.2.3/3.2.3)
    boxes : state and UoD constraints (3.5a)
    alpha : decay rate, V' <= -alpha V
    K : (m, n) or None  actuator K = [0, -T] (3.12)
    tau : (m,) or None
    udot_max : (m,) or None  rate limits
    strict : float  added to alpha in the Lyapunov family (strictness margin)
    box_margin : float  boxes are solved as m^T Q m <= (1 - box_margin) bound^2
    nest : (n, n) or None  Q_{q+1} of the enclosing DA: the nesting LMI
        Q < Q_{q+1} of Lemma 4.2.1 (4.2), solved as Q <= (1 - nest_margin) Q_{q+1}
    nest_margin : float  relative strictness of the nesting LMI
    linear : bool  with co-designed gains (``gains`` None): one gain F common
        to every controller, a linear control law u = F x (Rmk 3.2.2 with
        F_j = F; Sec. 12.3, (12.21)); the auxiliary gains H_j, J_j of the
        saturation polytope stay one per controller (sigma(F x) lies in
        co{F x, H_j x} for each j on its own). Not with ``symmetry``.
    symmetry : Symmetry or None  an invariance of the family (checked by the
        caller, ``tsstudio.lmi.symmetry.check_symmetry``): ``da_problem`` then
        builds one pair per orbit and one controller per orbit, with Q restricted
        to the G-invariant subspace (an exact reduction, the averaging argument
        of ``tsstudio.lmi.symmetry``); ``decode`` transports the auxiliary or
        co-designed gains to the other controllers, G_sigma^k(c) = G_c G^-k
    """

    A: Array
    B: Array
    u_max: Array
    gains: Array | None
    saturation: str
    pairs: tuple[tuple[int, int], ...]
    boxes: tuple[BoxRow, ...]
    alpha: float
    K: Array | None = None
    tau: Array | None = None
    udot_max: Array | None = None
    strict: float = 1e-3
    box_margin: float = 1e-6
    nest: Array | None = None
    nest_margin: float = 1e-6
    linear: bool = False
    symmetry: Symmetry | None = None

    @property
    def augmented(self) -> bool:
        return self.K is not None

    @property
    def n(self) -> int:
        return self.A.shape[1]

    @property
    def m(self) -> int:
        return self.B.shape[2]

    @property
    def controllers(self) -> tuple[int, ...]:
        return tuple(sorted({j for _, j in self.pairs}))


@dataclass(frozen=True, slots=True)
class DASolution:
    """Decoded DA: Q = eta P^-1 and the gains, in plant coordinates."""

    Q: Array
    F: Array
    H: Array | None
    J: Array | None


def branches(data: DAData) -> list[tuple[str, ...]]:
    """Saturation branches: one option per channel, Lemma 2.2.1 (2^m) or 3.2.1 (3^m).

    "F" unsaturated, "H" amplitude saturated (auxiliary gain H), "J" rate
    saturated (auxiliary gain J).
    """
    if data.saturation == "avoid":
        opts: tuple[str, ...] = ("F",)
    else:
        opts = ("F", "H", "J") if data.augmented else ("F", "H")
    return list(itertools.product(opts, repeat=data.m))


def branch_feedback(
    data: DAData,
    branch: tuple[str, ...],
    j: int,
    F: Array,
    H: Array | None = None,
    J: Array | None = None,
) -> Array:
    """Input map D of one saturation branch for controller j, (m, n).

    Row l is K_l + T_l F_j (unsaturated), K_l + T_l H_j (amplitude saturated) or
    J_j,l (rate saturated): the closed loop of the branch is A_i + B_i D, Lemma
    2.2.1 (2.26) without and Lemma 3.2.1 (3.14)-(3.18) with the actuator
    (K = [0, -T], T = diag(tau), (3.12)); without an actuator K = 0, T = I.
    """
    m, n = data.m, data.n
    K = data.K if data.augmented else np.zeros((m, n))
    T = data.tau if data.augmented else np.ones(m)
    D = np.zeros((m, n))
    for l, kind in enumerate(branch):
        if kind == "J":
            D[l] = J[j][l]
        else:
            G = F if kind == "F" else H
            D[l] = K[l] + T[l] * G[j][l]
    return D


def _families(data: DAData) -> dict[str, str]:
    diag = all(i == j for i, j in data.pairs)
    if data.augmented:
        lyap = (
            "Lyapunov (3.25), Prop. 3.2.1"
            if data.saturation == "avoid"
            else (
                "Lyapunov (3.26), Thm 3.2.3" if diag else "Lyapunov (3.21a), Thm 3.2.2"
            )
        )
    else:
        lyap = (
            ("Lyapunov (2.46a), Thm 2.2.3" if diag else "Lyapunov (2.36), Thm 2.2.2")
            if data.saturation == "avoid"
            else "Lyapunov (2.48a), Lemma 2.2.2"
        )
    return {
        "lyap": lyap,
        "F": "input box (2.41), (3.5b)",
        "H": "amplitude box (3.21b)" if data.augmented else "amplitude box (2.48b)",
        "J": "rate box (3.21c)",
        "rate": "rate box (3.25), Prop. 3.2.1",
    }


def _channel_scale(data: DAData, kind: str) -> tuple[Array, Array]:
    """(multiplier, normaliser) of a gain kind: G enters as mult * G, rows / zeta."""
    ones = np.ones(data.m)
    if kind == "J":
        return ones, np.asarray(data.udot_max, dtype=float)
    mult = np.asarray(data.tau, dtype=float) if data.augmented else ones
    return mult, np.asarray(data.u_max, dtype=float)


def _box_block(
    n: int, family: str, label: str, margin: float, terms: list[Term]
) -> LMIBlock:
    """[[1, row], [row^T, Q']] >= 0 with the Q' corner added; ``terms`` give row."""
    s = n + 1
    C = np.zeros((s, s))
    C[0, 0] = 1.0 - margin
    Lq = np.zeros((s, n))
    Lq[1:] = np.eye(n)
    Rq = np.zeros((n, s))
    Rq[:, 1:] = 0.5 * np.eye(n)
    return LMIBlock(family, label, C, (Term("Q", Lq, Rq), *terms))


def _row_selector(n: int) -> Array:
    R = np.zeros((n, n + 1))
    R[:, 1:] = np.eye(n)
    return R


def one_gain(linear: bool, gains: Array | None) -> bool:
    """A linear law u = F x: one co-designed F (``linear``) or fixed gains that
    are all the same. Its loop sum_i h_i (A_i x + B_i sigma(F x)) has no
    controller blend, so the pairs i = j (each vertex with its own auxiliary
    gains) are exact whatever the input matrices and premises."""
    if linear:
        return True
    if gains is None:
        return False
    G = np.asarray(gains)
    return bool(np.array_equal(G, np.broadcast_to(G[:1], G.shape)))


def _var(data: DAData, kind: str, j: int) -> str:
    """The LMI variable of gain ``kind`` of controller j: "F0" for every j of
    a linear control law (``DAData.linear``)."""
    return f"F{data.controllers[0]}" if kind == "F" and data.linear else f"{kind}{j}"


def da_problem(data: DAData, W: Array) -> LMIProblem:
    """The DA problem (2.42): max log det Q s.t. the Lyapunov and box families.

    Parameters
    ----------
    data : DAData
    W : (n, n) float
        Scaling, x = W x'; Q = W Q' W^T.

    With ``data.symmetry`` set only the orbit representatives of the pairs
    and of the controllers are built, and ``subspace`` restricts Q' to
    {Q' : G' Q' G'^T = Q'}, G' = W^-1 G W (``reduction``).
    """
    n, m = data.n, data.m
    Wi = np.linalg.inv(W)
    fam = _families(data)
    codesign = data.gains is None
    I = np.eye(n)
    alpha_s = data.alpha + data.strict
    var_kinds = [k for k in ("F", "H", "J") if k != "F" or codesign]
    used = {k for br in branches(data) for k in br}
    var_kinds = [k for k in var_kinds if k in used]
    if data.linear and data.symmetry is not None:
        raise ValueError("a linear control law (one common F) with a symmetry")
    pairs, controllers = reduction(data)
    variables = [MatrixVar("Q", n, n, symmetric=True)]
    names: set[str] = set()
    for j in controllers:
        for k in var_kinds:
            if _var(data, k, j) not in names:
                names.add(_var(data, k, j))
                variables.append(MatrixVar(_var(data, k, j), m, n))

    blocks: list[LMIBlock] = []
    Kc = data.K if data.augmented else np.zeros((m, n))
    T = np.asarray(data.tau, dtype=float) if data.augmented else np.ones(m)
    for i, j in pairs:
        Bi = data.B[i]
        for br in branches(data):
            Cb = np.zeros((m, n))
            for l, opt in enumerate(br):
                if opt == "F":
                    Cb[l] = Kc[l] + (0 if codesign else T[l] * data.gains[j][l])
                elif opt == "H":
                    Cb[l] = Kc[l]
            X0 = Wi @ (data.A[i] + Bi @ Cb) @ W
            terms = [Term("Q", -(X0 + 0.5 * alpha_s * I), I)]
            for kind in var_kinds:
                sel = np.array([opt == kind for opt in br], dtype=float)
                if not sel.any():
                    continue
                mult, zeta = _channel_scale(data, kind)
                terms.append(
                    Term(_var(data, kind, j), -Wi @ Bi @ np.diag(sel * mult * zeta), I)
                )
            blocks.append(
                LMIBlock(
                    fam["lyap"],
                    f"i={i + 1}, j={j + 1}, s={''.join(br)}",
                    np.zeros((n, n)),
                    tuple(terms),
                )
            )

    R = _row_selector(n)
    for j in controllers:
        for kind in var_kinds:
            if kind == "F" and data.saturation == "over":
                continue  # F may saturate; only its polytope gains are boxed
            if kind == "F" and data.linear and j != controllers[0]:
                continue  # the common F's box is the first controller's
            for l in range(m):
                E = np.zeros((n + 1, m))
                E[0, l] = 1.0
                blocks.append(
                    _box_block(
                        n,
                        fam[kind],
                        f"j={j + 1}, channel {l + 1}",
                        data.box_margin,
                        [Term(_var(data, kind, j), E, R)],
                    )
                )
        if data.saturation == "avoid":
            for l in range(m):
                rows: list[tuple[Array, float, str]] = []
                if not codesign:
                    rows.append((data.gains[j][l], data.u_max[l], "F"))
                    if data.augmented:
                        rows.append(
                            (Kc[l] + T[l] * data.gains[j][l], data.udot_max[l], "rate")
                        )
                    for vec, bound, fk in rows:
                        L = np.zeros((n + 1, n))
                        L[0] = W.T @ vec / bound
                        blocks.append(
                            _box_block(
                                n,
                                fam[fk],
                                f"j={j + 1}, channel {l + 1}",
                                data.box_margin,
                                [Term("Q", L, R)],
                            )
                        )
                elif data.augmented:
                    if data.linear and j != controllers[0]:
                        continue  # the common F's rate row is the same block
                    L = np.zeros((n + 1, n))
                    L[0] = (Kc[l] @ W) / data.udot_max[l]
                    E = np.zeros((n + 1, m))
                    E[0, l] = T[l] * data.u_max[l] / data.udot_max[l]
                    blocks.append(
                        _box_block(
                            n,
                            fam["rate"],
                            f"j={j + 1}, channel {l + 1}",
                            data.box_margin,
                            [Term("Q", L, R), Term(_var(data, "F", j), E, R)],
                        )
                    )
    for bx in data.boxes:
        L = np.zeros((n + 1, n))
        L[0] = W.T @ bx.vector / bx.bound
        blocks.append(
            _box_block(n, bx.family, bx.label, data.box_margin, [Term("Q", L, R)])
        )
    if data.nest is not None:
        blocks.append(nesting_block(data.nest, W, data.nest_margin))
    subspace = {}
    if data.symmetry is not None:
        U = invariant_basis(data.symmetry.G, n)
        subspace["Q"] = to_packed_basis(U, W)
    return LMIProblem(tuple(variables), tuple(blocks), "Q", subspace)


def reduction(data: DAData) -> tuple[tuple[tuple[int, int], ...], tuple[int, ...]]:
    """The pairs and controllers ``da_problem`` builds: all of them, or with
    ``data.symmetry`` one per orbit (``orbit_representatives``; each pair's
    controller a representative controller)."""
    if data.symmetry is None:
        return data.pairs, data.controllers
    perm = data.symmetry.perm
    orbits = controller_orbits(data.controllers, perm)
    reps = tuple(sorted({c for c, _ in orbits.values()}))
    return orbit_representatives(data.pairs, perm, reps), reps


NESTING_FAMILY = "nesting (4.2), Lemma 4.2.1"


def nesting_block(Q_out: Array, W: Array, margin: float = 1e-6) -> LMIBlock:
    """The nesting LMI Q < Q_out of Lemma 4.2.1 (4.2) in scaled coordinates.

    With x = W x' (Q = W Q' W^T) and S = Q_out^-1/2 the block is the congruence
    S (Q_out - Q) S = I - S W Q' W^T S >= margin I, i.e. Q <= (1 - margin) Q_out:
    coordinate-free and O(1) whatever the scaling W. Q_out = (P_{q+1} /
    eta_{q+1})^-1 is the enclosing level's DA (Alg. 4.2.1, erratum: line 9 is
    Q_q < Q_{q+1}); X(Q) lies strictly inside X(Q_out).
    """
    Qo = 0.5 * (np.asarray(Q_out, dtype=float) + np.asarray(Q_out, dtype=float).T)
    lam, U = np.linalg.eigh(Qo)
    if not lam[0] > 0:
        raise ValueError("nesting: the enclosing Q_{q+1} must be positive definite")
    S = (U / np.sqrt(lam)) @ U.T
    SW = S @ W
    n = W.shape[0]
    return LMIBlock(
        NESTING_FAMILY,
        "Q_q < Q_{q+1}",
        (1.0 - margin) * np.eye(n),
        (Term("Q", -0.5 * SW, SW.T),),
    )


def decode(data: DAData, W: Array, values: dict[str, Array]) -> DASolution:
    """Back to plant coordinates: Q = W Q' W^T, G = diag(zeta) G' W^T Q^-1."""
    Q = W @ values["Q"] @ W.T
    Q = 0.5 * (Q + Q.T)
    Qi = np.linalg.inv(Q)
    r = data.A.shape[0] if data.gains is None else data.gains.shape[0]

    orbits = (
        None
        if data.symmetry is None
        else controller_orbits(data.controllers, data.symmetry.perm)
    )
    Gsym_inv = None if data.symmetry is None else np.linalg.inv(data.symmetry.G)

    def gains(kind: str) -> Array | None:
        if not any(_var(data, kind, j) in values for j in data.controllers):
            return None
        _, zeta = _channel_scale(data, kind)
        G = np.zeros((r, data.m, data.n))
        for j in data.controllers:
            if orbits is None or _var(data, kind, j) in values:
                G[j] = np.diag(zeta) @ values[_var(data, kind, j)] @ W.T @ Qi
        if orbits is not None:
            # the other controllers of an orbit: G_sigma^k(c) = G_c G^-k
            for j, (c, k) in orbits.items():
                if f"{kind}{j}" not in values:
                    G[j] = G[c] @ np.linalg.matrix_power(Gsym_inv, k)
        return G

    F = data.gains if data.gains is not None else gains("F")
    return DASolution(Q=Q, F=np.asarray(F), H=gains("H"), J=gains("J"))
