"""Textbook examples of the thesis: Ex. 2.1.2, 2.2.3 (and 3.2.2), 9.2.1."""

from __future__ import annotations

import numpy as np

from tsstudio.arrays import Array
from tsstudio.plants.base import Nonlinearity, Plant

__all__ = ["PDC_GAINS_2_47", "ex_2_1_2", "ex_2_2_3", "ex_9_2_1"]


PDC_GAINS_2_47 = np.array([[[-2.46, -4.36]], [[-1.07, -5.06]]])
"""PDC gains (2.47) of Ex. 2.2.3, F_j as (r, m, n) = (2, 1, 2), vertex 1 = theta_min."""


def ex_2_1_2() -> Plant:
    """Example 2.1.2, system (2.13): theta1 = x1^2 + x2 + 1, theta2 = exp(x1)."""

    def A_of(th: Array) -> Array:
        A = np.zeros((th.shape[0], 2, 2))
        A[:, 0, 0] = th[:, 0]
        A[:, 0, 1] = 1.0
        A[:, 1, 1] = 6.0
        return A

    def B_of(th: Array) -> Array:
        B = np.zeros((th.shape[0], 2, 1))
        B[:, 1, 0] = th[:, 1]
        return B

    return Plant(
        name="textbook/ex-2.1.2",
        title="Example 2.1.2: SE-NL model with two nonlinearities",
        source="Ex. 2.1.2, (2.13)-(2.14)",
        state_names=("x1", "x2"),
        state_units=("-", "-"),
        input_names=("u",),
        input_units=("-",),
        premise_names=("x1", "x2"),
        nonlinearities=(
            Nonlinearity.from_form(
                "theta1",
                ("x1", "x2"),
                lambda z, o: o.sqr(z[0]) + z[1] + 1,
                "x1^2 + x2 + 1",
            ),
            Nonlinearity.from_form(
                "theta2", ("x1",), lambda z, o: o.exp(z[0]), "exp(x1)"
            ),
        ),
        A_of=A_of,
        B_of=B_of,
        vertex_order="max-first",
    )


def ex_2_2_3() -> Plant:
    """Example 2.2.3, system (2.44): x' = [[0,1],[0,theta1]] x + [0;1] u.

    theta1 = x1^2 + 1, premise x1. Vertex order min-first as in (2.45).
    Also the plant of Ex. 3.2.2 (with the actuator (3.10)) and Alg. 3.2.1.
    """

    def A_of(th: Array) -> Array:
        A = np.zeros((th.shape[0], 2, 2))
        A[:, 0, 1] = 1.0
        A[:, 1, 1] = th[:, 0]
        return A

    def B_of(th: Array) -> Array:
        B = np.zeros((th.shape[0], 2, 1))
        B[:, 1, 0] = 1.0
        return B

    def f(x: Array, u: Array) -> Array:
        return np.stack([x[:, 1], (x[:, 0] ** 2 + 1) * x[:, 1] + u[:, 0]], axis=-1)

    return Plant(
        name="textbook/ex-2.2.3",
        title="Example 2.2.3: the running benchmark (2.44)",
        source="Ex. 2.2.3, (2.44)-(2.45)",
        state_names=("x1", "x2"),
        state_units=("-", "-"),
        input_names=("u",),
        input_units=("-",),
        premise_names=("x1",),
        nonlinearities=(
            Nonlinearity.from_form(
                "theta1", ("x1",), lambda z, o: o.sqr(z[0]) + 1, "x1^2 + 1"
            ),
        ),
        A_of=A_of,
        B_of=B_of,
        f=f,
        vertex_order="min-first",
        equilibrium_basis=np.array([[1.0], [0.0]]),
    )


def ex_9_2_1() -> Plant:
    """Example 9.2.1, error dynamics (9.8) with exogenous premises.

    theta1 = x1T^2 + 1, theta2 = x1T + x2T on x1T in [0, 1], x2T in [1, 2]:
    r = 4 (Thm 9.2.2). A model for LMIs only (no vector field of its own).
    """

    def A_of(th: Array) -> Array:
        A = np.zeros((th.shape[0], 2, 2))
        A[:, 0, 1] = 1.0
        A[:, 1, 1] = th[:, 0]
        return A

    def B_of(th: Array) -> Array:
        B = np.zeros((th.shape[0], 2, 1))
        B[:, 1, 0] = th[:, 1]
        return B

    return Plant(
        name="textbook/ex-9.2.1",
        title="Example 9.2.1: SE-NL error dynamics along a trajectory",
        source="Ex. 9.2.1, (9.8)-(9.9)",
        state_names=("e1", "e2"),
        state_units=("-", "-"),
        input_names=("u_e",),
        input_units=("-",),
        premise_names=("x1T", "x2T"),
        nonlinearities=(
            Nonlinearity.from_form(
                "theta1", ("x1T",), lambda z, o: o.sqr(z[0]) + 1, "x1T^2 + 1"
            ),
            Nonlinearity.from_form(
                "theta2", ("x1T", "x2T"), lambda z, o: z[0] + z[1], "x1T + x2T"
            ),
        ),
        A_of=A_of,
        B_of=B_of,
        vertex_order="min-first",
    )
