"""Inverted pendulum on a cart: model (7.1)-(7.2), parameters Table C.1.

State order as in the thesis: ``x = [phi, x, x_dot, phi_dot]`` (rad, m, m/s,
rad/s); input the motor voltage ``u`` (V). The nonlinearities are
theta1 = 1/(4 m_g - 3 m_p cos^2 phi), theta2 = sinc(phi), theta3 = cos(phi),
theta4 = phi_dot sin(phi); the SE-NL model has r = 16 vertices.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from tsstudio.arrays import Array
from tsstudio.plants.base import Nonlinearity, Param, Plant

__all__ = ["PendulumParams", "linearised", "make_plant"]

_EPS = float(np.finfo(float).eps)
"""np.sinc's guard at 0 (float64 eps)."""



@dataclass(frozen=True, slots=True)
class PendulumParams:
    """Table C.1 (App. C.1)."""

    a: float = 0.1925
    """Distance pivot to rod centre of gravity [m]."""
    m_p: float = 0.146
    """Rod mass [kg]."""
    m_w: float = 5.9
    """Cart mass [kg]."""
    d_x: float = 843.0
    """Friction constant [N s/m] (printed d_x°)."""
    c_m: float = 24.95
    """Motor constant [N/V]."""
    g: float = 9.81
    """Gravity [N/kg]."""

    @property
    def m_g(self) -> float:
        """Total mass m_w + m_p [kg]."""
        return self.m_w + self.m_p


def make_plant(p: PendulumParams | None = None) -> Plant:
    """The pendulum on cart as a Plant, model (7.1)-(7.2), Table C.1."""
    p = p or PendulumParams()
    a, m_p, m_g, d_x, c_m, g = p.a, p.m_p, p.m_g, p.d_x, p.c_m, p.g

    nls = (
        Nonlinearity.from_form(
            "theta1",
            ("phi",),
            lambda z, o: 1.0 / (4 * m_g - 3 * m_p * o.sqr(o.cos(z[0]))),
            "1/(4 m_g - 3 m_p cos^2 phi)",
        ),
        Nonlinearity.from_form(
            "theta2", ("phi",), lambda z, o: o.sinc(z[0]), "sin(phi)/phi"
        ),
        Nonlinearity.from_form(
            "theta3", ("phi",), lambda z, o: o.cos(z[0]), "cos(phi)"
        ),
        Nonlinearity.from_form(
            "theta4",
            ("phi", "phi_dot"),
            lambda z, o: z[1] * o.sin(z[0]),
            "phi_dot sin(phi)",
        ),
    )
    # the numpy path of each form written out: the same operations in the same
    # order (bit-identical values, tests/plants), without the generic wrapper's
    # per-call conversions; the Monte-Carlo calls these ~1e5 times per batch
    c4g, c3p = 4 * m_g, 3 * m_p

    def theta1(z: Array) -> Array:
        return 1.0 / (c4g - c3p * np.square(np.cos(z[:, 0])))

    def theta2(z: Array) -> Array:  # NumpyOps.sinc = np.sinc(phi / pi), unrolled
        t = np.pi * (z[:, 0] / np.pi)
        t = np.where(t, t, _EPS)
        return np.sin(t) / t

    def theta3(z: Array) -> Array:
        return np.cos(z[:, 0])

    def theta4(z: Array) -> Array:
        return z[:, 1] * np.sin(z[:, 0])

    nls = tuple(
        replace(nl, fn=fn)
        for nl, fn in zip(nls, (theta1, theta2, theta3, theta4), strict=True)
    )

    def A_of(th: Array) -> Array:
        """A(theta) of (7.1)."""
        t1, t2, t3, t4 = (th[:, k] for k in range(4))
        A = np.zeros((th.shape[0], 4, 4))
        A[:, 0, 3] = 1.0
        A[:, 1, 2] = 1.0
        A[:, 2, 0] = t1 * t2 * t3 * 3 * m_p * g
        A[:, 2, 2] = -t1 * 4 * d_x
        A[:, 2, 3] = -t1 * t4 * 4 * m_p * a
        A[:, 3, 0] = t1 * t2 * 3 * m_g * g / a
        A[:, 3, 2] = -t1 * t3 * 3 * d_x / a
        A[:, 3, 3] = -t1 * t3 * t4 * 3 * m_p
        return A

    def B_of(th: Array) -> Array:
        """b(theta) of (7.1); row 4 is theta1 theta3 3 c_m / a (erratum P-1)."""
        t1, t3 = th[:, 0], th[:, 2]
        B = np.zeros((th.shape[0], 4, 1))
        B[:, 2, 0] = t1 * 4 * c_m
        B[:, 3, 0] = t1 * t3 * 3 * c_m / a
        return B

    k_xs, k_xv, k_xw, k_xu = 3 * m_p * g, 4 * d_x, 4 * m_p * a, 4 * c_m
    k_ps, k_pv, k_pw, k_pu = 3 * m_g * g / a, 3 * d_x / a, 3 * m_p, 3 * c_m / a

    def f(x: Array, u: Array) -> Array:
        """Explicit scalar form of (7.1), Sec. 7.1 and App. C.1."""
        phi, xd, phid = x[:, 0], x[:, 2], x[:, 3]
        s, c = np.sin(phi), np.cos(phi)
        inv_d = 1.0 / (4 * m_g - 3 * m_p * c * c)
        w2 = phid * phid
        uu = u[:, 0]
        out = np.empty((x.shape[0], 4))
        out[:, 0] = phid
        out[:, 1] = xd
        out[:, 2] = (k_xs * s * c - k_xv * xd - k_xw * w2 * s + k_xu * uu) * inv_d
        out[:, 3] = (
            k_ps * s - k_pv * c * xd - k_pw * s * c * w2 + k_pu * c * uu
        ) * inv_d
        return out

    src = "Table C.1"
    params = {
        "a": Param(a, "m", src),
        "m_p": Param(m_p, "kg", src),
        "m_w": Param(p.m_w, "kg", src),
        "m_g": Param(m_g, "kg", src + " (m_w + m_p)"),
        "d_x": Param(d_x, "N s/m", src),
        "c_m": Param(c_m, "N/V", src),
        "g": Param(g, "N/kg", src),
    }
    return Plant(
        name="pendulum",
        title="Inverted pendulum on cart",
        source="Sec. 7.1, model (7.1)-(7.2), App. C.1",
        state_names=("phi", "x", "x_dot", "phi_dot"),
        state_units=("rad", "m", "m/s", "rad/s"),
        input_names=("u",),
        input_units=("V",),
        premise_names=("phi", "phi_dot"),
        nonlinearities=nls,
        A_of=A_of,
        B_of=B_of,
        f=f,
        params=params,
        vertex_order="max-first",
        equilibrium_basis=np.array([[0.0], [1.0], [0.0], [0.0]]),
    )


def linearised(p: PendulumParams | None = None) -> tuple[Array, Array]:
    """Linearisation at the upright position, (12.1).

    Returns
    -------
    A : (4, 4) float
    b : (4, 1) float
    """
    plant = make_plant(p)
    th = plant.theta(np.zeros((1, 2)))
    return plant.A_of(th)[0], plant.B_of(th)[0]
