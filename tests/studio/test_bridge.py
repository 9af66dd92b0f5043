"""The bridge controller of Thm 5.2.1 (5.3) with the box LMIs for both Q_w."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers import ex223_actuator_spec
from tsstudio.errors import SpecError
from tsstudio.lmi.backends import ClarabelBackend, CvxpyBackend
from tsstudio.lmi.bridge import check_bridge, design_bridge, needs_bridge
from tsstudio.setpoint.switching import (
    bridge_between,
    common_lyapunov,
    one_lyapunov_function,
)
from tsstudio.synthesis.design import DesignSpec
from tsstudio.synthesis.pipeline import synthesize

_spec = ex223_actuator_spec


@pytest.fixture(scope="module")
def designs():
    slow = synthesize(_spec(0.0, 1.27), verify=False)  # outer, alpha 0
    fast = synthesize(_spec(3.0, 0.81), verify=False)  # inner, alpha 3
    return slow, fast


def _data(d, level=1.0):
    return d.synthesis.data, level * d.level.eta0 * np.linalg.inv(d.P)


def test_bridge_for_two_different_Q_passes_numpy_recheck(designs):
    slow, fast = designs
    (Dm, Qm), (Dp, Qp) = _data(slow, 0.5), _data(fast, 0.5)
    assert needs_bridge(Qm, Qp)
    res = design_bridge(Dm, Qm, Dp, Qp)
    assert res.status == "optimal" and res.ok
    assert res.gains.shape == (2, 1, 3)
    # (5.3) by numpy eigenvalues on every (i, j, w): the margin is the outer
    # design's own slack (its Lyapunov LMIs were solved with alpha + 1e-3)
    assert res.lyapunov_margin == pytest.approx(1e-3, rel=0.05)
    assert check_bridge(res.gains, Dm, Qm, Dp, Qp) == pytest.approx(res.lyapunov_margin)
    assert res.margin > 0  # every block of the problem, boxes included
    # the boxes, checked independently on each ellipsoid's boundary:
    # |H_w x| <= u_max and |J_w x| <= u_dot_max on X_0(P_w, eta_w)
    rng = np.random.default_rng(0)
    for w, Q in ((0, Qm), (1, Qp)):
        z = rng.normal(size=(4000, 3))
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        x = z @ np.linalg.cholesky(Q).T  # x^T Q^-1 x = 1
        for j in range(2):
            assert np.max(np.abs(x @ res.H[w][j].T)) <= 7.0 * (1 + 1e-6)
            assert np.max(np.abs(x @ res.J[w][j].T)) <= 50.0 * (1 + 1e-6)
    # the cvxpy path builds the same problem and agrees
    res2 = design_bridge(Dm, Qm, Dp, Qp, backend=CvxpyBackend())
    assert res2.ok
    assert res2.lyapunov_margin == pytest.approx(res.lyapunov_margin, rel=0.05)
    # the Design-level helper is the same computation
    res3 = bridge_between(slow, fast, level=0.5, backend=ClarabelBackend())
    np.testing.assert_allclose(res3.gains, res.gains, atol=1e-6)


def test_random_bridge_and_foreign_gains_fail_the_check(designs):
    slow, fast = designs
    (Dm, Qm), (Dp, Qp) = _data(slow, 0.5), _data(fast, 0.5)
    rng = np.random.default_rng(3)
    margins = [
        check_bridge(rng.normal(size=(2, 1, 3)), Dm, Qm, Dp, Qp) for _ in range(20)
    ]
    assert max(margins) < 0
    # the fast design's gains keep its own Q (margin ~ alpha = 3 in these
    # coordinates) but not both: a bridge is needed
    assert check_bridge(fast.gains, Dp, Qp, Dp, Qp) > 2.5
    assert check_bridge(fast.gains, Dm, Qm, Dp, Qp) < 0


def test_full_level_boxes_leave_no_common_bridge(designs):
    """At the max-det Q of both designs the boxes are tight: no common bridge
    (a checked Farkas certificate); (5.3) alone, as the thesis states it, is
    feasible there."""
    slow, fast = designs
    (Dm, Qm), (Dp, Qp) = _data(slow), _data(fast)
    res = design_bridge(Dm, Qm, Dp, Qp)
    assert res.status == "infeasible" and not res.ok
    lyap_only = design_bridge(Dm, Qm, Dp, Qp, boxes=False)
    assert lyap_only.ok and lyap_only.lyapunov_margin > 0


def test_common_P_needs_no_bridge(designs):
    slow, _ = designs
    _, Q = _data(slow)
    assert not needs_bridge(Q, Q.copy())
    # a scaled copy is the same Lyapunov function (Cor. 5.2.1): no bridge either,
    # and the switching side's test agrees (the review's Q vs 2 Q case)
    assert not needs_bridge(Q, 2.0 * Q)
    assert one_lyapunov_function(np.stack([np.linalg.inv(Q), 0.5 * np.linalg.inv(Q)]))
    Q2 = Q.copy()
    Q2[0, 0] *= 1.01
    assert needs_bridge(Q, Q2)
    assert not one_lyapunov_function(np.stack([np.linalg.inv(Q), np.linalg.inv(Q2)]))
    assert common_lyapunov is one_lyapunov_function  # the old name still imports
    with pytest.raises(SpecError, match="proportional: shapes differ"):
        needs_bridge(Q, np.eye(2))


def test_bridge_without_actuator():
    """Ex. 2.2.3 without the actuator (Lemma 2.2.2, n = 2): the bridge exists."""

    def spec(alpha: float, x1: float) -> DesignSpec:
        return DesignSpec(
            plant="textbook/ex-2.2.3",
            uod={"x1": x1},
            u_max=np.array([7.0]),
            gains="co-design",
            alpha=alpha,
        )

    a = synthesize(spec(0.0, 1.6), verify=False)
    b = synthesize(spec(1.5, 1.0), verify=False)
    res = bridge_between(a, b, level=0.5)
    assert res.ok and res.gains.shape == (2, 1, 2)
    assert res.lyapunov_margin > 0.05


def test_bridge_decreases_both_lyapunov_functions_on_the_nonlinear_loop(designs):
    """Independent of the LMIs: V_w' < 0 on the boundary of X_0(P_w, eta_w / 2)
    for the nonlinear plant with actuator and saturation under the bridge."""
    import dataclasses

    slow, fast = designs
    res = bridge_between(slow, fast, level=0.5)
    loop = dataclasses.replace(fast.loop, gains=res.gains)
    rng = np.random.default_rng(7)
    worst = []
    for d in (slow, fast):
        Q = 0.5 * d.level.eta0 * np.linalg.inv(d.P)
        z = rng.normal(size=(20000, 3))
        z /= np.linalg.norm(z, axis=1, keepdims=True)
        x = z @ np.linalg.cholesky(Q).T
        x = x[loop.reachable(x)]
        xdot = loop.rhs(x)
        Pn = np.linalg.inv(Q)
        vdot = 2.0 * np.einsum("ni,ij,nj->n", x, Pn, xdot)
        worst.append(float(np.max(vdot)))
    assert max(worst) < 0
    # the fast design's own gains do not keep the slow design's V decreasing
    Q = 0.5 * slow.level.eta0 * np.linalg.inv(slow.P)
    z = rng.normal(size=(20000, 3))
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    x = z @ np.linalg.cholesky(Q).T
    x = x[fast.loop.reachable(x)]
    vdot = 2.0 * np.einsum("ni,ij,nj->n", x, np.linalg.inv(Q), fast.loop.rhs(x))
    assert np.max(vdot) > 0


def test_bridge_with_a_decay_rate(designs):
    """(5.3) + alpha Q_w: between alpha-1.5 and alpha-3 designs a bridge exists up
    to the slower design's rate (margin = 1.5 + 1e-3 - alpha), not beyond."""
    _, fast = designs
    mid = synthesize(_spec(1.5, 1.09), verify=False)
    res = bridge_between(mid, fast, level=0.5, alpha=1.0)
    assert res.ok
    assert res.lyapunov_margin == pytest.approx(0.501, abs=2e-3)
    assert bridge_between(mid, fast, level=0.5, alpha=2.0).status == "infeasible"


