"""GINA reference governor (Ch. 6): the strategies by name and their factory.

One protocol, ``Governor.step(x) -> GovernorStep(x_t, u_t, c, event)``
(``tsstudio.setpoint.governor``), and one class per strategy of the thesis:

* ``"optimal"``: Algorithm 6.3.1, the largest c in [0, 1] with
  V_{x_t(c)}(x) <= eta_{u_t(c)} solved in closed form (App. A.2), with the
  constant-level fast path of Cor. 6.4.1 (:class:`OptimalGovernor`);
* ``"single-level"``: Thm 6.4.2 with Cor. 6.4.1: x_r* = 0 when valid (else
  (6.13)), one quadratic for the binding input i* = argmax |u_d,i| / u_max,i
  (:class:`SingleLevelGovernor`);
* ``"fuzzy"``: Algorithm 6.4.1, implicit recurrent fuzzy interpolation
  (6.16)-(6.18), rule base Table 6.1 with the parameters (7.5)
  (:class:`FuzzyGovernor`);
* ``"curve"``: Algorithm 6.5.1 on a sampled equilibrium curve (6.3) with the
  neighbour check of Assumption 6.5.1 (:class:`CurveGovernor`).

Equilibria come from the plant (Assumption 6.1.1, ``tsstudio.setpoint.equilibria``):
x* = N z on the subspace N of Thm 6.4.1, u* by (6.10a). The level of a
temporary set point is (6.9) for linear feedback and eta_0 when u* = 0 at every
equilibrium (Lemma 6.3.2).
"""

from __future__ import annotations

from dataclasses import fields
from typing import TYPE_CHECKING

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.setpoint.curve import CurveGovernor
from tsstudio.setpoint.equilibria import equilibria_of
from tsstudio.setpoint.fuzzy import FuzzyGovernor
from tsstudio.setpoint.governor import Governor, SegmentGovernor
from tsstudio.setpoint.optimal import OptimalGovernor
from tsstudio.setpoint.single_level import SingleLevelGovernor

if TYPE_CHECKING:
    from tsstudio.synthesis.design import Design

__all__ = ["STRATEGIES", "equilibria_of", "governor_for"]

_CLASSES: tuple[type[SegmentGovernor], ...] = (
    OptimalGovernor,
    SingleLevelGovernor,
    FuzzyGovernor,
    CurveGovernor,
)
STRATEGIES: tuple[str, ...] = tuple(cls.strategy for cls in _CLASSES)
"""The strategy names, in the thesis's order (Alg. 6.3.1, Thm 6.4.2, Alg. 6.4.1,
Alg. 6.5.1)."""

_GIVEN = ("P", "eta0", "equilibria", "x_d", "u_max")  # from the design, not params


def governor_for(
    design: Design, x_d: Array, strategy: str, **params: object
) -> Governor:
    """A governor of one strategy for a Design: its P and eta, the model's equilibria.

    The level of a temporary set point is eta0 when every equilibrium has
    u* = 0 (Lemma 6.3.2, e.g. the pendulum), and (6.9) otherwise, which holds
    for a linear controller whose DA avoids saturation (2.49).

    Parameters
    ----------
    design : Design
    x_d : (n,) float
        The desired equilibrium x_d* (loop state).
    strategy : str
        One of STRATEGIES.
    **params
        The strategy's own parameters (``iterations`` for all; see its class).

    Returns
    -------
    governor : Governor
        An instance of the strategy's class (a :class:`SegmentGovernor`).
    """
    eq = equilibria_of(design.model)
    zero_u = bool(np.allclose(eq.U, 0.0))
    if not zero_u and design.spec.saturation != "avoid":
        raise SpecError(
            "governor: equilibria need u* != 0 and the DA over-saturates; the level "
            "(6.9) holds only for a DA that avoids saturation (2.49): use saturation "
            "'avoid' or re-estimate the DA per equilibrium"
        )
    cls = next((c for c in _CLASSES if c.strategy == strategy), None)
    if cls is None:
        raise SpecError(f"governor = {strategy!r}: use one of {', '.join(STRATEGIES)}")
    allowed = [f.name for f in fields(cls) if f.init and f.name not in _GIVEN]
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise SpecError(
            f"governor {strategy!r}: no parameter {', '.join(unknown)}; "
            f"it takes {', '.join(allowed)}"
        )
    return cls(
        P=design.P,
        eta0=design.eta,
        equilibria=eq,
        x_d=np.asarray(x_d, dtype=float),
        u_max=None if zero_u else np.asarray(design.spec.u_max, dtype=float),
        **params,  # type: ignore[arg-type]
    )
