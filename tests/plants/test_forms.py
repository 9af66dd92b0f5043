"""Nonlinearity forms (one expression for numpy and intervals, (2.10))."""

import numpy as np

from tsstudio.plants.base import NUMPY_OPS, Nonlinearity
from tsstudio.plants.pendulum import PendulumParams, make_plant
from tsstudio.plants.textbook import ex_2_1_2


def test_pendulum_fn_from_forms_is_the_thesis_numpy_code():
    # the forms replaced hand-written numpy lambdas; fn must not move by an ulp
    p = PendulumParams()
    m_g, m_p = p.m_g, p.m_p
    old = [
        lambda z: 1.0 / (4 * m_g - 3 * m_p * np.cos(z[:, 0]) ** 2),
        lambda z: np.sinc(z[:, 0] / np.pi),
        lambda z: np.cos(z[:, 0]),
        lambda z: z[:, 1] * np.sin(z[:, 0]),
    ]
    z = np.random.default_rng(0).uniform(-3, 3, (20000, 2))
    z[0] = 0.0
    for nl, f in zip(make_plant().nonlinearities, old, strict=True):
        zz = z[:, : len(nl.premises)]
        assert np.array_equal(nl.fn(zz), f(zz)), nl.name


def test_textbook_fn_from_forms():
    z = np.random.default_rng(1).uniform(-3, 3, (1000, 2))
    t1, t2 = ex_2_1_2().nonlinearities
    assert np.array_equal(t1.fn(z), z[:, 0] ** 2 + z[:, 1] + 1)
    assert np.array_equal(t2.fn(z[:, :1]), np.exp(z[:, 0]))


def test_constant_form_broadcasts_and_sinc_is_unnormalised():
    c = Nonlinearity.from_form("c", ("x",), lambda z, o: 2.0)
    assert c.fn(np.zeros((5, 1))).shape == (5,)
    assert NUMPY_OPS.sinc(np.array([0.0]))[0] == 1.0
    assert NUMPY_OPS.sinc(np.pi / 2) == np.sin(np.pi / 2) / (np.pi / 2)