def test_check_mode_with_fixed_gains(designs):
    """design_bridge(gains=F) checks a given bridge with the same LMIs."""
    slow, fast = designs
    (Dm, Qm), (Dp, Qp) = _data(slow, 0.5), _data(fast, 0.5)
    res = design_bridge(Dm, Qm, Dp, Qp)
    again = design_bridge(Dm, Qm, Dp, Qp, gains=res.gains)
    assert again.ok and again.lyapunov_margin == pytest.approx(res.lyapunov_margin)
    np.testing.assert_array_equal(again.gains, res.gains)
    foreign = design_bridge(Dm, Qm, Dp, Qp, gains=fast.gains)
    assert not foreign.ok and foreign.lyapunov_margin < 0
    rnd = np.random.default_rng(5).normal(size=(2, 1, 3))
    assert not design_bridge(Dm, Qm, Dp, Qp, gains=rnd).ok
    with pytest.raises(ValueError, match="gains"):
        design_bridge(Dm, Qm, Dp, Qp, gains=np.zeros((2, 1, 2)))


@pytest.mark.parametrize("actuator", [True, False])
def test_bridge_on_random_vertex_systems(actuator):
    """General n, m, r: a random T-S vertex system (n = 3, m = 2, r = 2, with
    and without the actuator: n_hat 5 or 3), designs at alpha 0.1 and 1.0."""
    from tests.helpers import random_vertex_spec

    spec = random_vertex_spec(2, n=3, m=2, seed=1, actuator=actuator)
    a = synthesize(spec.replace(alpha=0.1), verify=False)
    b = synthesize(spec.replace(alpha=1.0), verify=False)
    nh = 5 if actuator else 3
    for level in (1.0, 0.5):
        res = bridge_between(a, b, level=level)
        assert res.ok and res.gains.shape == (2, 2, nh)
        assert res.lyapunov_margin == pytest.approx(0.1, abs=0.01)
    Dm, Qm = _data(a)
    Dp, Qp = _data(b)
    rnd = np.random.default_rng(2).normal(size=(2, 2, nh))
    assert check_bridge(rnd, Dm, Qm, Dp, Qp) < 0
