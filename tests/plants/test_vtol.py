"""VTOL plant (12.14), Table 12.2, actuator (3.10), flat output (12.15), inverse."""

from __future__ import annotations

import numpy as np
import pytest

from tsstudio.errors import SpecError
from tsstudio.plants.vtol import (
    STATE_NAMES,
    VtolParams,
    augmented_field,
    flat_output,
    hover,
    parametrise,
    vector_field,
)


def test_table_12_2_and_state_order() -> None:
    p = VtolParams()
    assert (p.eps, p.tau, p.u1_max, p.u1dot_max, p.u2_max, p.u2dot_max, p.g) == (
        0.5,
        10.0,
        25.0,
        45.0,
        25.0,
        45.0,
        9.81,
    )
    assert STATE_NAMES == ("x", "x_dot", "y", "y_dot", "theta", "theta_dot")


def test_hover_is_an_equilibrium_with_u1_g() -> None:
    xh, v = hover(VtolParams(), x=3.0, y=-2.0)
    assert xh[6] == pytest.approx(9.81) and xh[7] == 0.0
    np.testing.assert_allclose(augmented_field(xh, v), 0.0, atol=1e-15)
    # parametrisation of a resting flat output gives the same hover
    Y = np.zeros((2, 7, 3))
    Y[0, 0], Y[1, 0] = 3.0, -2.0 + 0.5
    out = parametrise(Y)
    np.testing.assert_allclose(out["x"][:, 0], xh[:6], atol=1e-15)
    np.testing.assert_allclose(out["u"][:, 0], [9.81, 0.0], atol=1e-15)
    np.testing.assert_allclose(out["v"][:, 0], [9.81, 0.0], atol=1e-15)


def test_vector_field_batched_matches_12_14() -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, 6))
    u = rng.normal(size=(5, 2))
    f = vector_field(x, u)
    for k in range(5):
        th, u1, u2 = x[k, 4], u[k, 0], u[k, 1]
        ref = [
            x[k, 1],
            -u1 * np.sin(th) + 0.5 * u2 * np.cos(th),
            x[k, 3],
            u1 * np.cos(th) + 0.5 * u2 * np.sin(th) - 9.81,
            x[k, 5],
            u2,
        ]
        np.testing.assert_allclose(f[k], ref, rtol=1e-14)


def test_parametrisation_inverts_the_model_pointwise() -> None:
    # random flat-output derivatives: the states and inputs must reproduce them
    rng = np.random.default_rng(1)
    Y = rng.normal(size=(2, 7, 50))
    p = VtolParams()
    out = parametrise(Y, p)
    x, u = out["x"], out["u"]
    np.testing.assert_allclose(flat_output(x.T, p).T, Y[:, 0], atol=1e-12)
    # y_f'' from the model: xdd + eps(sin th thd^2 - cos th thdd), ydd - eps(...)
    f = vector_field(x.T, u.T, p).T
    th, thd = x[4], x[5]
    yf1dd = f[1] - p.eps * (np.cos(th) * f[5] - np.sin(th) * thd**2)
    yf2dd = f[3] - p.eps * (np.sin(th) * f[5] + np.cos(th) * thd**2)
    np.testing.assert_allclose(yf1dd, Y[0, 2], atol=1e-10)
    np.testing.assert_allclose(yf2dd, Y[1, 2], atol=1e-10)


def test_theta_derivatives_by_finite_differences() -> None:
    # on a smooth flat output the Taylor-arithmetic derivatives match differences
    t = np.linspace(0.0, 2.0, 4001)
    h = t[1] - t[0]
    w = 1.3
    Y = np.zeros((2, 7, t.size))
    for k in range(7):
        Y[0, k] = w**k * np.sin(w * t + k * np.pi / 2)
        Y[1, k] = 0.5 * (2 * w) ** k * np.cos(2 * w * t + k * np.pi / 2)
    out = parametrise(Y)
    TH = out["theta_derivs"]
    for k in range(4):
        fd = np.gradient(TH[k], h)
        np.testing.assert_allclose(
            fd[5:-5], TH[k + 1][5:-5], atol=1e-4 * (1 + np.abs(TH[k + 1]).max())
        )
    fd = np.gradient(out["v"], h, axis=1)
    np.testing.assert_allclose(
        fd[:, 5:-5], out["v_dot"][:, 5:-5], atol=1e-4 * (1 + np.abs(out["v_dot"]).max())
    )


@pytest.mark.parametrize("field", ["eps", "tau", "u1_max", "u2dot_max", "g"])
def test_bad_params_name_the_field(field: str) -> None:
    with pytest.raises(SpecError, match=field):
        VtolParams(**{field: 0.0})
    with pytest.raises(SpecError, match=field):
        VtolParams(**{field: float("nan")})


def test_free_fall_thrust_direction_is_refused() -> None:
    Y = np.zeros((2, 7, 1))
    Y[1, 2] = -9.81
    with pytest.raises(SpecError, match="thrust direction"):
        parametrise(Y)
