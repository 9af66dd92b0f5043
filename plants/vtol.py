"""VTOL aircraft (Sec. 12.3): model (12.14), Table 12.2, actuator (3.10), flat output.

State order as the error vector (12.20) interleaves it:
``x = [x, x_dot, y, y_dot, theta, theta_dot]`` (m, m/s, m, m/s, rad, rad/s).
Inputs ``u = [u1, u2]``: thrust per mass (N/kg) and rolling moment per inertia
(1/s^2). With the actuator (3.10) appended the state is
``x_hat = [x, x_dot, y, y_dot, theta, theta_dot, u1, u2]`` and the input is
``v`` with ``u' = tau (v - u)`` (unsaturated; rate/amplitude saturation as in
tsstudio.model.tsmodel is not applied here).

Model (12.14)::

    x''     = -u1 sin(theta) + eps u2 cos(theta)
    y''     =  u1 cos(theta) + eps u2 sin(theta) - g
    theta'' =  u2

Flat output (12.15): ``y_f1 = x - eps sin(theta)``, ``y_f2 = y + eps cos(theta)``.
Parametrisation (reconstructed, methods-tracking §2.4 [R]); with
``a = y_f1''`` and ``b = y_f2'' + g``::

    theta = atan2(-a, b),   u1 = sqrt(a^2 + b^2) + eps theta'^2,
    u2 = theta'',           v = u + u'/tau.

The derivatives of theta, u and v are computed exactly by truncated Taylor
arithmetic on the derivatives of y_f (needs y_f up to order 6 for v').
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np

from tsstudio.arrays import Array
from tsstudio.errors import SpecError

__all__ = [
    "STATE_NAMES",
    "VtolParams",
    "augmented_field",
    "flat_output",
    "hover",
    "parametrise",
    "vector_field",
]

STATE_NAMES: tuple[str, ...] = ("x", "x_dot", "y", "y_dot", "theta", "theta_dot")
"""The interleaved state order of (12.20)."""


@dataclass(frozen=True, slots=True)
class VtolParams:
    """Table 12.2 (units printed ``au`` / ``N/kgs`` read as 1/s / N/(kg s), C12-5)."""

    eps: float = 0.5
    """Coupling length epsilon [m]."""
    tau: float = 10.0
    """Actuator inverse time constant [1/s] (3.10)."""
    u1_max: float = 25.0
    """Thrust limit [N/kg]."""
    u1dot_max: float = 45.0
    """Thrust rate limit [N/(kg s)]."""
    u2_max: float = 25.0
    """Rolling-moment limit [1/s^2] (printed 1/s)."""
    u2dot_max: float = 45.0
    """Rolling-moment rate limit [1/s^3] (printed 1/s^2)."""
    g: float = 9.81
    """Gravity [N/kg]."""

    def __post_init__(self) -> None:
        for name in ("eps", "tau", "u1_max", "u1dot_max", "u2_max", "u2dot_max", "g"):
            val = getattr(self, name)
            if not np.isfinite(val) or val <= 0:
                raise SpecError(
                    f"VtolParams.{name}: got {val!r}, need a finite value > 0"
                )


def vector_field(x: Array, u: Array, p: VtolParams = VtolParams()) -> Array:
    """The right-hand side of (12.14), batched.

    Parameters
    ----------
    x : (..., 6) states in the order of (12.20).
    u : (..., 2) inputs [u1, u2].
    p : parameters (Table 12.2).

    Returns
    -------
    (..., 6) time derivative of x.
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    th = x[..., 4]
    s, c = np.sin(th), np.cos(th)
    u1, u2 = u[..., 0], u[..., 1]
    return np.stack(
        [
            x[..., 1],
            -u1 * s + p.eps * u2 * c,
            x[..., 3],
            u1 * c + p.eps * u2 * s - p.g,
            x[..., 5],
            u2,
        ],
        axis=-1,
    )


def augmented_field(xh: Array, v: Array, p: VtolParams = VtolParams()) -> Array:
    """(12.14) with the actuator (3.10) appended: x_hat = [x; u], u' = tau (v - u).

    Parameters
    ----------
    xh : (..., 8) augmented states [x (12.20 order), u1, u2].
    v : (..., 2) actuator inputs.

    Returns
    -------
    (..., 8) time derivative of x_hat.
    """
    xh = np.asarray(xh, dtype=float)
    v = np.asarray(v, dtype=float)
    u = xh[..., 6:8]
    return np.concatenate([vector_field(xh[..., :6], u, p), p.tau * (v - u)], axis=-1)


def flat_output(x: Array, p: VtolParams = VtolParams()) -> Array:
    """(12.15): y_f = [x - eps sin(theta), y + eps cos(theta)], batched (..., 6)."""
    x = np.asarray(x, dtype=float)
    th = x[..., 4]
    return np.stack(
        [x[..., 0] - p.eps * np.sin(th), x[..., 2] + p.eps * np.cos(th)], axis=-1
    )


