"""One Q shared by the DA problems of several controllers (multiple Lyapunov functions).

Sec. 7.1.2 (Exp. III) needs Lyapunov functions V = x^T P x common to two fixed
controllers (V1 for Sigma^1, Sigma^2; V2 for Sigma^2, Sigma^3; V3 for
Sigma_check^4, Sigma_check^1, erratum P-6): one max-det DA problem (2.42) whose
LMIs ((3.21)/(3.26) with the boxes (3.5a)) hold for the fixed gains of every
controller with ONE Q = eta P^-1. Each controller keeps its own auxiliary
gains H, J of the polytopic saturation model (Lemma 3.2.1): a variable ``H0``
of controller k is renamed ``c{k}.H0``, so they stay apart. The merged problem
is an ordinary :class:`~tsstudio.lmi.problem.LMIProblem`, so both solver paths
(cvxpy and direct Clarabel) and the Farkas machinery apply unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.lmi.problem import LMIBlock, LMIProblem, MatrixVar, Term
from tsstudio.lmi.setpoint import DAData, DASolution, da_problem, decode

__all__ = ["common_problem", "decode_common", "prefix"]


def prefix(k: int) -> str:
    """Name prefix of controller k's own variables in the merged problem."""
    return f"c{k}."


def _rename(name: str, k: int) -> str:
    return name if name == "Q" else prefix(k) + name


def common_problem(datas: Sequence[DAData], W: Array) -> LMIProblem:
    """The DA problems of several controllers merged with one shared Q.

    Parameters
    ----------
    datas : sequence of DAData
        One per controller: its vertex matrices (they may differ, e.g. an
        integrator row of its own), fixed gains, limits and decay rate alpha.
        All must have the same state dimension n.
    W : (n, n) float
        The common scaling x = W x' (Q = W Q' W^T).

    Returns
    -------
    problem : LMIProblem
        max log det Q s.t. every block of every controller; variables other
        than Q renamed ``c{k}.<name>``; block labels prefixed ``controller k+1:``.
    """
    if not datas:
        raise SpecError("common_problem: give at least one controller")
    n = datas[0].n
    for k, d in enumerate(datas):
        if d.symmetry is not None:
            raise ValueError(
                f"common_problem: controller {k + 1} has DAData.symmetry set; a "
                "symmetry reduction of a shared Q is not supported (its "
                "LMIProblem.subspace would be dropped): set symmetry=None"
            )
        if d.n != n:
            raise SpecError(
                f"common_problem: controller {k + 1} has {d.n} states, "
                f"controller 1 has {n}; one Q needs one state dimension"
            )
    variables: list[MatrixVar] = [MatrixVar("Q", n, n, symmetric=True)]
    blocks: list[LMIBlock] = []
    for k, d in enumerate(datas):
        p = da_problem(d, W)
        for v in p.variables:
            if v.name != "Q":
                variables.append(
                    MatrixVar(_rename(v.name, k), v.rows, v.cols, v.symmetric)
                )
        for b in p.blocks:
            terms = tuple(Term(_rename(t.var, k), t.left, t.right) for t in b.terms)
            blocks.append(
                LMIBlock(b.family, f"controller {k + 1}: {b.label}", b.const, terms)
            )
    return LMIProblem(tuple(variables), tuple(blocks), "Q")


def decode_common(
    datas: Sequence[DAData], W: Array, values: dict[str, Array]
) -> list[DASolution]:
    """Per controller, the decoded DA (same Q, its own gains H, J): ``decode``."""
    out = []
    for k, d in enumerate(datas):
        own = {"Q": values["Q"]}
        pre = prefix(k)
        for name, val in values.items():
            if name.startswith(pre):
                own[name[len(pre) :]] = val
        out.append(decode(d, W, own))
    return out
