"""Actuator augmentation (3.10)-(3.12): x_hat = [x; u], input v.
"""

from __future__ import annotations

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError
from tsstudio.model.tsmodel import Actuator, TSModel

__all__ = ["augment"]


def augment(model: TSModel, tau: Array) -> TSModel:
    """Augment with the actuator (3.10): x_hat = [x; u], (3.11)-(3.12).

    A_hat_i = [[A_i, B_i], [0, 0]], B_hat = [0; I] (common to all vertices).
    """
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    r, n, m = model.B.shape
    n_plant = n
    if tau.shape != (m,) or np.any(~np.isfinite(tau)) or np.any(tau <= 0):
        raise SpecError(f"tau = {tau.tolist()}: need {m} finite values > 0 [1/s]")
    Ah = np.zeros((r, n + m, n + m))
    Ah[:, :n, :n] = model.A
    Ah[:, :n, n:] = model.B
    Bh = np.zeros((r, n + m, m))
    Bh[:, n:, :] = np.eye(m)
    ah = np.concatenate([model.a, np.zeros((r, m))], axis=1)
    return TSModel(
        A=Ah,
        B=Bh,
        a=ah,
        state_names=model.state_names + model.input_names,
        input_names=tuple(f"v_{u}" if m > 1 else "v" for u in model.input_names),
        plant=model.plant,
        blending=model.blending,
        uod=model.uod,
        kind=model.kind,
        actuator=Actuator(tau, n_plant),
        bounds=model.bounds,
    )
