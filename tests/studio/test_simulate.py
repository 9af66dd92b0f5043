"""Closed-loop simulation: batched RK4 and LSODA agree; limits hold."""

import numpy as np
import pytest

from tsstudio.presets import get_preset
from tsstudio.sim.integrate import simulate, simulate_batch, stable_step
from tsstudio.sim.loop import random_weights
from tsstudio.synthesis.solve import build_loop, solve_da


@pytest.fixture(scope="module")
def exp1():
    spec = get_preset("pendulum/exp-1").spec
    syn = solve_da(spec)
    return syn, build_loop(syn, spec)


def test_batch_rk4_matches_lsoda(exp1):
    syn, loop = exp1
    x0 = np.array([0.2, 0.1, 0.0, 0.5, 0.0])
    tr = simulate(loop, x0, 2.0, syn.model.state_names, n_points=3)
    dt = stable_step(loop, syn.model.A, syn.model.B)
    assert dt == pytest.approx(1e-3, rel=1e-3)  # tau = 1000 1/s sets the step
    xb = simulate_batch(loop, x0[None], 2.0, dt)
    assert xb[0] == pytest.approx(tr.x[-1], rel=1e-4, abs=1e-6)


def test_limits_hold_along_a_saturating_run(exp1):
    syn, loop = exp1
    x0 = np.array([0.0, 0.3, 0.0, 0.0, 0.0])  # a 0.3 m step: saturates
    tr = simulate(loop, x0, 6.0, syn.model.state_names, n_points=6001)
    assert np.abs(tr.u).max() <= 16.0 * (1 + 1e-6)  # integration tolerance
    assert np.abs(tr.v).max() > 16.0  # the command over-saturates
    udot = np.diff(tr.u[:, 0]) / np.diff(tr.t)
    assert np.abs(udot).max() <= 1000.0 * (1 + 1e-3)
    assert np.abs(tr.x[-1]).max() < 1e-2


def test_random_weights_are_convex(rng):
    w = random_weights(16, 1001, rng)
    assert w.shape == (1001, 16)
    assert np.allclose(w.sum(axis=1), 1.0) and w.min() >= 0
    assert np.all(w[:500].max(axis=1) == 1.0)


def test_sampled_integrator_converges_to_the_continuous_loop(exp1):
    # the digital implementation (held command, exact actuator) tends to the
    # continuous loop as the sample time shrinks (first order in dt)
    syn, loop = exp1
    x0 = np.array([0.0, 0.3, 0.0, 0.0, 0.0])
    ref = simulate(loop, x0, 1.0, syn.model.state_names, n_points=3).x[-1]
    err = [
        np.abs(simulate_batch(loop, x0[None], 1.0, dt, method="sampled")[0] - ref).max()
        for dt in (1e-2, 2e-3, 5e-4)
    ]
    assert err[0] > err[1] > err[2]
    assert err[2] < 0.01 * np.abs(ref).max()


def test_actuator_flow_is_exact():
    from tsstudio.sim.integrate import actuator_flow

    tau, rate = np.array([1000.0]), np.array([1000.0])
    u0, w = np.array([0.0]), np.array([5.0])
    # ramp at 1000 V/s until |w - u| = rate / tau = 1 V (t1 = 4 ms), then exp
    assert actuator_flow(u0, w, 0.002, tau, rate) == pytest.approx([2.0])
    assert actuator_flow(u0, w, 0.004, tau, rate) == pytest.approx([4.0])
    assert actuator_flow(u0, w, 0.005, tau, rate) == pytest.approx([5.0 - np.exp(-1.0)])
    # integrating the ODE finely gives the same
    from scipy.integrate import solve_ivp

    sol = solve_ivp(
        lambda t, u: np.clip(1000.0 * (5.0 - u), -1000.0, 1000.0),
        (0.0, 0.005),
        [0.0],
        rtol=1e-10,
        atol=1e-12,
        max_step=1e-5,
    )
    assert sol.y[0, -1] == pytest.approx(5.0 - np.exp(-1.0), abs=1e-6)


def test_multilinear_blend_equals_weights(exp1, rng):
    syn, loop = exp1
    x = rng.normal(size=(500, 5)) * np.array([0.6, 1, 1, 8, 10])  # also outside UoD
    G = rng.normal(size=(500, 16, 3))
    h = syn.model.weights(x)
    assert syn.model.blend_at(x, G) == pytest.approx(np.einsum("nr,nrm->nm", h, G))


def test_forked_workers_give_the_same_batch(exp1, rng):
    syn, loop = exp1
    P = np.linalg.inv(syn.sol.Q)
    from tsstudio.ellipsoid import interior_samples

    x0 = interior_samples(P, 0.5, 300, rng)
    x0[:, 4] = 0.0
    one = simulate_batch(loop, x0, 0.5, 0.01, method="sampled")
    two = simulate_batch(loop, x0, 0.5, 0.01, method="sampled", workers=2)
    assert np.array_equal(one, two)