def hover(
    p: VtolParams = VtolParams(), x: float = 0.0, y: float = 0.0
) -> tuple[Array, Array]:
    """Hover at (x, y): theta = 0, u = [g, 0]; returns (x_hat (8,), v (2,))."""
    xh = np.array([x, 0.0, y, 0.0, 0.0, 0.0, p.g, 0.0])
    return xh, np.array([p.g, 0.0])


# ----------------------------------------------------------------------------------
# truncated Taylor arithmetic: a jet J has shape (K+1, N), J[k] = f^(k)/k!


def _mul(a: Array, b: Array) -> Array:
    K = a.shape[0]
    out = np.zeros_like(a)
    for k in range(K):
        out[k] = np.einsum("jn,jn->n", a[: k + 1], b[k::-1])
    return out


def _div(n: Array, d: Array) -> Array:
    q = np.zeros_like(n)
    for k in range(n.shape[0]):
        q[k] = (n[k] - np.einsum("jn,jn->n", d[1 : k + 1], q[k - 1 :: -1][:k])) / d[0]
    return q


def _sqrt(w: Array) -> Array:
    r = np.zeros_like(w)
    r[0] = np.sqrt(w[0])
    for k in range(1, w.shape[0]):
        r[k] = (w[k] - np.einsum("jn,jn->n", r[1:k], r[k - 1 : 0 : -1])) / (2.0 * r[0])
    return r


def _deriv(j: Array) -> Array:
    """Jet of f' from the jet of f (one order shorter)."""
    k = np.arange(1, j.shape[0])[:, None]
    return j[1:] * k


def _integ(j: Array, c0: Array) -> Array:
    """Jet of F with F' = f and F(0-th coefficient) = c0 (one order longer)."""
    k = np.arange(1, j.shape[0] + 1)[:, None]
    return np.concatenate([c0[None], j / k], axis=0)


def _to_jet(D: Array) -> Array:
    fac = np.array([factorial(k) for k in range(D.shape[0])], dtype=float)
    return D / fac[:, None]


def _from_jet(J: Array) -> Array:
    fac = np.array([factorial(k) for k in range(J.shape[0])], dtype=float)
    return J * fac[:, None]


def parametrise(Y: Array, p: VtolParams = VtolParams()) -> dict[str, Array]:
    """States, inputs and actuator inputs from the flat output and its derivatives.

    Parameters
    ----------
    Y : (2, 7, K) derivatives 0..6 of [y_f1, y_f2] (real time) on K time points.
    p : parameters.

    Returns
    -------
    dict with
        ``x`` (6, K) states in (12.20) order, ``u`` (2, K), ``u_dot`` (2, K),
        ``v`` (2, K) = u + u'/tau, ``v_dot`` (2, K), ``theta_derivs`` (5, K)
        theta^(0..4).

    Raises
    ------
    SpecError
        When the thrust direction is undefined (y_f1'' = 0 and y_f2'' = -g, free fall).
    """
    Y = np.asarray(Y, dtype=float)
    if Y.ndim != 3 or Y.shape[0] != 2 or Y.shape[1] < 7:
        raise SpecError(f"Y: shape {Y.shape}, need (2, 7, K) derivatives 0..6 of y_f")
    a = _to_jet(Y[0, 2:7])  # a^(0..4)
    b = _to_jet(Y[1, 2:7]).copy()
    b[0] = b[0] + p.g
    w2 = _mul(a, a) + _mul(b, b)
    if np.any(w2[0] <= 1e-12):
        raise SpecError(
            "Y: the thrust direction is undefined (y_f1'' = 0, y_f2'' = -g)"
        )
    # theta' = (a b' - a' b) / (a^2 + b^2), jets of order 3
    num = _mul(a[:4], _deriv(b)) - _mul(_deriv(a), b[:4])
    thd = _div(num, w2[:4])
    th0 = np.arctan2(-a[0], b[0])
    th = _integ(thd, th0)  # theta^(0..4) as a jet
    w = _sqrt(w2)  # order 4
    u1 = w[:4] + p.eps * _mul(thd, thd)  # order 3
    u2 = _deriv(_deriv(th))  # order 2
    U1 = _from_jet(u1)
    U2 = _from_jet(u2)
    TH = _from_jet(th)
    s, c = np.sin(TH[0]), np.cos(TH[0])
    x = np.stack(
        [
            Y[0, 0] + p.eps * s,
            Y[0, 1] + p.eps * c * TH[1],
            Y[1, 0] - p.eps * c,
            Y[1, 1] + p.eps * s * TH[1],
            TH[0],
            TH[1],
        ]
    )
    u = np.stack([U1[0], U2[0]])
    u_dot = np.stack([U1[1], U2[1]])
    u_ddot = np.stack([U1[2], U2[2]])
    return {
        "x": x,
        "u": u,
        "u_dot": u_dot,
        "v": u + u_dot / p.tau,
        "v_dot": u_dot + u_ddot / p.tau,
        "theta_derivs": TH,
    }
