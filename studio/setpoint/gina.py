"""GINA reference governor (Ch. 6): the strategies by name and their factory.

One protocol, ``Governor.step(x) -> GovernorStep(x_t, u_t, c, event)``
(``tsstudio.setpoint.governor``), and one class per strategy of the thesis:

* ``"optimal"``: Algorithm 6.3.1, the largest c in [0, 1] with
  V_{x_t(c)}(x) <= eta_{u_t(c)} solved in closed form (App. A.2), with the
  constant-level fast path of Cor. 6.4.1 (:class:`OptimalGovernor`);
* ``"single-level"``: Thm 6.4.2 and Cor. 6.4.2 (Cor. 6.4.1 when u* = 0):
  x_r* = 0 when valid, else towards the origin from (6.13) first (roles
  swapped, (6.15)); one quadratic for the binding input of the segment's
  non-zero end (:class:`SingleLevelGovernor`);
* ``"fuzzy"``: Algorithm 6.4.1, implicit recurrent fuzzy interpolation
  (6.16)-(6.18), rule base Table 6.1 with the parameters (7.5)
  (:class:`FuzzyGovernor`);
* ``"curve"``: Algorithm 6.5.1 on a sampled equilibrium curve (6.3) with the
  neighbour check of Assumption 6.5.1 (:class:`CurveGovernor`).

Equilibria come from the plant (Assumption 6.1.1, ``tsstudio.setpoint.equilibria``):
x* = N z on the subspace N of Thm 6.4.1, u* by (6.10a). The level of a
temporary set point (:func:`governor_for`) is the design's constant level when
u* = 0 at every equilibrium (Lemma 6.3.2, Cor. 6.4.1), and (6.9) at the LMI
level eta_0 only for one linear controller whose DA avoids saturation (2.49);
any other design is refused. Every level is shrunk to keep the state limits
(3.5a) around the shifted set point.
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
    """A governor of one strategy for a Design: its P and level, the model's equilibria.

    The level of the DA of a temporary set point (Sec. 6.3):

    * u* = 0 at every equilibrium (Lemma 6.3.2, (6.12); Cor. 6.4.1): the loop
      around every equilibrium is the loop around the origin, so the design's
      own level eta (the LMI level, or the enlarged level of the
      over-saturating DA of Alg. 3.2.1) holds at each, constant;
    * u* != 0: (6.9), from (2.49), which holds only for ONE linear controller
      (all F_j equal; "concerning a T-S controller ... (6.9) is not valid
      anymore", Sec. 6.3) at the LMI level eta_0 of a DA that avoids
      saturation; the level is then eta_0 = ``design.level.eta0`` (never an
      enlarged eta) and (2.49) is re-checked on the gains. Otherwise no valid
      level is known and a SpecError names the reason.

    Either level is shrunk at each candidate set point to keep the state limits
    (3.5a) (``spec.x_max``) and, along states the equilibria move, the premise
    UoD of the T-S model, on the DA around it (:func:`state_level`).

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

    Raises
    ------
    SpecError
        When the strategy or a parameter is unknown, x_d* is not an allowed
        equilibrium or lies on a limit, or no valid level exists (above).
    """
    eq = equilibria_of(design.model)
    zero_u = bool(np.allclose(eq.U, 0.0))
    u_max = np.asarray(design.spec.u_max, dtype=float)
    eta0 = float(design.eta) if zero_u else _linear_level(design, u_max)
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
        eta0=eta0,
        equilibria=eq,
        x_d=np.asarray(x_d, dtype=float),
        u_max=None if zero_u else u_max,
        x_max=_state_bounds(design, eq.N),
        **params,  # type: ignore[arg-type]
    )


def _linear_level(design: Design, u_max: Array) -> float:
    """eta_0 of (6.9) for a design whose equilibria need u* != 0, or SpecError.

    (6.9) rests on (2.49): one linear feedback u = u_t* + F (x - x_t*) with
    |F_l (x - x_t*)| <= u_max,l on the DA of level eta_0 (saturation avoided),
    so that at a shifted set point the level (u_max,l - |u_t,l|)^2 / u_max,l^2
    eta_0 keeps the input within its limit (Sec. 6.3).
    """
    if design.spec.saturation != "avoid":
        raise SpecError(
            "governor: equilibria need u* != 0 and the DA over-saturates; the level "
            "(6.9) holds only for a DA that avoids saturation (2.49): use saturation "
            "'avoid' or re-estimate the DA per equilibrium (Alg. 6.5.1)"
        )
    F = np.asarray(design.gains, dtype=float)
    if not np.allclose(F, F[:1], rtol=1e-9, atol=1e-12 * max(1.0, np.abs(F).max())):
        raise SpecError(
            f"governor: equilibria need u* != 0 and the controller is a T-S "
            f"controller with {F.shape[0]} distinct gains F_j; the level (6.9) "
            "holds only for one linear controller (Sec. 6.3) and the constant "
            "level of Lemma 6.3.2 / Cor. 6.4.1 needs u* = 0 (6.12): use one "
            "linear gain (gains 'lqr' on one vertex) or a DA per equilibrium"
        )
    eta0 = float(design.level.eta0)
    Pinv = np.linalg.inv(design.P)
    reach = np.sqrt(eta0 * np.einsum("li,ij,lj->l", F[0], Pinv, F[0]))
    if np.any(reach > u_max * (1 + 1e-5)):
        raise SpecError(
            "governor: the DA at the LMI level eta_0 does not avoid saturation "
            f"(max |F x| / u_max = {float(np.max(reach / u_max)):.4g} > 1), so "
            "(6.9) from (2.49) has no valid level"
        )
    return eta0


def _state_bounds(design: Design, N: Array) -> Array | None:
    """|x_i| <= bound per loop state for the DA of a shifted set point, inf if none.

    The state limits (3.5a) of ``spec.x_max``, and the premise UoD of the
    T-S model on the states the equilibria move (N_i != 0): where they do not
    move, the synthesis's own check at the origin carries over.
    """
    from tsstudio.synthesis.design import state_limits  # the synthesis is heavy

    bounds = np.full(design.P.shape[0], np.inf)
    for i, b in state_limits(design.spec.x_max, design.state_names).items():
        bounds[i] = min(bounds[i], b)
    if design.model is not None:
        moves = np.abs(N).max(axis=1) > 1e-12
        for i, b in design.model.premise_state_bounds().items():
            if i < len(bounds) and moves[i]:
                bounds[i] = min(bounds[i], float(b))
    return bounds if np.any(np.isfinite(bounds)) else None
