"""The allowed equilibria of a T-S model (Assumption 6.1.1, Thm 6.4.1).

GINA moves its temporary set point along these: x* = N z on the subspace N
shared by every vertex (Thm 6.4.1), with the stationary input u* = U z of
(6.10a), zero under Lemma 6.3.2.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError

if TYPE_CHECKING:
    from tsstudio.model.tsmodel import TSModel

__all__ = ["Equilibria", "equilibria_of"]


@dataclass(frozen=True, slots=True)
class Equilibria:
    """The allowed equilibria x* = N z (Assumption 6.1.1, Thm 6.4.1).

    Attributes
    ----------
    N : (n, l) float
        Basis of the equilibrium subspace of the loop state (augmented: [N; U]).
    U : (m, l) float
        u* = U z, the stationary input (6.10a), zero under Lemma 6.3.2.
    n_plant : int
        Number of plant states; the loop state has the actuator state (u) after
        them when the model is augmented (3.10)-(3.12).
    """

    N: Array
    U: Array
    n_plant: int

    def at(self, z: Array) -> tuple[Array, Array]:
        """(x*, u*) = (N z, U z) at the coordinates z, (l,) -> ((n,), (m,))."""
        return self.N @ z, self.U @ z

    def coordinate(self, x: Array) -> Array:
        """z of an equilibrium x* (least squares on N), (n,) -> (l,)."""
        return np.linalg.lstsq(self.N, x, rcond=None)[0]


def equilibria_of(model: TSModel) -> Equilibria:
    """Equilibria shared by every vertex: A_i x* + B_i u* = 0 for all i.

    Assumption 6.1.1 on the T-S model; Thm 6.4.1's N, u* by (6.10a).

    On these the T-S model rests whatever the blending (so the nonlinear plant
    does inside the UoD). The plant's own basis (Thm 6.4.1's N) is used when it
    has one; u* then follows from (6.10a) on the vertices. For the augmented
    model the actuator state equals u* at rest: x_hat* = [x*; u*].
    """
    plant_basis = model.plant.equilibrium_basis if model.plant is not None else None
    act = model.actuator
    n = act.n_plant if act is not None else model.n
    if act is not None:
        A, B = model.A[:, :n, :n], model.A[:, :n, n:]
    else:
        A, B = model.A, model.B
    M = np.concatenate([np.concatenate([A[i], B[i]], axis=1) for i in range(len(A))])
    if plant_basis is not None:
        N = np.asarray(plant_basis, dtype=float)
        AN = M[:, :n] @ N
        Bs = M[:, n:]
        U = -np.linalg.lstsq(Bs, AN, rcond=None)[0]  # (6.10a), least squares
        if np.linalg.norm(AN + Bs @ U) > 1e-8 * max(1.0, np.linalg.norm(AN)):
            raise SpecError(
                "the plant's equilibrium basis is not an equilibrium of "
                "every vertex (Assumption 6.1.1)"
            )
    else:
        _, s, Vt = np.linalg.svd(M)
        rank = int(np.sum(s > 1e-10 * max(1.0, s[0])))
        null = Vt[rank:].T
        if null.shape[1] == 0:
            raise SpecError("the model has no equilibrium besides the origin (6.2)")
        N, U = null[:n], null[n:]
    if act is not None:
        N = np.concatenate([N, U], axis=0)
    return Equilibria(N=N, U=U, n_plant=n)
