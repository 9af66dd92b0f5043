"""Controller gains: fixed, LQR per vertex (7.4), or left to the LMIs (Rmk 3.2.2)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import control
import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.model.tsmodel import TSModel
from tsstudio.synthesis.design import DesignSpec

if TYPE_CHECKING:
    pass

__all__ = ["fixed_gains", "lqr_gains"]


def lqr_gains(
    spec: DesignSpec, ctrl: TSModel, n_hat: int, n_use: int | None = None
) -> Array:
    """One LQR per vertex on (A_i, B_i), padded with zeros for the actuator, (7.4).

    Parameters
    ----------
    spec : DesignSpec
        ``lqr_Q`` (n_use x n_use, default I) and ``lqr_R`` (m x m, default I).
    ctrl : TSModel
        The controller's model (its plant part when it carries the actuator).
    n_hat : int
        Columns of the gains (the loop state [x, u] with the actuator).
    n_use : int, optional
        LQR on the first ``n_use`` plant states only, the other columns zero
        (Table 7.1: controllers 1-3 ignore the integrator state of Sec. 7.1.2);
        default all plant states.
    """
    n = ctrl.actuator.n_plant if ctrl.actuator is not None else ctrl.n
    if ctrl.actuator is not None:
        A, B = ctrl.A[:, :n, :n], ctrl.A[:, :n, n:]
    else:
        A, B = ctrl.A, ctrl.B
    k = n if n_use is None else int(n_use)
    if not 1 <= k <= n:
        raise SpecError(f"gains: n_use = {k} not in 1..{n} (the plant states)")
    Qw = np.eye(k) if spec.lqr_Q is None else np.asarray(spec.lqr_Q, dtype=float)
    Rw = (
        np.eye(B.shape[2])
        if spec.lqr_R is None
        else np.asarray(spec.lqr_R, dtype=float)
    )
    F = np.zeros((A.shape[0], B.shape[2], n_hat))
    for i in range(A.shape[0]):
        try:
            K, _, _ = control.lqr(A[i, :k, :k], B[i, :k], Qw, Rw)
        except Exception as err:  # python-control raises several types
            raise SpecError(f"gains: LQR fails on vertex {i + 1}: {err}") from None
        F[i, :, :k] = -np.asarray(K)
    return F


def fixed_gains(spec: DesignSpec, model: TSModel, ctrl: TSModel) -> Array | None:
    if isinstance(spec.gains, str):
        if spec.gains in ("co-design", "linear"):
            return None
        if spec.gains == "lqr":
            return lqr_gains(spec, ctrl, model.n)
        raise SpecError(
            f"design.gains = {spec.gains!r}: use 'co-design', 'linear', 'lqr' "
            "or a list"
        )
    F = np.asarray(spec.gains, dtype=float)
    r, m, n = model.r, model.m, model.n
    if F.ndim == 2:
        F = F[None]
    if (
        F.shape[0] not in (1, r)
        or F.shape[1] != m
        or F.shape[2] not in (n, n - m if model.actuator else n)
    ):
        raise SpecError(
            f"design.gains has shape {list(F.shape)}; expected [{r}, {m}, {n}]"
            + (f" or [{r}, {m}, {n - m}]" if model.actuator else "")
        )
    if F.shape[2] != n:
        F = np.concatenate(
            [F, np.zeros((F.shape[0], m, model.actuator.tau.size))], axis=2
        )
    return np.repeat(F, r, axis=0) if F.shape[0] == 1 else F
